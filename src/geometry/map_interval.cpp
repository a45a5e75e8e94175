#include "fdml/geometry/map_interval.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <optional>

#include "fdml/error.hpp"
#include "geometry/pixel_rings.hpp"

namespace fdml {

using detail::Bias;
using detail::IPoint;
using detail::IRing;
using detail::PixelMask;

MapInterval::MapInterval(Workspace w) : nominal_(std::make_shared<const Workspace>(std::move(w))) {}

MapInterval::MapInterval(Workspace nominal, Workspace inner, Workspace outer, std::shared_ptr<const PixelRaster> positions,
                         std::string positions_note, std::vector<Edge> walls, std::vector<WallStrip> strips)
    : nominal_(std::make_shared<const Workspace>(std::move(nominal))),
      inner_(std::make_shared<const Workspace>(std::move(inner))),
      outer_(std::make_shared<const Workspace>(std::move(outer))),
      positions_(std::move(positions)),
      positions_note_(std::move(positions_note)),
      walls_(std::move(walls)),
      strips_(std::move(strips)) {}

MapInterval MapInterval::renamed(const std::string& name) const {
  Workspace nominal = *nominal_;
  nominal.set_name(name);
  if (exact()) return MapInterval(std::move(nominal));
  Workspace inner = *inner_, outer = *outer_;
  inner.set_name(name);
  outer.set_name(name);
  return MapInterval(std::move(nominal), std::move(inner), std::move(outer), positions_, positions_note_, walls_, strips_);
}

bool MapInterval::may_stand_at(Point2 p) const {
  if (!positions_) return outer().locate(p) != Location::Outside;
  const PixelRaster& r = *positions_;
  const double u = p.x - r.origin_x, v = p.y - r.origin_y, c = std::cos(r.yaw), s = std::sin(r.yaw);
  const double i = (c * u + s * v) / r.resolution, j = (-s * u + c * v) / r.resolution;
  return i >= 0 && j >= 0 && r.at(static_cast<int>(i), static_cast<int>(j));
}

std::string MapInterval::positions_note() const {
  if (!positions_note_.empty()) return positions_note_;
  return exact() ? "anywhere in the map" : "anywhere in the map's possibly free space (W+)";
}

namespace {

using Lattice = std::function<Point2(IPoint)>;

// Traces the (single-component, well-composed) set, simplifies it towards `bias` and validates
// the result. A simplification that fails validation is dropped in favour of the pixel edges.
Workspace trace(const PixelMask& m, Bias bias, int simplify_pixels, const Lattice& to_world, const std::string& name) {
  const std::vector<IRing> exact = detail::trace_rings(m);
  auto build = [&](const std::vector<IRing>& rings) {
    std::vector<Ring> out;
    for (const IRing& r : rings) {
      Ring ring;
      ring.reserve(r.size());
      for (const IPoint& p : r) ring.push_back(to_world(p));
      out.push_back(std::move(ring));
    }
    RingSource src;
    src.file = name;
    return Workspace::from_rings(std::move(out), src);
  };
  if (simplify_pixels > 0) {
    std::vector<IRing> simple = exact;
    detail::simplify_rings(simple, bias, simplify_pixels);
    try {
      return build(simple);
    } catch (const InvalidWorkspace&) {
    }
  }
  return build(exact);
}

int largest(const std::vector<std::size_t>& sizes) {
  return static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin());
}

}  // namespace

MapInterval offset_map(const Workspace& w, double delta, const OffsetOptions& o) {
  if (!std::isfinite(delta) || delta < 0)
    throw InvalidWorkspace(w.name() + ": map tolerance must be finite and >= 0");
  if (delta == 0) return MapInterval(w);
  const BBox2& b = w.bbox();
  const double extent = std::max(b.width(), b.height()) + 2 * delta;
  const double s = std::max(o.pixel > 0 ? o.pixel : delta / 4, extent / std::max(16, o.max_pixels - 8));
  const double margin = delta + 3 * s;
  const double x0 = b.xmin - margin, y0 = b.ymin - margin;
  const int nx = static_cast<int>(std::ceil((b.width() + 2 * margin) / s)) + 1;
  const int ny = static_cast<int>(std::ceil((b.height() + 2 * margin) / s)) + 1;
  // δ + s/√2 covers the whole pixel from its centre; the relative slack dwarfs the rounding of
  // the centres, the distances and the pixel corners mapped back to doubles.
  const double magnitude = b.magnitude() + extent;
  const double reach = (delta + s * 0.7071067811865476) * (1 + 1e-9) + 1e-12 * magnitude;
  const double reach2 = reach * reach;
  auto cx = [&](int i) { return x0 + (i + 0.5) * s; };
  auto cy = [&](int j) { return y0 + (j + 0.5) * s; };

  PixelMask near(nx, ny);
  for (const Edge& e : w.edges()) {
    const double ex = e.b.x - e.a.x, ey = e.b.y - e.a.y, len2 = ex * ex + ey * ey;
    const int i0 = std::max(0, static_cast<int>(std::floor((std::min(e.a.x, e.b.x) - reach - x0) / s)) - 1);
    const int i1 = std::min(nx - 1, static_cast<int>(std::ceil((std::max(e.a.x, e.b.x) + reach - x0) / s)) + 1);
    for (int i = i0; i <= i1; ++i) {
      double ylo = std::min(e.a.y, e.b.y), yhi = std::max(e.a.y, e.b.y);
      if (ex != 0) {
        double t0 = (cx(i) - reach - e.a.x) / ex, t1 = (cx(i) + reach - e.a.x) / ex;
        if (t0 > t1) std::swap(t0, t1);
        t0 = std::clamp(t0, 0.0, 1.0);
        t1 = std::clamp(t1, 0.0, 1.0);
        const double ya = e.a.y + t0 * ey, yb = e.a.y + t1 * ey;
        ylo = std::min(ya, yb);
        yhi = std::max(ya, yb);
      }
      const int j0 = std::max(0, static_cast<int>(std::floor((ylo - reach - y0) / s)) - 1);
      const int j1 = std::min(ny - 1, static_cast<int>(std::ceil((yhi + reach - y0) / s)) + 1);
      for (int j = j0; j <= j1; ++j) {
        const double px = cx(i) - e.a.x, py = cy(j) - e.a.y;
        const double t = std::clamp((px * ex + py * ey) / len2, 0.0, 1.0);
        const double dx = px - t * ex, dy = py - t * ey;
        if (dx * dx + dy * dy <= reach2) near.set(i, j, true);
      }
    }
  }
  PixelMask inner(nx, ny), outer(nx, ny);
  std::vector<double> xs;
  for (int j = 0; j < ny; ++j) {
    xs.clear();
    for (const Edge& e : w.edges())
      if ((e.a.y > cy(j)) != (e.b.y > cy(j))) xs.push_back(e.a.x + (cy(j) - e.a.y) * (e.b.x - e.a.x) / (e.b.y - e.a.y));
    std::sort(xs.begin(), xs.end());
    std::size_t p = 0;
    for (int i = 0; i < nx; ++i) {
      while (p < xs.size() && xs[p] < cx(i)) ++p;
      const bool inside = p % 2 == 1, is_near = near.at(i, j);
      inner.set(i, j, inside && !is_near);
      outer.set(i, j, inside || is_near);
    }
  }
  detail::make_well_composed(inner, Bias::Shrink);
  detail::make_well_composed(outer, Bias::Grow);
  std::vector<std::size_t> sizes;
  std::vector<int> labels = detail::label_components(inner, sizes);
  if (sizes.empty())
    throw InvalidWorkspace(w.name() + ": map tolerance " + std::to_string(delta) + " leaves no certainly-free space");
  detail::keep_component(inner, labels, largest(sizes));
  // W is connected, so W ⊕ B(δ) lies in the component of the pixel holding a vertex of W.
  labels = detail::label_components(outer, sizes);
  const Point2 v0 = w.rings().front().front();
  const int vi = static_cast<int>((v0.x - x0) / s), vj = static_cast<int>((v0.y - y0) / s);
  FDML_ASSERT(outer.at(vi, vj));
  detail::keep_component(outer, labels, labels[static_cast<std::size_t>(vj) * nx + vi]);

  const Lattice to_world = [&](IPoint p) { return Point2{x0 + p.x * s, y0 + p.y * s}; };
  Workspace wi = trace(inner, Bias::Shrink, 1, to_world, w.name() + " (inner offset)");
  Workspace wo = trace(outer, Bias::Grow, 1, to_world, w.name() + " (outer offset)");
  wi.set_name(w.name());
  wo.set_name(w.name());
  return MapInterval(w, std::move(wi), std::move(wo));
}

namespace {

// The pixels of `m` and those 8-adjacent to one of them that `allowed` marks.
PixelMask grow8(const PixelMask& m, const PixelMask& allowed) {
  PixelMask out = m;
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      const std::size_t at = static_cast<std::size_t>(j) * m.width + i;
      if (m.on[at] || !allowed.on[at]) continue;
      bool near = false;
      for (int dj = -1; dj <= 1 && !near; ++dj)
        for (int di = -1; di <= 1 && !near; ++di) near = m.at(i + di, j + dj);
      if (near) out.set(i, j, true);
    }
  return out;
}

// C8: drops each position pixel Q of `on` for which some occupied pixel P bordering the pixels not
// occupied has every point of Q within r pixels of every point of P (P holds an obstacle point,
// so no point of Q has clearance r), then keeps the 8-connected part of the rest that holds
// `seed` (default: the largest). Interior occupied pixels are skipped: dropping fewer is sound.
// Each P drops a disc of offsets, marked one row span at a time through per-row differences.
void keep_clear_positions(std::vector<std::uint8_t>& on, int nx, int ny, const PixelMask& occupied,
                          const PixelMask& open, double r, std::optional<std::pair<int, int>> seed,
                          const std::string& what) {
  // The farthest points of Q and of P at offset (di, dj) lie (|di| + 1, |dj| + 1) apart; the
  // margin makes a rounded r² only ever drop fewer pixels.
  const double limit = r * r * (1 - 1e-9);
  std::vector<int> span;  // span[|dj|]: the largest |di| dropped at that row offset
  for (int dj = 0;; ++dj) {
    const double b = dj + 1.0;
    if (b * b + 1 >= limit || dj >= ny) break;
    int w = 0;
    while (w + 1 < nx && (w + 2.0) * (w + 2.0) + b * b < limit) ++w;
    span.push_back(w);
  }
  if (span.empty()) return;
  const int reach = static_cast<int>(span.size()) - 1;
  std::size_t stamps = 0;
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) stamps += occupied.at(i, j);
  if (static_cast<double>(stamps) * (2.0 * reach + 1) > 2e9)
    throw ResourceLimit(what + ": a disc of " + std::to_string(2 * reach + 1) + " rows around each of " +
                        std::to_string(stamps) + " occupied pixels is too much work; give a smaller clearance");
  std::vector<std::int32_t> diff(static_cast<std::size_t>(nx + 1) * ny, 0);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      if (!occupied.at(i, j)) continue;
      bool borders = false;
      for (int b = -1; b <= 1 && !borders; ++b)
        for (int a = -1; a <= 1 && !borders; ++a) borders = open.at(i + a, j + b);
      if (!borders) continue;
      for (int dj = -reach; dj <= reach; ++dj) {
        const int row = j + dj;
        if (row < 0 || row >= ny) continue;
        const int w = span[static_cast<std::size_t>(std::abs(dj))];
        const int lo = std::max(0, i - w), hi = std::min(nx - 1, i + w);
        diff[static_cast<std::size_t>(row) * (nx + 1) + lo] += 1;
        diff[static_cast<std::size_t>(row) * (nx + 1) + hi + 1] -= 1;
      }
    }
  for (int j = 0; j < ny; ++j) {
    std::int32_t run = 0;
    for (int i = 0; i < nx; ++i) {
      run += diff[static_cast<std::size_t>(j) * (nx + 1) + i];
      if (run > 0) on[static_cast<std::size_t>(j) * nx + i] = 0;
    }
  }
  // 8-connected parts: a robot that moves keeps its clearance along a connected path, and the
  // closed pixels that path crosses are 8-connected.
  PixelMask kept(nx, ny);
  kept.on = on;
  std::vector<std::size_t> sizes;
  const std::vector<int> label = detail::label_components(kept, sizes, detail::Neighbours::Eight);
  if (sizes.empty()) throw InvalidWorkspace(what + ": no position of the map has that clearance");
  int keep = largest(sizes);
  if (seed) {
    keep = label[static_cast<std::size_t>(seed->second) * nx + seed->first];
    if (keep < 0) throw InvalidWorkspace(what + ": the seed is nearer than that clearance to an occupied pixel");
  }
  detail::keep_component(kept, label, keep);
  on = std::move(kept.on);
}

// Lattice point p of a mask with `per_pixel` points per pixel and a frame of `frame` pixels
// around the image, in the world.
Lattice grid_lattice(const OccupancyGrid& g, int per_pixel, int frame) {
  const double c = std::cos(g.origin_yaw), sn = std::sin(g.origin_yaw);
  return [&g, c, sn, per_pixel, frame](IPoint p) {
    const double u = (static_cast<double>(p.x) / per_pixel - frame) * g.resolution;
    const double v = (static_cast<double>(p.y) / per_pixel - frame) * g.resolution;
    if (g.origin_yaw == 0) return Point2{g.origin_x + u, g.origin_y + v};
    return Point2{g.origin_x + c * u - sn * v, g.origin_y + sn * u + c * v};
  };
}

// The point p in pixel units of the image's frame (column, rows counted upward), unrounded.
std::pair<double, double> grid_coordinates(const OccupancyGrid& g, Point2 p) {
  const double c = std::cos(g.origin_yaw), sn = std::sin(g.origin_yaw);
  const double u = p.x - g.origin_x, v = p.y - g.origin_y;
  return {(c * u + sn * v) / g.resolution, (-sn * u + c * v) / g.resolution};
}

// C7: in each straight run of occupied pixels, its inner pixels (all but the two ends) whose
// neighbours on both sides across the run are not occupied (`clear`), merged into stretches; a
// strip per stretch and side, its face the side of the run away from the rays.
std::vector<WallStrip> wall_strips(const PixelMask& occupied, const PixelMask& clear, const Lattice& to_world, double depth) {
  std::vector<WallStrip> out;
  for (const bool rows : {true, false}) {
    const int nu = rows ? occupied.width : occupied.height, nv = rows ? occupied.height : occupied.width;
    auto at = [rows](const PixelMask& m, int u, int v) { return rows ? m.at(u, v) : m.at(v, u); };
    auto thin = [&](int u, int v) { return at(clear, u, v - 1) && at(clear, u, v + 1); };
    for (int v = 0; v < nv; ++v)
      for (int u = 0; u < nu;) {
        if (!at(occupied, u, v)) {
          ++u;
          continue;
        }
        int end = u;
        while (end < nu && at(occupied, end, v)) ++end;
        for (int k = u + 1; k + 1 < end;) {
          if (!thin(k, v)) {
            ++k;
            continue;
          }
          int e = k;
          while (e + 1 < end && thin(e, v)) ++e;
          // Pixels [k, e) of line v; corners (u, v) of the lattice, transposed for columns.
          auto corner = [&](int cu, int cv) { return to_world(rows ? IPoint{cu, cv} : IPoint{cv, cu}); };
          // From lower v the far face is at v + 1, from higher v at v; each with its rays' side on
          // its left (a column's transposition mirrors, so its ends swap).
          const bool flip = !rows;
          out.push_back({{corner(flip ? k : e, v + 1), corner(flip ? e : k, v + 1), 0, 0}, depth});
          out.push_back({{corner(flip ? e : k, v), corner(flip ? k : e, v), 0, 0}, depth});
          k = e;
        }
        u = end;
      }
  }
  return out;
}

PixelMask complement(const PixelMask& m) {
  PixelMask out(m.width, m.height);
  for (std::size_t p = 0; p < m.on.size(); ++p) out.on[p] = !m.on[p];
  return out;
}

}  // namespace

UnknownPixels parse_unknown_pixels(const std::string& name) {
  if (name == "may-be-free") return UnknownPixels::MayBeFree;
  if (name == "obstacle") return UnknownPixels::Obstacle;
  throw InvalidWorkspace("unknown pixels: expected may-be-free or obstacle, found '" + name + "'");
}

const char* to_string(UnknownPixels u) { return u == UnknownPixels::Obstacle ? "obstacle" : "may-be-free"; }

ThinWalls parse_thin_walls(const std::string& name) {
  if (name == "may-have-gaps") return ThinWalls::MayHaveGaps;
  if (name == "solid") return ThinWalls::Solid;
  throw InvalidWorkspace("thin walls: expected may-have-gaps or solid, found '" + name + "'");
}

const char* to_string(ThinWalls t) { return t == ThinWalls::Solid ? "solid" : "may-have-gaps"; }

MapInterval occupancy_to_map(const OccupancyGrid& given, const OccupancyOptions& o) {
  // C6′ is C6 on the grid whose unknown pixels are occupied.
  const bool unknown_blocks = o.unknown == UnknownPixels::Obstacle;
  OccupancyGrid closed;
  if (unknown_blocks) {
    closed = given;
    std::replace(closed.cells.begin(), closed.cells.end(), Occupancy::Unknown, Occupancy::Occupied);
  }
  const OccupancyGrid& g = unknown_blocks ? closed : given;
  if (g.width <= 0 || g.height <= 0 || g.cells.size() != static_cast<std::size_t>(g.width) * g.height)
    throw InvalidWorkspace(g.name + ": empty or inconsistent occupancy grid");
  // Masks, component labels and the half-pixel lattice of the nominal map: about 48 bytes a pixel.
  constexpr double kBytesPerPixel = 48, kMaxBytes = 2048.0 * 1024 * 1024;
  const double need = kBytesPerPixel * (g.width + 4.0) * (g.height + 4.0);
  if (need > kMaxBytes)
    throw ResourceLimit(g.name + ": an occupancy grid of " + std::to_string(g.width) + " x " + std::to_string(g.height) +
                        " pixels needs about " + std::to_string(static_cast<long>(need / 1048576)) +
                        " MiB to trace, over the limit of 2048 MiB (about 44 million pixels)");
  // Mask pixel (i + F, j + F) is image pixel (col i, row height − 1 − j); the frame of F off
  // pixels stands for "outside the image", which counts as occupied: its inner ring may hold a
  // wall face, its outer ring keeps every traced set off the mask's edge.
  constexpr int F = 2;
  const int nx = g.width + 2 * F, ny = g.height + 2 * F;
  PixelMask free(nx, ny), open(nx, ny), occupied(nx, ny);
  for (int row = 0; row < g.height; ++row)
    for (int col = 0; col < g.width; ++col) {
      const Occupancy c = g.at(col, row);
      free.set(col + F, g.height - 1 - row + F, c == Occupancy::Free);
      open.set(col + F, g.height - 1 - row + F, c != Occupancy::Occupied);
      occupied.set(col + F, g.height - 1 - row + F, c == Occupancy::Occupied);
    }
  char clearance[32];
  std::snprintf(clearance, sizeof clearance, "%g", o.clearance);
  if (!std::isfinite(o.clearance) || o.clearance < 0)
    throw InvalidWorkspace(g.name + ": the clearance must be finite and >= 0 m, found " + clearance);
  const PixelMask image_open = open;
  PixelMask blocked = complement(open);  // occupied pixels and the frame
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (i == 0 || j == 0 || i == nx - 1 || j == ny - 1) blocked.set(i, j, false);
  const PixelMask free_pixels = free;
  detail::make_well_composed(free, Bias::Shrink);
  std::vector<std::size_t> sizes;
  std::vector<int> labels = detail::label_components(free, sizes);
  if (sizes.empty()) throw InvalidWorkspace(g.name + ": the occupancy grid has no free pixel");
  const Lattice to_world = grid_lattice(g, 1, F);
  int keep = largest(sizes);
  std::string where = "the largest free region";
  std::optional<std::pair<int, int>> seed_pixel;
  if (o.seed) {
    const auto [i, j] = grid_coordinates(g, *o.seed);
    const int mi = static_cast<int>(std::floor(i)) + F, mj = static_cast<int>(std::floor(j)) + F;
    if (!(i >= 0 && j >= 0 && i < g.width && j < g.height) || !free.at(mi, mj))
      throw InvalidWorkspace(g.name + ": the seed (" + std::to_string(o.seed->x) + ", " + std::to_string(o.seed->y) +
                             ") is not on a free pixel");
    keep = labels[static_cast<std::size_t>(mj) * nx + mi];
    seed_pixel = {mi, mj};
    where = "the free region holding the seed (" + std::to_string(o.seed->x) + ", " + std::to_string(o.seed->y) + ")";
  }
  detail::keep_component(free, labels, keep);
  std::size_t any = 0;
  while (!free.on[any]) ++any;

  // The robot's region R: the pixels not occupied 8-connected to W⁻ (made well-composed, its
  // 4-components are its 8-components); `home` = R and the occupied (or frame) pixels that touch
  // it, where it may stand.
  detail::make_well_composed(open, Bias::Grow);
  labels = detail::label_components(open, sizes);
  detail::keep_component(open, labels, labels[any]);
  const PixelMask region = open;
  // `m` grown by the blocked pixels that touch it, with `also` added, made well-composed, the
  // component holding W⁻.
  auto grown_component = [&](PixelMask m, const PixelMask* also, const PixelMask& into) {
    m = grow8(m, into);
    if (also)
      for (std::size_t p = 0; p < m.on.size(); ++p) m.on[p] = m.on[p] || also->on[p];
    detail::make_well_composed(m, Bias::Grow);
    labels = detail::label_components(m, sizes);
    detail::keep_component(m, labels, labels[any]);
    return m;
  };
  const PixelMask home = grown_component(region, nullptr, blocked);
  // W⁺: R and every free pixel grown by the pixels that touch one, blocked or unknown (a wall face
  // may lie anywhere inside them), the part joined to `home`. Free pixels walled off from R are
  // free space a ray once reached: growth from them may open a way through, and an unknown pixel
  // beside them may hold free space too (a rough world of tb3_sandbox whose ray crossed a freed wall
  // pixel, a walled-off free pixel and the unknown pixel beside it lost its truth when only
  // blocked pixels were added); unknown space farther from them stays out (proofs/04 C6).
  PixelMask reached = free_pixels, beside = blocked;
  for (std::size_t p = 0; p < reached.on.size(); ++p) {
    reached.on[p] = reached.on[p] || region.on[p];
    beside.on[p] = beside.on[p] || (image_open.on[p] && !free_pixels.on[p]);
  }
  open = grown_component(std::move(reached), &home, beside);

  // Positions: free pixels, and the part of a bordering occupied pixel in front of its wall face.
  auto raster = std::make_shared<PixelRaster>();
  raster->width = nx;
  raster->height = ny;
  raster->resolution = g.resolution;
  raster->yaw = g.origin_yaw;
  const Point2 corner = to_world(IPoint{0, 0});
  raster->origin_x = corner.x;
  raster->origin_y = corner.y;
  const PixelMask stand = grow8(free_pixels, blocked);
  raster->on.resize(stand.on.size());
  for (std::size_t p = 0; p < stand.on.size(); ++p) raster->on[p] = stand.on[p] && home.on[p];
  if (o.clearance > 0)
    keep_clear_positions(raster->on, nx, ny, occupied, image_open, o.clearance / g.resolution, seed_pixel,
                         g.name + ": clearance " + clearance + " m");

  // Nominal: pixels not occupied grown by half a pixel, on the lattice of half pixels.
  PixelMask half(2 * nx, 2 * ny), half_blocked(2 * nx, 2 * ny);
  const std::size_t wide = 2 * static_cast<std::size_t>(nx);
  for (std::size_t j = 0; j < static_cast<std::size_t>(ny); ++j) {
    std::uint8_t* h0 = half.on.data() + 2 * j * wide;
    std::uint8_t* b0 = half_blocked.on.data() + 2 * j * wide;
    for (std::size_t i = 0; i < static_cast<std::size_t>(nx); ++i) {
      const std::uint8_t in_region = region.on[j * nx + i] != 0;
      h0[2 * i] = h0[2 * i + 1] = in_region;
      b0[2 * i] = b0[2 * i + 1] = home.on[j * nx + i] && !in_region;
    }
    std::copy_n(h0, wide, h0 + wide);  // the same row twice
    std::copy_n(b0, wide, b0 + wide);
  }
  half = grow8(half, half_blocked);
  // Every occupied pixel holds part of an obstacle (M5): one that growth from two sides would clear
  // (a wall one pixel thick, a speckle) keeps its faces on its edges, or rays the robot's sensor
  // stops at would pass it in the predictions, and the estimates would fit a world with no such wall.
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i)
      if (half_blocked.at(2 * i, 2 * j) && occupied.at(i, j) && half.at(2 * i, 2 * j) && half.at(2 * i + 1, 2 * j) &&
          half.at(2 * i, 2 * j + 1) && half.at(2 * i + 1, 2 * j + 1))
        for (int b = 0; b < 2; ++b)
          for (int a = 0; a < 2; ++a) half.set(2 * i + a, 2 * j + b, false);
  detail::make_well_composed(half, Bias::Grow);
  labels = detail::label_components(half, sizes);
  const std::size_t any_x = any % nx, any_y = any / nx;
  detail::keep_component(half, labels, labels[(2 * any_y) * (2 * nx) + 2 * any_x]);

  // Seams: a pixel edge between two occupied pixels of W⁺ that no free pixel and no pixel of R
  // touches both of; such a pixel would be one of the four beside the edge's two pixels.
  std::vector<Edge> walls;
  const auto unoccupied = [&](int i, int j) { return free_pixels.at(i, j) || region.at(i, j); };
  auto seam = [&](int i0, int j0, int i1, int j1, int di, int dj) {  // pixels (i0, j0), (i1, j1); (di, dj) across
    if (!open.at(i0, j0) || !open.at(i1, j1) || unoccupied(i0, j0) || unoccupied(i1, j1)) return false;
    return !unoccupied(i0 + di, j0 + dj) && !unoccupied(i0 - di, j0 - dj) && !unoccupied(i1 + di, j1 + dj) &&
           !unoccupied(i1 - di, j1 - dj);
  };
  for (int i = 0; i + 1 < nx; ++i)  // vertical edges x = i + 1, merged along y
    for (int j = 0; j < ny;) {
      if (!seam(i, j, i + 1, j, 0, 1)) {
        ++j;
        continue;
      }
      int k = j;
      while (k < ny && seam(i, k, i + 1, k, 0, 1)) ++k;
      walls.push_back({to_world({i + 1, j}), to_world({i + 1, k}), 0, 0});
      j = k;
    }
  for (int j = 0; j + 1 < ny; ++j)  // horizontal edges y = j + 1, merged along x
    for (int i = 0; i < nx;) {
      if (!seam(i, j, i, j + 1, 1, 0)) {
        ++i;
        continue;
      }
      int k = i;
      while (k < nx && seam(k, j, k, j + 1, 1, 0)) ++k;
      walls.push_back({to_world({i, j + 1}), to_world({k, j + 1}), 0, 0});
      i = k;
    }

  std::vector<WallStrip> strips;
  if (o.thin_walls == ThinWalls::Solid) strips = wall_strips(occupied, image_open, to_world, g.resolution);

  // W⁻ keeps its pixel edges: cutting the corners of its staircases lowers every lower bound of h
  // near a wall that is not axis-aligned by up to a pixel, which cost more than its fewer edges
  // saved (bench --real-maps, 20 poses: tb3_sandbox 486 -> 206 median voxels, the warehouse
  // 41 -> 13, the depot 18 -> 14, at about the same time over the lab's).
  Workspace wi = trace(free, Bias::Shrink, 0, to_world, g.name + " (certainly free pixels)");
  Workspace wo = trace(open, Bias::Grow, o.simplify_pixels, to_world, g.name + " (possibly free space)");
  Workspace wn = trace(half, Bias::Shrink, o.simplify_pixels, grid_lattice(g, 2, F), g.name + " (nominal walls)");
  wi.set_name(g.name);
  wo.set_name(g.name);
  wn.set_name(g.name);
  std::string note = unknown_blocks ? "the free pixels, and the occupied or unknown pixels bordering them, connected to " +
                                          where + " (unknown pixels read as obstacles, AMCL's convention)"
                                    : "the free pixels, and the occupied pixels bordering them, connected to " + where +
                                          " (unknown pixels hold no position)";
  if (o.thin_walls == ThinWalls::Solid) note += "; straight runs of occupied pixels read as solid walls";
  if (o.clearance > 0)
    note += std::string("; the sensor at least ") + clearance + " m from every obstacle, reachable at that clearance";
  return MapInterval(std::move(wn), std::move(wi), std::move(wo), std::move(raster), std::move(note), std::move(walls),
                     std::move(strips));
}

Workspace occupancy_world(const OccupancyGrid& g, int quarters, Point2 at) {
  if (quarters < 0 || quarters > 3) throw InvalidWorkspace(g.name + ": a world grows free pixels by 0 to 3 quarters");
  constexpr int S = 4, F = 1;  // sub-pixels per pixel; a frame of one pixel keeps rings off the edge
  const int nx = (g.width + 2 * F) * S, ny = (g.height + 2 * F) * S;
  PixelMask world(nx, ny), occupied(nx, ny);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      const int col = i / S - F, row = g.height - 1 - (j / S - F);
      if (col < 0 || row < 0 || col >= g.width || row >= g.height) continue;
      const Occupancy c = g.at(col, row);
      world.set(i, j, c == Occupancy::Free);
      occupied.set(i, j, c == Occupancy::Occupied);
    }
  for (int q = 0; q < quarters; ++q) world = grow8(world, occupied);
  // Every occupied pixel keeps part of its obstacle (the model's surface inside it): a pixel that
  // growth from two sides would clear keeps its face on its edge instead.
  for (int pj = F; pj < ny / S - F; ++pj)
    for (int pi = F; pi < nx / S - F; ++pi) {
      if (!occupied.at(pi * S, pj * S)) continue;
      bool cleared = true;
      for (int b = 0; b < S && cleared; ++b)
        for (int a = 0; a < S && cleared; ++a) cleared = world.at(pi * S + a, pj * S + b);
      if (cleared)
        for (int b = 0; b < S; ++b)
          for (int a = 0; a < S; ++a) world.set(pi * S + a, pj * S + b, false);
    }
  // By addition: the free pixels stay in the world (M1).
  detail::make_well_composed(world, Bias::Grow);
  const auto [gi, gj] = grid_coordinates(g, at);
  const int ai = static_cast<int>(std::floor(gi * S + F * S)), aj = static_cast<int>(std::floor(gj * S + F * S));
  std::vector<std::size_t> sizes;
  const std::vector<int> labels = detail::label_components(world, sizes);
  if (!world.at(ai, aj))
    throw InvalidWorkspace(g.name + ": the point (" + std::to_string(at.x) + ", " + std::to_string(at.y) + ") is not free");
  detail::keep_component(world, labels, labels[static_cast<std::size_t>(aj) * nx + ai]);
  Workspace w = trace(world, Bias::Shrink, 0, grid_lattice(g, S, F), g.name + " (a world of its grid)");
  w.set_name(g.name + " (world, faces " + std::to_string(quarters) + "/4 pixel inside)");
  return w;
}

}  // namespace fdml
