#include "fdml/geometry/workspace.hpp"

#include <gmpxx.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <sstream>
#include <unordered_map>

#include "fdml/error.hpp"
#include "fdml/geometry/predicates.hpp"

namespace fdml {

double signed_area(const Ring& ring) {
  // Exact (rational) shoelace, rounded once: the double sum cancels badly for thin or far rings.
  mpq_class twice(0);
  for (std::size_t i = 0, n = ring.size(); i < n; ++i) {
    const Point2 a = ring[i], b = ring[(i + 1) % n];
    twice += mpq_class(a.x) * mpq_class(b.y) - mpq_class(b.x) * mpq_class(a.y);
  }
  return 0.5 * twice.get_d();
}

namespace {

class Diagnostics {
 public:
  explicit Diagnostics(const RingSource& src) : src_(src) {}

  std::string where(int ring, int vertex) const {
    std::ostringstream s;
    s << src_.file;
    if (ring < static_cast<int>(src_.lines.size()) &&
        vertex < static_cast<int>(src_.lines[ring].size()))
      s << ":" << src_.lines[ring][vertex];
    return s.str();
  }
  std::string line_of(int ring, int vertex) const {
    if (ring < static_cast<int>(src_.lines.size()) &&
        vertex < static_cast<int>(src_.lines[ring].size()))
      return "line " + std::to_string(src_.lines[ring][vertex]);
    return "ring " + std::to_string(ring) + " vertex " + std::to_string(vertex);
  }
  static std::string ring_name(int ring) {
    return ring == 0 ? std::string("outer ring") : "hole " + std::to_string(ring);
  }
  [[noreturn]] void fail(int ring, int vertex, const std::string& reason) const {
    throw InvalidWorkspace(where(ring, vertex) + ": " + reason);
  }
  [[noreturn]] void fail_file(const std::string& reason) const {
    throw InvalidWorkspace(src_.file + ": " + reason);
  }

 private:
  const RingSource& src_;
};

// Uniform-grid search for pairs of boundary edges that meet where they should not.
void check_crossings(const std::vector<Edge>& edges, const std::vector<int>& ring_sizes,
                     const BBox2& box, const Diagnostics& diag) {
  const std::size_t m = edges.size();
  const int g = std::clamp(static_cast<int>(std::sqrt(static_cast<double>(m))), 1, 2048);
  const double sx = box.width() > 0 ? g / box.width() : 0, sy = box.height() > 0 ? g / box.height() : 0;
  auto cell = [&](double v, double lo, double s) {
    return cell_index((v - lo) * s, g);
  };
  std::vector<std::vector<std::uint32_t>> buckets(static_cast<std::size_t>(g) * g);
  for (std::uint32_t e = 0; e < m; ++e) {
    const Edge& ed = edges[e];
    // Cells are widened by one on each side so that rounding in the cell index cannot hide a pair.
    const int i0 = std::max(0, cell(std::min(ed.a.x, ed.b.x), box.xmin, sx) - 1);
    const int i1 = std::min(g - 1, cell(std::max(ed.a.x, ed.b.x), box.xmin, sx) + 1);
    const int j0 = std::max(0, cell(std::min(ed.a.y, ed.b.y), box.ymin, sy) - 1);
    const int j1 = std::min(g - 1, cell(std::max(ed.a.y, ed.b.y), box.ymin, sy) + 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) buckets[static_cast<std::size_t>(j) * g + i].push_back(e);
  }
  auto adjacent = [&](const Edge& p, const Edge& q) {
    if (p.ring != q.ring) return false;
    const int n = ring_sizes[p.ring];
    return (p.index + 1) % n == q.index || (q.index + 1) % n == p.index;
  };
  std::vector<std::uint32_t> seen_with(m, UINT32_MAX);
  for (std::uint32_t e = 0; e < m; ++e) {
    const Edge& p = edges[e];
    // Re-derive e's cells and test against every later edge sharing one.
    const int i0 = std::max(0, cell(std::min(p.a.x, p.b.x), box.xmin, sx) - 1);
    const int i1 = std::min(g - 1, cell(std::max(p.a.x, p.b.x), box.xmin, sx) + 1);
    const int j0 = std::max(0, cell(std::min(p.a.y, p.b.y), box.ymin, sy) - 1);
    const int j1 = std::min(g - 1, cell(std::max(p.a.y, p.b.y), box.ymin, sy) + 1);
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i)
        for (std::uint32_t f : buckets[static_cast<std::size_t>(j) * g + i]) {
          if (f <= e || seen_with[f] == e) continue;
          seen_with[f] = e;
          const Edge& q = edges[f];
          bool bad;
          if (adjacent(p, q)) {
            // Adjacent edges share one vertex; they are bad only if they fold back onto each other.
            const bool p_then_q = (p.index + 1) % ring_sizes[p.ring] == q.index;
            const Edge& first = p_then_q ? p : q;
            const Edge& second = p_then_q ? q : p;
            bad = orientation(first.a, first.b, second.b) == 0 &&
                  (on_segment(second.b, first.a, first.b) || on_segment(first.a, second.a, second.b));
          } else {
            bad = segments_intersect(p.a, p.b, q.a, q.b);
          }
          if (!bad) continue;
          const std::string lp = diag.line_of(p.ring, p.index), lq = diag.line_of(q.ring, q.index);
          if (p.ring == q.ring)
            diag.fail(p.ring, p.index,
                      "self-intersecting " + Diagnostics::ring_name(p.ring) + ": the edge starting at " +
                          lp + " meets the edge starting at " + lq);
          if (p.ring == 0 || q.ring == 0) {
            const Edge& h = p.ring == 0 ? q : p;
            diag.fail(h.ring, h.index,
                      Diagnostics::ring_name(h.ring) + " crosses or touches the outer ring (edges at " +
                          lp + " and " + lq + ")");
          }
          diag.fail(p.ring, p.index,
                    "holes " + std::to_string(p.ring) + " and " + std::to_string(q.ring) +
                        " overlap or touch (edges at " + lp + " and " + lq + ")");
        }
  }
}

constexpr double kMaxCoordinate = 1e150;

// Exact orientation of a simple ring: the turn at its lowest-then-leftmost vertex, which is convex.
// (The shoelace sum can underflow or cancel for extreme coordinates.)
bool is_counter_clockwise(const Ring& ring) {
  std::size_t m = 0;
  for (std::size_t v = 1; v < ring.size(); ++v)
    if (ring[v].y < ring[m].y || (ring[v].y == ring[m].y && ring[v].x < ring[m].x)) m = v;
  const std::size_t n = ring.size();
  return orientation(ring[(m + n - 1) % n], ring[m], ring[(m + 1) % n]) > 0;
}

Location locate_in_ring(const Ring& ring, Point2 p, bool& inside) {
  inside = false;
  const std::size_t n = ring.size();
  for (std::size_t i = 0, j = n - 1; i < n; j = i++) {
    if (on_edge_or_crossing(p, ring[j], ring[i], inside)) return Location::Boundary;
  }
  return inside ? Location::Inside : Location::Outside;
}

}  // namespace

Workspace Workspace::from_rings(std::vector<Ring> rings, const RingSource& source) {
  Diagnostics diag(source);
  if (rings.empty()) diag.fail_file("no vertices: the workspace needs an outer ring");
  for (std::size_t r = 0; r < rings.size(); ++r) {
    Ring& ring = rings[r];
    const int ri = static_cast<int>(r);
    for (std::size_t v = 0; v < ring.size(); ++v) {
      if (!std::isfinite(ring[v].x) || !std::isfinite(ring[v].y))
        diag.fail(ri, static_cast<int>(v), "non-finite coordinate (NaN or infinity)");
      // Squared distances must stay finite for the interval bounds to mean anything.
      if (std::abs(ring[v].x) > kMaxCoordinate || std::abs(ring[v].y) > kMaxCoordinate)
        diag.fail(ri, static_cast<int>(v), "coordinate magnitude above 1e150 (squared distances would overflow)");
    }
    if (ring.size() >= 2 && ring.front() == ring.back()) ring.pop_back();  // explicitly closed ring
    if (ring.size() < 3)
      diag.fail(ri, 0,
                Diagnostics::ring_name(ri) + " has " + std::to_string(ring.size()) +
                    " distinct vertices; at least 3 are needed");
    for (std::size_t v = 0; v < ring.size(); ++v)
      if (ring[v] == ring[(v + 1) % ring.size()])
        diag.fail(ri, static_cast<int>((v + 1) % ring.size()), "repeated consecutive vertex");
  }
  std::vector<int> ring_sizes;
  for (const Ring& ring : rings) ring_sizes.push_back(static_cast<int>(ring.size()));

  BBox2 box{std::numeric_limits<double>::infinity(), std::numeric_limits<double>::infinity(),
            -std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
  for (const Point2& p : rings.front()) {
    box.xmin = std::min(box.xmin, p.x);
    box.xmax = std::max(box.xmax, p.x);
    box.ymin = std::min(box.ymin, p.y);
    box.ymax = std::max(box.ymax, p.y);
  }
  auto collinear = [](const Ring& ring) {
    for (std::size_t v = 2; v < ring.size(); ++v)
      if (orientation(ring[0], ring[1], ring[v]) != 0) return false;
    return true;
  };
  for (std::size_t r = 0; r < rings.size(); ++r)
    if (collinear(rings[r]))
      diag.fail(static_cast<int>(r), 0, Diagnostics::ring_name(static_cast<int>(r)) + " has zero area");

  if (std::max(box.width(), box.height()) < 1e-100)
    diag.fail_file("workspace extent below 1e-100 (squared distances would underflow)");
  std::vector<Edge> all;
  for (std::size_t r = 0; r < rings.size(); ++r)
    for (std::size_t v = 0; v < rings[r].size(); ++v)
      all.push_back({rings[r][v], rings[r][(v + 1) % rings[r].size()], static_cast<int>(r),
                     static_cast<int>(v)});
  check_crossings(all, ring_sizes, box, diag);

  // Rings are now simple and pairwise disjoint, so one vertex decides containment.
  for (std::size_t r = 1; r < rings.size(); ++r) {
    bool in = false;
    if (locate_in_ring(rings.front(), rings[r].front(), in) != Location::Inside)
      diag.fail(static_cast<int>(r), 0, "hole " + std::to_string(r) + " lies outside the outer ring");
    for (std::size_t s = 1; s < rings.size(); ++s) {
      if (s == r) continue;
      if (locate_in_ring(rings[s], rings[r].front(), in) == Location::Inside)
        diag.fail(static_cast<int>(r), 0,
                  "holes " + std::to_string(r) + " and " + std::to_string(s) +
                      " overlap (hole " + std::to_string(r) + " lies inside hole " +
                      std::to_string(s) + ")");
    }
  }

  Workspace w;
  double area = 0;
  for (std::size_t r = 0; r < rings.size(); ++r) {
    Ring& ring = rings[r];
    const bool want_ccw = r == 0;
    if (is_counter_clockwise(ring) != want_ccw) std::reverse(ring.begin(), ring.end());
    const double a = signed_area(ring);
    area += r == 0 ? std::abs(a) : -std::abs(a);
  }
  w.rings_ = std::move(rings);
  for (std::size_t r = 0; r < w.rings_.size(); ++r)
    for (std::size_t v = 0; v < w.rings_[r].size(); ++v)
      w.edges_.push_back({w.rings_[r][v], w.rings_[r][(v + 1) % w.rings_[r].size()],
                          static_cast<int>(r), static_cast<int>(v)});
  w.bbox_ = box;
  w.area_ = area;
  w.name_ = source.file;
  return w;
}

Location Workspace::locate(Point2 p) const {
  bool in = false;
  const Location outer = locate_in_ring(rings_.front(), p, in);
  if (outer != Location::Inside) return outer;
  for (std::size_t r = 1; r < rings_.size(); ++r) {
    const Location l = locate_in_ring(rings_[r], p, in);
    if (l == Location::Boundary) return l;
    if (l == Location::Inside) return Location::Outside;
  }
  return Location::Inside;
}

double distance_to_segment(Point2 p, Point2 a, Point2 b) {
  const double dx = b.x - a.x, dy = b.y - a.y, l2 = dx * dx + dy * dy;
  const double t = l2 > 0 ? std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / l2, 0.0, 1.0) : 0.0;
  return std::hypot(p.x - (a.x + t * dx), p.y - (a.y + t * dy));
}

}  // namespace fdml
