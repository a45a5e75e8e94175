#pragma once
/// \file
/// Readers for workspace files (DESIGN §7).
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "fdml/geometry/map_interval.hpp"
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

/// A decoded raster image: 8-bit channels (1 gray, 2 gray+alpha, 3 RGB, 4 RGBA), row 0 at the top.
struct Image {
  int width = 0, height = 0, channels = 1;
  std::vector<std::uint8_t> pixels;  ///< row-major, channels interleaved
  bool has_alpha() const { return channels == 2 || channels == 4; }
};
/// Decodes a binary (P5) or text (P2) PGM with maxval ≤ 255. \throws IoError naming `name`.
Image decode_pgm(const std::string& bytes, const std::string& name);
/// Decodes a PNG (palette, gray, RGB, with or without alpha; 16-bit reduced to 8). \throws IoError.
Image decode_png(const std::string& bytes, const std::string& name);

/// Parses a ROS map_server YAML (`image`, `resolution`, `origin`, `occupied_thresh`,
/// `free_thresh`, `negate`, optional `mode`: trinary, scale or raw) whose text is `text` and
/// whose file is `path` (the image is resolved relative to it), reads the image (.pgm or .png)
/// and classifies each pixel exactly as map_server does: channel average (alpha included in
/// trinary mode, as map_server does), `negate`, occ = (255 − avg)/255; occ > occupied_thresh is
/// occupied, occ < free_thresh free, anything else unknown. In raw mode the value v = avg is
/// read as occupancy v/100 (v > 100 is unknown) against the same thresholds.
/// \throws IoError naming the file and the key (missing, wrong type, out of range), the image
///   (not found, unsupported format or pixel format).
OccupancyGrid parse_occupancy_yaml(const std::string& text, const std::string& path);
/// Reads `path` and parses it as above.
OccupancyGrid read_occupancy_yaml(const std::string& path);

/// How load_map_interval builds the interval.
struct MapOptions {
  double tolerance = 0;          ///< δ: walls may be off by up to δ (offset_map)
  std::optional<Point2> seed;    ///< occupancy grids: a point of the free space to keep
  UnknownPixels unknown = UnknownPixels::MayBeFree;  ///< occupancy grids: what unknown pixels hold
  ThinWalls thin_walls = ThinWalls::MayHaveGaps;     ///< occupancy grids: what walls one pixel thick hold
  double clearance = 0;  ///< occupancy grids: the sensor's least distance to any obstacle (OccupancyOptions)
};
/// Any map file as an interval: `.poly`/`.wkt` (exact, or offset by δ), `.yaml` occupancy grids
/// (occupancy_to_map, then offset by δ if δ > 0). \throws IoError, InvalidWorkspace.
MapInterval load_map_interval(const std::string& path, const MapOptions& options = {});

/// Writes the workspace as `.poly` text (outer ring, then holes), 17 significant digits.
std::string to_poly(const Workspace& w);
/// Writes the workspace as a WKT POLYGON (rings closed, 17 significant digits).
std::string to_wkt(const Workspace& w);

/// Reads a whole file. \throws IoError naming the file if it cannot be read or is a directory.
std::string read_text_file(const std::string& path);

}  // namespace fdml
