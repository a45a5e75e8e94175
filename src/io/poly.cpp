#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <sstream>

#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "io/number.hpp"

namespace fdml {

std::string read_text_file(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw IoError(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path + ": cannot open file (" + std::strerror(errno) + ")");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) throw IoError(path + ": read error");
  return s.str();
}

namespace {

// "nan" and "inf" parse, so that they get the more useful "non-finite" message; trailing
// garbage does not.
bool parse_double(const std::string& tok, double& out) {
  if (tok.empty()) return false;
  const char* last = tok.data() + tok.size();
  return detail::parse_number(tok.data(), last, out) == last;
}

}  // namespace

Workspace parse_poly(const std::string& text, const std::string& name) {
  std::vector<Ring> rings(1);
  RingSource src;
  src.file = name;
  src.lines.emplace_back();
  std::istringstream in(text);
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::istringstream ls(line);
    std::string tx, ty, extra;
    if (!(ls >> tx)) {  // blank line: ring separator
      if (!rings.back().empty()) {
        rings.emplace_back();
        src.lines.emplace_back();
      }
      continue;
    }
    const std::string where = name + ":" + std::to_string(lineno) + ": ";
    if (!(ls >> ty)) throw IoError(where + "expected two coordinates 'x y', found one");
    if (ls >> extra) throw IoError(where + "expected two coordinates 'x y', found more ('" + extra + "')");
    Point2 p;
    if (!parse_double(tx, p.x)) throw IoError(where + "non-numeric token '" + tx + "'");
    if (!parse_double(ty, p.y)) throw IoError(where + "non-numeric token '" + ty + "'");
    if (!std::isfinite(p.x) || !std::isfinite(p.y))
      throw IoError(where + "non-finite coordinate (NaN or infinity)");
    if (errno == ERANGE && (std::abs(p.x) == HUGE_VAL || std::abs(p.y) == HUGE_VAL))
      throw IoError(where + "coordinate out of range");
    rings.back().push_back(p);
    src.lines.back().push_back(lineno);
  }
  if (rings.back().empty()) {
    rings.pop_back();
    src.lines.pop_back();
  }
  if (rings.empty()) throw IoError(name + ": no vertices found (empty map file)");
  Workspace w = Workspace::from_rings(std::move(rings), src);
  return w;
}

Workspace read_poly(const std::string& path) { return parse_poly(read_text_file(path), path); }

std::string to_poly(const Workspace& w) {
  std::ostringstream s;
  s << std::setprecision(17);
  for (std::size_t r = 0; r < w.rings().size(); ++r) {
    if (r) s << "\n";
    for (const Point2& p : w.rings()[r]) s << p.x << " " << p.y << "\n";
  }
  return s.str();
}

std::string to_wkt(const Workspace& w) {
  std::ostringstream s;
  s << std::setprecision(17) << "POLYGON (";
  for (std::size_t r = 0; r < w.rings().size(); ++r) {
    const Ring& ring = w.rings()[r];
    s << (r ? ", (" : "(");
    for (std::size_t v = 0; v <= ring.size(); ++v) {
      const Point2& p = ring[v % ring.size()];
      s << (v ? ", " : "") << p.x << " " << p.y;
    }
    s << ")";
  }
  s << ")";
  return s.str();
}

Workspace load_map(const std::string& path) {
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext == ".poly") return read_poly(path);
  if (ext == ".wkt") return read_wkt(path);
  if (ext == ".yaml" || ext == ".yml")
    throw IoError(path + ": an occupancy grid is a map interval, not one polygon (use load_map_interval)");
  throw IoError(path + ": unsupported map format '" + ext + "' (expected .poly, .wkt or .yaml)");
}

}  // namespace fdml
