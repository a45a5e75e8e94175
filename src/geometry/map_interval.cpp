#include "fdml/geometry/map_interval.hpp"

#include <algorithm>
#include <cmath>
#include <functional>

#include "fdml/error.hpp"
#include "geometry/pixel_rings.hpp"

namespace fdml {

using detail::Bias;
using detail::IPoint;
using detail::IRing;
using detail::PixelMask;

MapInterval::MapInterval(Workspace w) : nominal_(std::make_shared<const Workspace>(std::move(w))) {}

MapInterval::MapInterval(Workspace nominal, Workspace inner, Workspace outer)
    : nominal_(std::make_shared<const Workspace>(std::move(nominal))),
      inner_(std::make_shared<const Workspace>(std::move(inner))),
      outer_(std::make_shared<const Workspace>(std::move(outer))) {}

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
  const double magnitude = std::max({std::abs(b.xmin), std::abs(b.xmax), std::abs(b.ymin), std::abs(b.ymax)}) + extent;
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

MapInterval occupancy_to_map(const OccupancyGrid& g, const OccupancyOptions& o) {
  if (g.width <= 0 || g.height <= 0 || g.cells.size() != static_cast<std::size_t>(g.width) * g.height)
    throw InvalidWorkspace(g.name + ": empty or inconsistent occupancy grid");
  // Mask pixel (i + 1, j + 1) is image pixel (col i, row height − 1 − j); the one-pixel frame of
  // off pixels stands for "outside the image", which counts as occupied.
  const int nx = g.width + 2, ny = g.height + 2;
  PixelMask free(nx, ny), open(nx, ny);
  for (int row = 0; row < g.height; ++row)
    for (int col = 0; col < g.width; ++col) {
      const Occupancy c = g.at(col, row);
      free.set(col + 1, g.height - row, c == Occupancy::Free);
      open.set(col + 1, g.height - row, c != Occupancy::Occupied);
    }
  detail::make_well_composed(free, Bias::Shrink);
  std::vector<std::size_t> sizes;
  std::vector<int> labels = detail::label_components(free, sizes);
  if (sizes.empty()) throw InvalidWorkspace(g.name + ": the occupancy grid has no free pixel");
  const double c = std::cos(g.origin_yaw), sn = std::sin(g.origin_yaw);
  const bool rotated = g.origin_yaw != 0;
  const Lattice to_world = [&](IPoint p) {
    const double u = static_cast<double>(p.x - 1) * g.resolution, v = static_cast<double>(p.y - 1) * g.resolution;
    if (!rotated) return Point2{g.origin_x + u, g.origin_y + v};
    return Point2{g.origin_x + c * u - sn * v, g.origin_y + sn * u + c * v};
  };
  int keep = largest(sizes);
  if (o.seed) {
    const double u = o.seed->x - g.origin_x, v = o.seed->y - g.origin_y;
    const double i = (c * u + sn * v) / g.resolution, j = (-sn * u + c * v) / g.resolution;
    const int mi = static_cast<int>(std::floor(i)) + 1, mj = static_cast<int>(std::floor(j)) + 1;
    if (!(i >= 0 && j >= 0 && i < g.width && j < g.height) || !free.at(mi, mj))
      throw InvalidWorkspace(g.name + ": the seed (" + std::to_string(o.seed->x) + ", " + std::to_string(o.seed->y) +
                             ") is not on a free pixel");
    keep = labels[static_cast<std::size_t>(mj) * nx + mi];
  }
  detail::keep_component(free, labels, keep);
  std::size_t any = 0;
  while (!free.on[any]) ++any;

  detail::make_well_composed(open, Bias::Grow);
  labels = detail::label_components(open, sizes);
  detail::keep_component(open, labels, labels[any]);

  Workspace wi = trace(free, Bias::Shrink, o.simplify_pixels, to_world, g.name + " (certainly free pixels)");
  Workspace wo = trace(open, Bias::Grow, o.simplify_pixels, to_world, g.name + " (pixels not certainly occupied)");
  wi.set_name(g.name);
  wo.set_name(g.name);
  Workspace nominal = wo;
  return MapInterval(std::move(nominal), std::move(wi), std::move(wo));
}

}  // namespace fdml
