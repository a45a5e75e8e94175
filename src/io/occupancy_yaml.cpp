// ROS map_server occupancy grids: the YAML description, PGM and PNG images, map_server's pixel rule.
#include <png.h>
#include <yaml-cpp/yaml.h>

#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>

#include "fdml/error.hpp"
#include "fdml/io/map.hpp"

namespace fdml {
namespace {

// --- PGM ------------------------------------------------------------------------------------

struct PgmCursor {
  const std::string& s;
  const std::string& name;
  std::size_t pos = 0;

  void skip_space_and_comments() {
    while (pos < s.size()) {
      if (s[pos] == '#') {
        while (pos < s.size() && s[pos] != '\n') ++pos;
      } else if (std::isspace(static_cast<unsigned char>(s[pos]))) {
        ++pos;
      } else {
        break;
      }
    }
  }
  long number(const char* what) {
    skip_space_and_comments();
    long v = 0;
    std::size_t digits = 0;
    while (pos < s.size() && std::isdigit(static_cast<unsigned char>(s[pos]))) {
      v = v * 10 + (s[pos++] - '0');
      if (v > 1'000'000'000) throw IoError(name + ": PGM " + what + " is too large");
      ++digits;
    }
    if (digits == 0) throw IoError(name + ": PGM header: expected the " + std::string(what));
    return v;
  }
};

// Tracing needs about 14 bytes per pixel: 64 M pixels (8,000 × 8,000, 400 m square at 5 cm) is ~1 GiB.
constexpr long kMaxPixels = 64'000'000;

}  // namespace

Image decode_pgm(const std::string& bytes, const std::string& name) {
  if (bytes.size() < 2 || bytes[0] != 'P' || (bytes[1] != '2' && bytes[1] != '5'))
    throw IoError(name + ": not a PGM image (expected the magic number P2 or P5)");
  const bool binary = bytes[1] == '5';
  PgmCursor c{bytes, name, 2};
  const long w = c.number("width"), h = c.number("height"), maxval = c.number("maxval");
  if (w <= 0 || h <= 0) throw IoError(name + ": PGM image has no pixels");
  if (w * h > kMaxPixels) throw IoError(name + ": PGM image of " + std::to_string(w) + " x " + std::to_string(h) + " pixels is too large (limit 64,000,000 pixels)");
  if (maxval < 1 || maxval > 255)
    throw IoError(name + ": unsupported PGM maxval " + std::to_string(maxval) + " (8-bit gray images only, maxval 1..255)");
  Image img;
  img.width = static_cast<int>(w);
  img.height = static_cast<int>(h);
  img.channels = 1;
  img.pixels.resize(static_cast<std::size_t>(w * h));
  // Samples are scaled to 0..255 as image libraries do for maxval < 255.
  auto scale = [&](long v) { return static_cast<std::uint8_t>(maxval == 255 ? v : (v * 255 + maxval / 2) / maxval); };
  if (binary) {
    if (c.pos >= bytes.size() || !std::isspace(static_cast<unsigned char>(bytes[c.pos])))
      throw IoError(name + ": PGM header must end with one whitespace character");
    ++c.pos;
    if (bytes.size() - c.pos < img.pixels.size())
      throw IoError(name + ": PGM data is truncated (" + std::to_string(bytes.size() - c.pos) + " of " +
                    std::to_string(img.pixels.size()) + " bytes)");
    for (std::size_t i = 0; i < img.pixels.size(); ++i) {
      const long v = static_cast<unsigned char>(bytes[c.pos + i]);
      if (v > maxval) throw IoError(name + ": PGM sample " + std::to_string(v) + " exceeds maxval");
      img.pixels[i] = scale(v);
    }
  } else {
    for (std::size_t i = 0; i < img.pixels.size(); ++i) {
      const long v = c.number("pixel value");
      if (v > maxval) throw IoError(name + ": PGM sample " + std::to_string(v) + " exceeds maxval");
      img.pixels[i] = scale(v);
    }
  }
  return img;
}

namespace {

struct PngReadState {
  const std::string* bytes;
  std::size_t pos = 0;
};

[[noreturn]] void png_fail(png_structp png, png_const_charp msg) {
  auto* name = static_cast<const std::string*>(png_get_error_ptr(png));
  throw IoError(*name + ": PNG: " + msg);
}
void png_warn(png_structp, png_const_charp) {}

}  // namespace

Image decode_png(const std::string& bytes, const std::string& name) {
  if (bytes.size() < 8 || png_sig_cmp(reinterpret_cast<png_const_bytep>(bytes.data()), 0, 8) != 0)
    throw IoError(name + ": not a PNG image");
  png_structp png = png_create_read_struct(PNG_LIBPNG_VER_STRING, const_cast<std::string*>(&name), png_fail, png_warn);
  if (!png) throw IoError(name + ": PNG: out of memory");
  png_infop info = png_create_info_struct(png);
  struct Cleanup {
    png_structp* p;
    png_infop* i;
    ~Cleanup() { png_destroy_read_struct(p, i, nullptr); }
  } cleanup{&png, &info};
  if (!info) throw IoError(name + ": PNG: out of memory");
  PngReadState state{&bytes, 0};
  png_set_read_fn(png, &state, [](png_structp p, png_bytep out, png_size_t n) {
    auto* st = static_cast<PngReadState*>(png_get_io_ptr(p));
    if (st->bytes->size() - st->pos < n) png_error(p, "data is truncated");
    std::memcpy(out, st->bytes->data() + st->pos, n);
    st->pos += n;
  });
  png_set_user_limits(png, 100000, 100000);
  png_read_info(png, info);
  const png_uint_32 w = png_get_image_width(png, info), h = png_get_image_height(png, info);
  if (static_cast<long>(w) * static_cast<long>(h) > kMaxPixels) throw IoError(name + ": PNG image is too large (limit 64,000,000 pixels)");
  const int color = png_get_color_type(png, info);
  if (png_get_bit_depth(png, info) == 16) png_set_strip_16(png);
  if (color == PNG_COLOR_TYPE_PALETTE) png_set_palette_to_rgb(png);
  if (color == PNG_COLOR_TYPE_GRAY && png_get_bit_depth(png, info) < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (png_get_valid(png, info, PNG_INFO_tRNS)) png_set_tRNS_to_alpha(png);
  png_read_update_info(png, info);
  Image img;
  img.width = static_cast<int>(w);
  img.height = static_cast<int>(h);
  img.channels = png_get_channels(png, info);
  if (img.channels < 1 || img.channels > 4) throw IoError(name + ": PNG: unsupported pixel format");
  const std::size_t row = png_get_rowbytes(png, info);
  if (row != static_cast<std::size_t>(img.width) * img.channels) throw IoError(name + ": PNG: unsupported pixel format");
  img.pixels.resize(row * h);
  std::vector<png_bytep> rows(h);
  for (png_uint_32 r = 0; r < h; ++r) rows[r] = img.pixels.data() + r * row;
  png_read_image(png, rows.data());
  return img;
}

namespace {

enum class Mode { Trinary, Scale, Raw };

std::string where(const std::string& path, const YAML::Node& n) {
  const YAML::Mark m = n.Mark();
  return m.line >= 0 ? path + ":" + std::to_string(m.line + 1) : path;
}

YAML::Node required(const YAML::Node& root, const std::string& path, const char* key) {
  const YAML::Node n = root[key];
  if (!n) throw IoError(path + ": missing key '" + key + "'");
  return n;
}

double number(const YAML::Node& n, const std::string& path, const char* key) {
  if (!n.IsScalar()) throw IoError(where(path, n) + ": key '" + key + "' must be a number");
  double v;
  if (!YAML::convert<double>::decode(n, v) || !std::isfinite(v))
    throw IoError(where(path, n) + ": key '" + key + "' must be a finite number, not '" + n.Scalar() + "'");
  return v;
}

Occupancy classify_pixel(const Image& img, std::size_t p, Mode mode, bool negate, double occ_th, double free_th) {
  const std::uint8_t* px = img.pixels.data() + p * img.channels;
  // map_server averages the alpha channel in with the colours in trinary mode.
  const int avg_channels = (mode == Mode::Trinary || !img.has_alpha()) ? img.channels : img.channels - 1;
  int sum = 0;
  for (int k = 0; k < avg_channels; ++k) sum += px[k];
  double avg = sum / static_cast<double>(avg_channels);
  if (negate) avg = 255 - avg;
  if (mode == Mode::Raw) {
    const int v = static_cast<int>(avg);  // map_server stores the average truncated
    if (v > 100) return Occupancy::Unknown;
    const double occ = v / 100.0;
    return occ > occ_th ? Occupancy::Occupied : occ < free_th ? Occupancy::Free : Occupancy::Unknown;
  }
  const double occ = (255 - avg) / 255.0;
  if (occ > occ_th) return Occupancy::Occupied;
  if (occ < free_th) return Occupancy::Free;
  return Occupancy::Unknown;  // trinary and scale alike: between the thresholds is uncertain
}

}  // namespace

OccupancyGrid parse_occupancy_yaml(const std::string& text, const std::string& path) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw IoError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML: " + e.msg);
  }
  if (!root.IsMap()) throw IoError(path + ": expected a YAML mapping with the map_server keys");
  try {
    const YAML::Node image = required(root, path, "image");
    if (!image.IsScalar() || image.Scalar().empty())
      throw IoError(where(path, image) + ": key 'image' must be a file name");
    const double res = number(required(root, path, "resolution"), path, "resolution");
    if (!(res > 0)) throw IoError(where(path, root["resolution"]) + ": key 'resolution' must be > 0");
    const YAML::Node origin = required(root, path, "origin");
    if (!origin.IsSequence() || origin.size() != 3)
      throw IoError(where(path, origin) + ": key 'origin' must be a list [x, y, yaw]");
    const double ox = number(origin[0], path, "origin"), oy = number(origin[1], path, "origin"),
                 yaw = number(origin[2], path, "origin");
    const double occ_th = number(required(root, path, "occupied_thresh"), path, "occupied_thresh");
    const double free_th = number(required(root, path, "free_thresh"), path, "free_thresh");
    if (occ_th < 0 || occ_th > 1) throw IoError(where(path, root["occupied_thresh"]) + ": key 'occupied_thresh' must be in [0, 1]");
    if (free_th < 0 || free_th > 1) throw IoError(where(path, root["free_thresh"]) + ": key 'free_thresh' must be in [0, 1]");
    if (free_th > occ_th)
      throw IoError(where(path, root["free_thresh"]) + ": key 'free_thresh' must not exceed 'occupied_thresh'");
    const YAML::Node neg = required(root, path, "negate");
    bool negate;
    int neg_int;
    if (neg.IsScalar() && YAML::convert<int>::decode(neg, neg_int) && (neg_int == 0 || neg_int == 1)) negate = neg_int == 1;
    else if (neg.IsScalar() && YAML::convert<bool>::decode(neg, negate)) {
    } else {
      throw IoError(where(path, neg) + ": key 'negate' must be 0 or 1");
    }
    Mode mode = Mode::Trinary;
    if (const YAML::Node m = root["mode"]) {
      const std::string s = m.IsScalar() ? m.Scalar() : "";
      if (s == "trinary") mode = Mode::Trinary;
      else if (s == "scale") mode = Mode::Scale;
      else if (s == "raw") mode = Mode::Raw;
      else throw IoError(where(path, m) + ": key 'mode' must be trinary, scale or raw");
    }
    std::filesystem::path img_path(image.Scalar());
    if (img_path.is_relative()) img_path = std::filesystem::path(path).parent_path() / img_path;
    const std::string ip = img_path.string();
    std::error_code ec;
    if (!std::filesystem::exists(img_path, ec))
      throw IoError(where(path, image) + ": image '" + image.Scalar() + "' not found (looked for " + ip + ")");
    const std::string ext = img_path.extension().string();
    const std::string bytes = read_text_file(ip);
    Image img;
    if (ext == ".pgm") img = decode_pgm(bytes, ip);
    else if (ext == ".png") img = decode_png(bytes, ip);
    else throw IoError(where(path, image) + ": unsupported image format '" + ext + "' (expected .pgm or .png)");

    OccupancyGrid g;
    g.width = img.width;
    g.height = img.height;
    g.resolution = res;
    g.origin_x = ox;
    g.origin_y = oy;
    g.origin_yaw = yaw;
    g.name = path;
    g.cells.resize(static_cast<std::size_t>(img.width) * img.height);
    for (std::size_t p = 0; p < g.cells.size(); ++p) g.cells[p] = classify_pixel(img, p, mode, negate, occ_th, free_th);
    return g;
  } catch (const YAML::Exception& e) {
    throw IoError(path + ":" + std::to_string(e.mark.line + 1) + ": YAML: " + e.msg);
  }
}

OccupancyGrid read_occupancy_yaml(const std::string& path) { return parse_occupancy_yaml(read_text_file(path), path); }

MapInterval load_map_interval(const std::string& path, const MapOptions& o) {
  if (!std::isfinite(o.tolerance) || o.tolerance < 0)
    throw IoError(path + ": map tolerance must be finite and >= 0");
  const std::string ext = std::filesystem::path(path).extension().string();
  if (ext != ".yaml" && ext != ".yml") {
    if (o.seed) throw IoError(path + ": a seed point applies to occupancy grids (.yaml) only");
    if (o.unknown != UnknownPixels::MayBeFree) throw IoError(path + ": unknown pixels apply to occupancy grids (.yaml) only");
    if (o.thin_walls != ThinWalls::MayHaveGaps) throw IoError(path + ": thin walls apply to occupancy grids (.yaml) only");
    if (o.clearance != 0) throw IoError(path + ": a clearance applies to occupancy grids (.yaml) only");
    return offset_map(load_map(path), o.tolerance);
  }
  OccupancyOptions oo;
  oo.seed = o.seed;
  oo.unknown = o.unknown;
  oo.thin_walls = o.thin_walls;
  oo.clearance = o.clearance;
  if (o.clearance != 0 && o.tolerance != 0)
    throw IoError(path + ": a clearance does not combine with a map tolerance (which bounds positions by W+ alone)");
  MapInterval m = occupancy_to_map(read_occupancy_yaml(path), oo);
  if (o.tolerance == 0) return m;
  Workspace inner = offset_map(m.inner(), o.tolerance).inner();
  Workspace outer = offset_map(m.outer(), o.tolerance).outer();
  return MapInterval(m.nominal(), std::move(inner), std::move(outer));
}

}  // namespace fdml
