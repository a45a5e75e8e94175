#pragma once
/// \file
/// Readers for workspace files (DESIGN §7).
#include <string>

#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Reads a `.poly` file: one `x y` vertex per line, rings separated by blank lines, first ring
/// outer, `#` comments. \throws IoError (unreadable file, bad token) or InvalidWorkspace, each
/// naming the file and line.
Workspace read_poly(const std::string& path);
/// Parses `.poly` text; `name` is used in error messages. \throws as read_poly. O(V log V).
Workspace parse_poly(const std::string& text, const std::string& name);

/// Reads a WKT `POLYGON ((x y, ...), (hole...), ...)`. \throws IoError or InvalidWorkspace.
Workspace read_wkt(const std::string& path);
/// Parses WKT text; `name` is used in error messages. \throws as read_wkt.
Workspace parse_wkt(const std::string& text, const std::string& name);

/// Chooses the reader from the extension (.poly, .wkt). \throws IoError on other extensions.
Workspace load_map(const std::string& path);

/// Writes the workspace as `.poly` text (outer ring, then holes), 17 significant digits.
std::string to_poly(const Workspace& w);

/// Reads a whole file. \throws IoError naming the file if it cannot be read or is a directory.
std::string read_text_file(const std::string& path);

}  // namespace fdml
