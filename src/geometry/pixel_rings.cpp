#include "geometry/pixel_rings.hpp"

#include <algorithm>
#include <unordered_map>

#include "fdml/error.hpp"

namespace fdml::detail {
namespace {

std::int64_t cross(IPoint o, IPoint a, IPoint b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

std::int64_t twice_area(const IRing& r) {
  std::int64_t s = 0;
  for (std::size_t i = 0; i < r.size(); ++i) {
    const IPoint a = r[i], b = r[(i + 1) % r.size()];
    s += a.x * b.y - a.y * b.x;
  }
  return s;
}

// Whether p is within `dev` of the segment [a, b] (exact).
bool within(IPoint p, IPoint a, IPoint b, int dev) {
  using W = __int128;
  const W dx = b.x - a.x, dy = b.y - a.y, px = p.x - a.x, py = p.y - a.y;
  const W len2 = dx * dx + dy * dy, d2 = W(dev) * dev;
  const W t = px * dx + py * dy;
  if (t <= 0 || len2 == 0) return px * px + py * py <= d2;
  if (t >= len2) {
    const W qx = p.x - b.x, qy = p.y - b.y;
    return qx * qx + qy * qy <= d2;
  }
  const W c = px * dy - py * dx;
  return c * c <= d2 * len2;
}

// Closed triangle (a, b, c) given counter-clockwise or clockwise.
bool in_triangle(IPoint p, IPoint a, IPoint b, IPoint c) {
  const std::int64_t d1 = cross(a, b, p), d2 = cross(b, c, p), d3 = cross(c, a, p);
  const bool neg = d1 < 0 || d2 < 0 || d3 < 0, pos = d1 > 0 || d2 > 0 || d3 > 0;
  return !(neg && pos);
}

}  // namespace

std::size_t PixelMask::count() const { return static_cast<std::size_t>(std::count(on.begin(), on.end(), 1)); }

void make_well_composed(PixelMask& m, Bias bias) {
  // Block (i, j) holds pixels (i, j), (i+1, j), (i, j+1), (i+1, j+1). Blocks are visited from the
  // last to the first, and a fix revisits the four blocks around its pixel before the visit goes
  // on: the order of a stack holding every block at the start, without that stack.
  std::vector<std::pair<int, int>> work;
  auto settable = [&](int i, int j) { return i >= 0 && j >= 0 && i < m.width && j < m.height; };
  auto fix = [&](int i, int j) {
    const bool a = m.at(i, j), b = m.at(i + 1, j), c = m.at(i, j + 1), d = m.at(i + 1, j + 1);
    int pi, pj;
    if (a && d && !b && !c) {
      if (bias == Bias::Shrink) pi = i, pj = j;
      else pi = i + 1, pj = j;
    } else if (b && c && !a && !d) {
      if (bias == Bias::Shrink) pi = i + 1, pj = j;
      else pi = i, pj = j;
    } else {
      return;
    }
    // Growing never needs a pixel outside the image: there the block has no diagonal pair.
    FDML_ASSERT(settable(pi, pj));
    m.set(pi, pj, bias == Bias::Grow);
    for (int dj = -1; dj <= 0; ++dj)
      for (int di = -1; di <= 0; ++di) work.emplace_back(pi + di, pj + dj);
  };
  const std::size_t w = static_cast<std::size_t>(m.width);
  for (int j = m.height - 1; j >= -1; --j)
    for (int i = m.width - 1; i >= -1; --i) {
      // Inside the image, most blocks hold no diagonal pair: read them without bounds checks.
      if (i >= 0 && j >= 0 && i + 1 < m.width && j + 1 < m.height) {
        const std::uint8_t* p = m.on.data() + static_cast<std::size_t>(j) * w + static_cast<std::size_t>(i);
        const bool a = p[0] != 0, b = p[1] != 0, c = p[w] != 0, d = p[w + 1] != 0;
        if (!(a == d && b == c && a != b)) continue;  // fix() would leave it as it is
      }
      fix(i, j);
      while (!work.empty()) {
        const auto [wi, wj] = work.back();
        work.pop_back();
        fix(wi, wj);
      }
    }
}

std::vector<int> label_components(const PixelMask& m, std::vector<std::size_t>& sizes, Neighbours neighbours) {
  // Runs of pixels along the rows, joined by a union-find with the runs of the row below that
  // they touch: a grid's free space is long runs, so this asks a few joins a row where one per
  // pixel took a third of a large grid's load (and a flood fill pushing every pixel, half). The
  // final labels are numbered in the order of each component's first pixel, row by row, as a fill
  // from there would number them.
  const int w = m.width, h = m.height;
  struct Run {
    int j, a, b;  // pixels [a, b) of row j
  };
  std::vector<Run> runs;
  std::vector<std::size_t> row_start(static_cast<std::size_t>(h) + 1, 0);
  for (int j = 0; j < h; ++j) {
    row_start[static_cast<std::size_t>(j)] = runs.size();
    const std::uint8_t* row = m.on.data() + static_cast<std::size_t>(j) * w;
    for (int i = 0; i < w;) {
      if (!row[i]) {
        ++i;
        continue;
      }
      const int a = i;
      while (i < w && row[i]) ++i;
      runs.push_back({j, a, i});
    }
  }
  row_start[static_cast<std::size_t>(h)] = runs.size();
  std::vector<int> parent(runs.size());
  for (std::size_t r = 0; r < runs.size(); ++r) parent[r] = static_cast<int>(r);
  auto find = [&](int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  auto join = [&](int a, int b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  // Runs [a, b) and [c, d) of adjacent rows touch when they overlap, or for eight neighbours
  // when they meet at a corner.
  const int reach = neighbours == Neighbours::Eight ? 1 : 0;
  for (int j = 1; j < h; ++j) {
    std::size_t q = row_start[static_cast<std::size_t>(j) - 1];
    const std::size_t q_end = row_start[static_cast<std::size_t>(j)];
    for (std::size_t r = q_end; r < row_start[static_cast<std::size_t>(j) + 1]; ++r) {
      const Run& run = runs[r];
      while (q < q_end && runs[q].b + reach <= run.a) ++q;  // wholly left of this run
      for (std::size_t t = q; t < q_end && runs[t].a < run.b + reach; ++t) join(static_cast<int>(r), static_cast<int>(t));
    }
  }
  std::vector<int> final_id(runs.size(), -1);
  std::vector<int> label(m.on.size(), -1);
  sizes.clear();
  for (std::size_t r = 0; r < runs.size(); ++r) {
    int& id = final_id[static_cast<std::size_t>(find(static_cast<int>(r)))];
    if (id < 0) {
      id = static_cast<int>(sizes.size());
      sizes.push_back(0);
    }
    const Run& run = runs[r];
    std::fill_n(label.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(run.j) * w + run.a), run.b - run.a, id);
    sizes[static_cast<std::size_t>(id)] += static_cast<std::size_t>(run.b - run.a);
  }
  return label;
}

void keep_component(PixelMask& m, const std::vector<int>& labels, int keep) {
  for (std::size_t s = 0; s < m.on.size(); ++s) m.on[s] = labels[s] == keep;
}

std::vector<IRing> trace_rings(const PixelMask& m) {
  // A boundary edge is a side of an on pixel whose neighbour across it is off, directed so that
  // the pixel lies on its left. At a lattice vertex of a well-composed set exactly one such edge
  // leaves where one arrives, and the four pixels around the vertex say which: rings are walked
  // pixel by pixel, each side marked when walked (a table of every edge by its start vertex took
  // a tenth of a large grid's load). Rings start at the first unwalked side in the order of the
  // pixels row by row and of the sides bottom, right, top, left.
  enum Side : std::uint8_t { kBottom = 1, kRight = 2, kTop = 4, kLeft = 8 };
  const int w = m.width, h = m.height;
  std::vector<std::uint8_t> walked(m.on.size(), 0);
  auto on = [&](std::int64_t i, std::int64_t j) { return m.at(static_cast<int>(i), static_cast<int>(j)); };
  // The edge leaving vertex (x, y) once one has arrived there: its pixel and side.
  auto leaving = [&](std::int64_t x, std::int64_t y, std::int64_t& pi, std::int64_t& pj) -> Side {
    const bool ne = on(x, y), nw = on(x - 1, y), sw = on(x - 1, y - 1), se = on(x, y - 1);
    const bool bottom = ne && !se, right = nw && !ne, top = sw && !nw, left = se && !sw;
    FDML_ASSERT(bottom + right + top + left == 1);  // well-composed: one boundary edge leaves each vertex
    if (bottom) return pi = x, pj = y, kBottom;
    if (right) return pi = x - 1, pj = y, kRight;
    if (top) return pi = x - 1, pj = y - 1, kTop;
    return pi = x, pj = y - 1, kLeft;
  };
  std::vector<IRing> rings;
  IRing loop;
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      const std::size_t at = static_cast<std::size_t>(j) * w + i;
      if (!m.on[at]) continue;
      // The sides whose neighbour is off, less those walked already; most pixels have none.
      const int open = (j == 0 || !m.on[at - w] ? kBottom : 0) | (i + 1 == w || !m.on[at + 1] ? kRight : 0) |
                       (j + 1 == h || !m.on[at + w] ? kTop : 0) | (i == 0 || !m.on[at - 1] ? kLeft : 0);
      if ((open & ~walked[at]) == 0) continue;
      for (const Side first : {kBottom, kRight, kTop, kLeft}) {
        if (!(open & first) || (walked[at] & first)) continue;
        loop.clear();
        std::int64_t pi = i, pj = j;
        Side side = first;
        while (!(walked[static_cast<std::size_t>(pj) * w + pi] & side)) {
          walked[static_cast<std::size_t>(pj) * w + pi] |= side;
          // The edge's start and end vertices.
          IPoint a, b;
          switch (side) {
            case kBottom: a = {pi, pj}, b = {pi + 1, pj}; break;
            case kRight: a = {pi + 1, pj}, b = {pi + 1, pj + 1}; break;
            case kTop: a = {pi + 1, pj + 1}, b = {pi, pj + 1}; break;
            default: a = {pi, pj + 1}, b = {pi, pj}; break;
          }
          loop.push_back(a);
          side = leaving(b.x, b.y, pi, pj);
        }
        IRing ring;
        const std::size_t n = loop.size();
        for (std::size_t v = 0; v < n; ++v) {
          const IPoint p = loop[v == 0 ? n - 1 : v - 1], q = loop[v], r = loop[v + 1 == n ? 0 : v + 1];
          if (cross(p, q, r) != 0) ring.push_back(q);
        }
        rings.push_back(std::move(ring));
      }
    }
  std::stable_partition(rings.begin(), rings.end(), [](const IRing& r) { return twice_area(r) > 0; });
  FDML_ASSERT(rings.empty() || twice_area(rings.front()) > 0);
  return rings;
}

void simplify_rings(std::vector<IRing>& rings, Bias bias, int max_dev) {
  struct Node {
    IPoint p;
    int prev, next, ring, orig;
    bool alive;
  };
  std::vector<Node> nodes;
  std::vector<int> ring_size(rings.size()), ring_head(rings.size());
  for (std::size_t r = 0; r < rings.size(); ++r) {
    const int base = static_cast<int>(nodes.size()), n = static_cast<int>(rings[r].size());
    ring_size[r] = n;
    ring_head[r] = base;
    for (int v = 0; v < n; ++v)
      nodes.push_back({rings[r][v], base + (v + n - 1) % n, base + (v + 1) % n, static_cast<int>(r), v, true});
  }
  // Vertex buckets for the empty-triangle test.
  constexpr std::int64_t kCell = 8;
  auto cell_key = [](std::int64_t cx, std::int64_t cy) { return (cx << 32) ^ (cy & 0xffffffff); };
  auto floor_div = [](std::int64_t a, std::int64_t b) { return a >= 0 ? a / b : -((-a + b - 1) / b); };
  std::unordered_map<std::int64_t, std::vector<int>> buckets;
  for (int v = 0; v < static_cast<int>(nodes.size()); ++v)
    buckets[cell_key(floor_div(nodes[v].p.x, kCell), floor_div(nodes[v].p.y, kCell))].push_back(v);

  auto triangle_empty = [&](int u, int v, int w) {
    const IPoint a = nodes[u].p, b = nodes[v].p, c = nodes[w].p;
    const std::int64_t x0 = floor_div(std::min({a.x, b.x, c.x}), kCell), x1 = floor_div(std::max({a.x, b.x, c.x}), kCell);
    const std::int64_t y0 = floor_div(std::min({a.y, b.y, c.y}), kCell), y1 = floor_div(std::max({a.y, b.y, c.y}), kCell);
    for (std::int64_t cx = x0; cx <= x1; ++cx)
      for (std::int64_t cy = y0; cy <= y1; ++cy) {
        const auto it = buckets.find(cell_key(cx, cy));
        if (it == buckets.end()) continue;
        for (const int o : it->second)
          if (o != u && o != v && o != w && nodes[o].alive && in_triangle(nodes[o].p, a, b, c)) return false;
      }
    return true;
  };
  auto deviation_ok = [&](int u, int w) {
    const IRing& orig = rings[nodes[u].ring];
    const int n = static_cast<int>(orig.size());
    for (int k = (nodes[u].orig + 1) % n; k != nodes[w].orig; k = (k + 1) % n)
      if (!within(orig[k], nodes[u].p, nodes[w].p, max_dev)) return false;
    return true;
  };

  for (bool changed = true; changed;) {
    changed = false;
    for (int v = 0; v < static_cast<int>(nodes.size()); ++v) {
      Node& nv = nodes[v];
      if (!nv.alive || ring_size[nv.ring] <= 3) continue;
      const int u = nv.prev, w = nv.next;
      const std::int64_t turn = cross(nodes[u].p, nv.p, nodes[w].p);
      // The set is on the left: a left turn is a convex corner of the set.
      const bool cut = turn == 0 || (bias == Bias::Shrink ? turn > 0 : turn < 0);
      if (!cut || !deviation_ok(u, w) || (turn != 0 && !triangle_empty(u, v, w))) continue;
      nv.alive = false;
      nodes[u].next = w;
      nodes[w].prev = u;
      if (ring_head[nv.ring] == v) ring_head[nv.ring] = w;
      --ring_size[nv.ring];
      changed = true;
    }
  }
  for (std::size_t r = 0; r < rings.size(); ++r) {
    IRing out;
    int v = ring_head[r];
    do {
      out.push_back(nodes[v].p);
      v = nodes[v].next;
    } while (v != ring_head[r]);
    rings[r] = std::move(out);
  }
}

}  // namespace fdml::detail
