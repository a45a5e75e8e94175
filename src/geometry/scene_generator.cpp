#include "fdml/geometry/scene_generator.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "fdml/error.hpp"
#include "geometry/pixel_rings.hpp"

namespace fdml {
namespace {

Ring star_polygon(Rng& rng, int n, double radius, double roughness, Point2 centre) {
  std::vector<double> angles(n);
  // Jittered angles keep every gap well below π, so the star polygon is simple.
  for (int i = 0; i < n; ++i)
    angles[i] = 2 * std::numbers::pi * (i + rng.uniform(0.05, 0.95)) / n;
  Ring ring;
  for (double a : angles) {
    const double r = radius * rng.uniform(1 - roughness, 1 + roughness);
    ring.push_back({centre.x + r * std::cos(a), centre.y + r * std::sin(a)});
  }
  return ring;
}

double distance_to_ring(Point2 p, const Ring& r) {
  double d = INFINITY;
  for (std::size_t i = 0; i < r.size(); ++i) d = std::min(d, distance_to_segment(p, r[i], r[(i + 1) % r.size()]));
  return d;
}

// A hole drawn about centre c contains c and the disc of radius `inner` about it, and lies in the
// disc of radius `outer`.
struct Disc {
  Point2 c;
  double inner, outer;
};

Disc disc_of(const Ring& hole, Point2 c) {
  double outer = 0;
  for (const Point2& v : hole) outer = std::max(outer, std::hypot(v.x - c.x, v.y - c.y));
  return {c, distance_to_ring(c, hole), outer};
}

enum class Fit { Valid, Invalid, Unknown };

// What the discs alone settle about adding hole h, with a margin far above the rounding of these
// doubles; Workspace::from_rings decides the rest. Dense holes would otherwise cost a full
// validation of every ring per try. `near` receives the placed holes whose discs come within the
// margin of h's: the only ones that can cross or hold it.
Fit fits(const Disc& h, const Workspace& outer, const std::vector<Disc>& placed, double scale,
         std::vector<std::size_t>& near) {
  const double margin = 1e-9 * scale;
  near.clear();
  if (outer.locate(h.c) != Location::Inside) return Fit::Invalid;  // the hole holds c
  const bool clear_of_outer = distance_to_ring(h.c, outer.rings().front()) > h.outer + margin;
  for (std::size_t j = 0; j < placed.size(); ++j) {
    const Disc& d = placed[j];
    const double gap = std::hypot(h.c.x - d.c.x, h.c.y - d.c.y);
    if (gap < h.inner - margin || gap < d.inner - margin) return Fit::Invalid;  // one holds the other's centre
    if (gap <= h.outer + d.outer + margin) near.push_back(j);
  }
  return clear_of_outer && near.empty() ? Fit::Valid : Fit::Unknown;
}

}  // namespace

Workspace generate_scene(std::uint64_t seed, const SceneOptions& opt) {
  if (opt.vertices < 3 || opt.vertices > kMaxSceneVertices)
    throw InvalidWorkspace("generate_scene: vertices must be in [3, " + std::to_string(kMaxSceneVertices) + "], found " +
                           std::to_string(opt.vertices));
  if (opt.holes < 0 || opt.holes > kMaxSceneHoles)
    throw InvalidWorkspace("generate_scene: holes must be in [0, " + std::to_string(kMaxSceneHoles) + "], found " +
                           std::to_string(opt.holes));
  if (opt.hole_vertices < 3 || opt.hole_vertices > kMaxSceneVertices)
    throw InvalidWorkspace("generate_scene: hole vertices must be in [3, " + std::to_string(kMaxSceneVertices) + "]");
  // Areas of polygons far below 1e-100 underflow, and every one would be refused as degenerate.
  if (!(opt.mean_radius >= 1e-100 && opt.mean_radius <= 1e100))
    throw InvalidWorkspace("generate_scene: the radius must be in [1e-100, 1e100]");
  if (!(opt.roughness >= 0 && opt.roughness < 1) || !(opt.hole_radius > 0 && opt.hole_radius < 1))
    throw InvalidWorkspace("generate_scene: roughness must be in [0, 1) and the hole radius in (0, 1)");
  Rng rng(seed);
  // Placing holes is what fails, and dense holes fail in every attempt: the tries are counted
  // over all of them.
  long tries_left = 10L * 200 * (opt.holes + 1);
  for (int attempt = 0; attempt < 100 && tries_left > 0; ++attempt) {
    std::vector<Ring> rings{star_polygon(rng, opt.vertices, opt.mean_radius, opt.roughness, {0, 0})};
    try {
      Workspace outer = Workspace::from_rings(rings);
      std::vector<Disc> placed;
      std::vector<std::size_t> near_holes;
      for (int tries = 0; static_cast<int>(placed.size()) < opt.holes && tries < 200 * (opt.holes + 1) && tries_left > 0;
           ++tries, --tries_left) {
        const BBox2 b = outer.bbox();
        const Point2 c{rng.uniform(b.xmin, b.xmax), rng.uniform(b.ymin, b.ymax)};
        const double r = opt.hole_radius * opt.mean_radius * rng.uniform(0.6, 1.4);
        Ring hole = star_polygon(rng, opt.hole_vertices, r, 0.3, c);
        const Disc d = disc_of(hole, c);
        const Fit fit = fits(d, outer, placed, opt.mean_radius, near_holes);
        if (fit == Fit::Invalid) continue;
        if (fit == Fit::Unknown) {
          // Validity is a condition on each ring and each pair of rings: only the outer ring and
          // the holes whose discs meet this one's can object to it.
          std::vector<Ring> near{rings.front()};
          for (const std::size_t j : near_holes) near.push_back(rings[j + 1]);
          near.push_back(hole);
          try {
            Workspace::from_rings(std::move(near));
          } catch (const InvalidWorkspace&) {
            continue;
          }
        }
        rings.push_back(std::move(hole));
        placed.push_back(d);
      }
      if (static_cast<int>(placed.size()) < opt.holes) continue;
      Workspace w = Workspace::from_rings(std::move(rings));
      w.set_name("random-" + std::to_string(seed));
      return w;
    } catch (const InvalidWorkspace&) {
      continue;
    }
  }
  if (opt.holes == 0)
    throw InvalidWorkspace("generate_scene: no valid polygon found for seed " + std::to_string(seed) + " in 100 attempts");
  throw InvalidWorkspace("generate_scene: no valid scene found for seed " + std::to_string(seed) + " (" +
                         std::to_string(opt.holes) + " holes of radius " + std::to_string(opt.hole_radius) +
                         " may not fit)");
}

Workspace generate_campus(std::uint64_t seed, const CampusOptions& o) {
  if (o.columns < 1 || o.columns > 40 || o.rows < 1 || o.rows > 40)
    throw InvalidWorkspace("generate_campus: columns and rows must be in [1, 40]");
  if (!(o.building >= 8 && o.building <= 200) || !(o.gap >= 1 && o.gap <= 200) ||
      !(o.corridor >= 1 && o.corridor <= o.building / 2))
    throw InvalidWorkspace("generate_campus: building in [8, 200] m, gap in [1, 200] m, corridor in [1, building/2] m");
  constexpr double kCell = 0.25;  // metres per raster cell
  const int b = static_cast<int>(std::lround(o.building / kCell)), g = static_cast<int>(std::lround(o.gap / kCell));
  const int c = std::max(2, static_cast<int>(std::lround(o.corridor / kCell)));
  const int pitch = b + g, margin = 2;
  detail::PixelMask m(o.columns * pitch - g + 2 * margin, o.rows * pitch - g + 2 * margin);
  auto fill = [&](int i0, int j0, int i1, int j1, bool on) {  // cells [i0, i1) × [j0, j1)
    for (int j = std::max(j0, 0); j < std::min(j1, m.height); ++j)
      for (int i = std::max(i0, 0); i < std::min(i1, m.width); ++i) m.set(i, j, on);
  };
  Rng rng(seed);
  for (int by = 0; by < o.rows; ++by)
    for (int bx = 0; bx < o.columns; ++bx) {
      const int x0 = margin + bx * pitch, y0 = margin + by * pitch;
      fill(x0, y0, x0 + b, y0 + b, true);
      // Corridors to the east and north neighbours, at a random offset along the shared side.
      const int off_e = c + static_cast<int>(rng.next() % static_cast<std::uint64_t>(b - 3 * c));
      const int off_n = c + static_cast<int>(rng.next() % static_cast<std::uint64_t>(b - 3 * c));
      if (bx + 1 < o.columns) fill(x0 + b, y0 + off_e, x0 + pitch, y0 + off_e + c, true);
      if (by + 1 < o.rows) fill(x0 + off_n, y0 + b, x0 + off_n + c, y0 + pitch, true);
      // Rooms: walls one cell thick at jittered positions, each with a door of about 1 m.
      const int nx = 3 + static_cast<int>(rng.next() % 4), ny = 3 + static_cast<int>(rng.next() % 4);
      std::vector<int> xs{x0}, ys{y0};
      for (int k = 1; k < nx; ++k) xs.push_back(x0 + k * b / nx + static_cast<int>(rng.next() % 5) - 2);
      for (int k = 1; k < ny; ++k) ys.push_back(y0 + k * b / ny + static_cast<int>(rng.next() % 5) - 2);
      xs.push_back(x0 + b);
      ys.push_back(y0 + b);
      const int door = 4;
      for (int k = 1; k < nx; ++k)
        for (int r = 0; r < ny; ++r) {
          fill(xs[k], ys[r], xs[k] + 1, ys[r + 1], false);
          const int span = ys[r + 1] - ys[r] - door - 2;
          const int d = ys[r] + 1 + static_cast<int>(rng.next() % static_cast<std::uint64_t>(std::max(1, span)));
          fill(xs[k], d, xs[k] + 1, d + door, true);
        }
      for (int k = 1; k < ny; ++k)
        for (int r = 0; r < nx; ++r) {
          fill(xs[r], ys[k], xs[r + 1], ys[k] + 1, false);
          const int span = xs[r + 1] - xs[r] - door - 2;
          const int d = xs[r] + 1 + static_cast<int>(rng.next() % static_cast<std::uint64_t>(std::max(1, span)));
          fill(d, ys[k], d + door, ys[k] + 1, true);
        }
      // Furniture: 2–5 blocks per room, clear of its walls by three cells.
      for (int rx = 0; rx < nx; ++rx)
        for (int ry = 0; ry < ny; ++ry) {
          const int w = xs[rx + 1] - xs[rx] - 2, h = ys[ry + 1] - ys[ry] - 2;
          const int items = 2 + static_cast<int>(rng.next() % 4);
          for (int t = 0; t < items && w > 14 && h > 14; ++t) {
            const int fw = 2 + static_cast<int>(rng.next() % 6), fh = 2 + static_cast<int>(rng.next() % 6);  // w − fw − 6 ≥ 1
            const int fx = xs[rx] + 1 + 3 + static_cast<int>(rng.next() % static_cast<std::uint64_t>(w - fw - 6));
            const int fy = ys[ry] + 1 + 3 + static_cast<int>(rng.next() % static_cast<std::uint64_t>(h - fh - 6));
            fill(fx, fy, fx + fw, fy + fh, false);
          }
        }
    }
  detail::make_well_composed(m, detail::Bias::Shrink);
  std::vector<std::size_t> sizes;
  const std::vector<int> labels = detail::label_components(m, sizes);
  detail::keep_component(m, labels, static_cast<int>(std::max_element(sizes.begin(), sizes.end()) - sizes.begin()));
  std::vector<Ring> rings;
  for (const detail::IRing& r : detail::trace_rings(m)) {
    Ring ring;
    ring.reserve(r.size());
    for (const detail::IPoint& p : r) ring.push_back({static_cast<double>(p.x) * kCell, static_cast<double>(p.y) * kCell});
    rings.push_back(std::move(ring));
  }
  RingSource src;
  src.file = "campus";
  Workspace w = Workspace::from_rings(std::move(rings), src);
  w.set_name("campus-" + std::to_string(seed));
  return w;
}

}  // namespace fdml
