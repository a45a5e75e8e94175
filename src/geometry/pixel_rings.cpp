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
  // Two passes over the rows with a union-find of provisional labels: a flood fill pushed every
  // pixel on a stack and took half of a large grid's load. Each pixel joins the labels of its
  // neighbours already passed (left, and the row below); the final labels are numbered in the
  // order of each component's first pixel, row by row, as a fill from there would number them.
  const int w = m.width, h = m.height;
  std::vector<int> label(m.on.size(), -1);
  std::vector<int> parent;
  auto find = [&](int a) {
    while (parent[a] != a) a = parent[a] = parent[parent[a]];
    return a;
  };
  auto join = [&](int a, int b) {
    a = find(a), b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  const bool eight = neighbours == Neighbours::Eight;
  for (int j = 0; j < h; ++j) {
    const std::size_t row = static_cast<std::size_t>(j) * w, below = row - w;
    for (int i = 0; i < w; ++i) {
      if (!m.on[row + i]) continue;
      int mine = -1;
      auto meet = [&](std::size_t q) {
        if (label[q] < 0) return;
        if (mine < 0) mine = label[q];
        else join(mine, label[q]);
      };
      if (i > 0) meet(row + i - 1);
      if (j > 0) {
        meet(below + i);
        if (eight && i > 0) meet(below + i - 1);
        if (eight && i + 1 < w) meet(below + i + 1);
      }
      if (mine < 0) {
        mine = static_cast<int>(parent.size());
        parent.push_back(mine);
      }
      label[row + i] = mine;
    }
  }
  std::vector<int> final_id(parent.size(), -1);
  sizes.clear();
  for (int& l : label) {
    if (l < 0) continue;
    int& id = final_id[static_cast<std::size_t>(find(l))];
    if (id < 0) {
      id = static_cast<int>(sizes.size());
      sizes.push_back(0);
    }
    l = id;
    ++sizes[static_cast<std::size_t>(id)];
  }
  return label;
}

void keep_component(PixelMask& m, const std::vector<int>& labels, int keep) {
  for (std::size_t s = 0; s < m.on.size(); ++s) m.on[s] = labels[s] == keep;
}

std::vector<IRing> trace_rings(const PixelMask& m) {
  struct DirEdge {
    IPoint a, b;
  };
  std::vector<DirEdge> edges;
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      if (!m.at(i, j)) continue;
      // The pixel stays on the left of each boundary edge.
      if (!m.at(i, j - 1)) edges.push_back({{i, j}, {i + 1, j}});
      if (!m.at(i + 1, j)) edges.push_back({{i + 1, j}, {i + 1, j + 1}});
      if (!m.at(i, j + 1)) edges.push_back({{i + 1, j + 1}, {i, j + 1}});
      if (!m.at(i - 1, j)) edges.push_back({{i, j + 1}, {i, j}});
    }
  const std::int64_t stride = static_cast<std::int64_t>(m.width) + 1;
  auto key = [&](IPoint p) { return p.y * stride + p.x; };
  std::unordered_map<std::int64_t, std::size_t> out;
  out.reserve(edges.size() * 2);
  for (std::size_t e = 0; e < edges.size(); ++e) {
    const bool fresh = out.emplace(key(edges[e].a), e).second;
    FDML_ASSERT(fresh);  // well-composed: one boundary edge leaves each lattice vertex
  }
  std::vector<char> used(edges.size(), 0);
  std::vector<IRing> rings;
  for (std::size_t s = 0; s < edges.size(); ++s) {
    if (used[s]) continue;
    IRing loop;
    for (std::size_t e = s; !used[e];) {
      used[e] = 1;
      loop.push_back(edges[e].a);
      e = out.at(key(edges[e].b));
    }
    IRing ring;
    for (std::size_t v = 0; v < loop.size(); ++v) {
      const IPoint p = loop[(v + loop.size() - 1) % loop.size()], q = loop[v], r = loop[(v + 1) % loop.size()];
      if (cross(p, q, r) != 0) ring.push_back(q);
    }
    rings.push_back(std::move(ring));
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
