#include "cspace/reach_table.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <istream>
#include <iterator>
#include <ostream>
#include <limits>
#include <numbers>
#include <numeric>
#include <tuple>

#include "common/cache_file.hpp"
#include "common/fnv.hpp"
#include "common/parallel.hpp"
#include "cspace/list_index.hpp"
#include "fdml/error.hpp"
#include "fdml/interval/trig_table.hpp"

namespace fdml::detail {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Each sector's cone is turned outward by this many radians at each end, far beyond atan2's error:
// a fan whose cone nests in a sector finds that sector alone.
constexpr double kWiden = 1e-7;

// Cells [c0, c1] of n over [lo, lo + width], widened by `by` of a cell each side, rounded outward.
Interval widened(double lo, double width, int n, int c0, int c1, double by) {
  const Interval w = Interval(width) / n;
  return Interval((Interval(lo) + w * (Interval(c0) - by)).inf(), (Interval(lo) + w * (Interval(c1 + 1) + by)).sup());
}

// u turned by a tiny angle a: within far less than |a| of the exact turn.
Point2 turned(Point2 u, double a) { return {u.x - a * u.y, u.y + a * u.x}; }

// Bins from..to.
std::uint64_t bin_range(int from, int to) {
  if (from > to) return 0;
  const std::uint64_t upto = to >= 63 ? ~std::uint64_t{0} : (std::uint64_t{1} << (to + 1)) - 1;
  return upto & ~((std::uint64_t{1} << from) - 1);
}

// Blocks of 2^kTop cells an axis and 2^kTop sectors start the build.
constexpr int kTop = 3;

// Bump the format when the marks a table holds change for the same map and options (the build,
// the bins, the layout).
constexpr CacheKind kCache{{'F', 'D', 'M', 'L', 'R', 'C', 'H', '\n'}, 2, "reach table",
                           "the table of another map, map options, resolution or fdml version"};

}  // namespace

// Bin 0: [0, r0); 1-61: a ratio of 1e4^(1/61) each, up to the map's diagonal; 62: finite
// distances beyond it; 63: ∞ (no hit).
int ReachTable::bin(double t) const {
  if (!(t >= r0_)) return 0;
  if (t == kInf) return 63;
  // Monotone in t, as each step is, so that an enclosure and a reading that share a distance share its bin.
  return static_cast<int>(std::min(62.0, 1.0 + std::floor(std::log(t / r0_) * per_log_)));
}

std::uint64_t ReachTable::bins(double lo, double hi) const {
  if (std::isnan(hi)) hi = kInf;
  if (std::isnan(lo) || lo < 0) lo = 0;
  if (lo > hi) return 0;
  return bin_range(bin(lo), bin(hi));
}

ReachTable::ReachTable(const BBox2& box, Options options)
    : options_(options),
      box_(box),
      r0_(1e-4 * std::hypot(box.width(), box.height())),
      per_log_(61.0 / std::log(1e4)),
      // A hundred times a bound on the rounding of a look-up's cell quotient (in cells: a few ulps of
      // the coordinates' magnitude over a cell, and of N), and at least 1e-7.
      widen_(std::max(1e-7, 100 * 8 * std::numeric_limits<double>::epsilon() *
                                (box.magnitude() / (std::min(box.width(), box.height()) / options.cells) + options.cells))) {
  FDML_ASSERT(options.cells >= 1 && options.sectors >= 4);
}

ReachTable::ReachTable(const std::vector<EdgeData>& outer, const Workspace& outer_map, const std::vector<EdgeData>* inner,
                       const std::vector<EdgeData>* entry, const Workspace* inner_map, const ListIndex* index,
                       Options options)
    : ReachTable(outer_map.bbox(), options) {
  const int N = options.cells, S = options.sectors;
  const Grid g(box_, N);
  const HeadingTable headings = make_heading_table(S, 0, 0, 0, 0);
  CellMask meets, band;
  {
    RoundingGuard guard;
    if (inner_map) std::tie(meets, band) = CellMask::outer_and_band(*inner_map, outer_map, g, CellMask::all(g));
    else meets = CellMask(outer_map, g, CellMask::all(g));
  }
  Level finest{N, S, std::vector<std::uint64_t>(static_cast<std::size_t>(N) * N * S, 0)};
  // Top-down from blocks of 2^kTop cells an axis and sectors: a block's enclosure keeps the edges
  // that a ray of its fan may hit first, and its children (halves of each axis) start from those,
  // as refinement's children start from their parent's lists (proofs/04 C9).
  const int top = 1 << kTop, blocks = (N + top - 1) / top, sector_blocks = (S + top - 1) / top;
  const Reading any{0, kInf};
  std::vector<std::uint32_t> all_outer(outer.size()), all_inner(inner ? inner->size() : 0);
  std::iota(all_outer.begin(), all_outer.end(), 0u);
  std::iota(all_inner.begin(), all_inner.end(), 0u);
  struct Lists {
    const std::uint32_t* outer;
    std::size_t n_outer;
    const std::uint32_t* inner;
    std::size_t n_inner;
  };
  detail::parallel_for(0, blocks * blocks * sector_blocks, [&](int task) {
    RoundingGuard guard;
    std::vector<std::uint32_t> out_outer[kTop + 1], out_inner[kTop + 1];  // each depth's lists
    auto node = [&](auto&& self, int level, int i0, int j0, int s0, const Lists& in) -> void {
      const int w = 1 << level;
      const int i1 = std::min(i0 + w, N) - 1, j1 = std::min(j0 + w, N) - 1, s1 = std::min(s0 + w, S) - 1;
      // Widened, the cells reach their neighbours' regions by a sliver.
      if (!meets.any(i0 - 1, i1 + 1, j0 - 1, j1 + 1)) return;  // no sensor position there lies in W⁺
      const Interval x = widened(box_.xmin, box_.width(), N, i0, i1, widen_);
      const Interval y = widened(box_.ymin, box_.height(), N, j0, j1, widen_);
      Fan fan = make_fan(headings, x, y, s0, s1, 0);
      if (fan.narrow) fan.set_cone(turned(fan.cw, -kWiden), turned(fan.ccw, kWiden));
      Lists from = in;
      if (ListIndex::Lists l; level == kTop && index && index->find(fan, l)) from = {l.outer, l.n_outer, l.inner, l.n_inner};
      double lo = kInf, hi = -kInf;
      std::vector<std::uint32_t>& oo = out_outer[level];
      std::vector<std::uint32_t>& oi = out_inner[level];
      BoxClass cls;
      if (inner) {
        const EdgeList ol{&outer, from.outer, from.n_outer, &oo}, il{inner, from.inner, from.n_inner, &oi};
        cls = classify_interval(ol, il, band.any(i0 - 1, i1 + 1, j0 - 1, j1 + 1), fan, any, true, &lo, &hi, entry, true);
      } else {
        cls = classify(outer, from.outer, from.n_outer, oo, fan, any, true, &lo, &hi);
      }
      if (cls == BoxClass::Excluded) return;  // no ray of the fan reaches an edge of W⁺: no sensor in W⁺
      if (level == 0) {
        finest.marks[(static_cast<std::size_t>(j0) * N + i0) * S + s0] = bins(lo, hi);
        return;
      }
      const Lists kids{oo.data(), oo.size(), inner ? oi.data() : nullptr, inner ? oi.size() : 0};
      const int h = w / 2;
      for (int c = 0; c < 8; ++c) {
        const int ci = i0 + (c & 1) * h, cj = j0 + (c >> 1 & 1) * h, cs = s0 + (c >> 2) * h;
        if (ci < N && cj < N && cs < S) self(self, level - 1, ci, cj, cs, kids);
      }
    };
    const int s = task % sector_blocks, rest = task / sector_blocks;
    node(node, kTop, (rest % blocks) * top, (rest / blocks) * top, s * top,
         {all_outer.data(), all_outer.size(), inner ? all_inner.data() : nullptr, all_inner.size()});
  });
  levels_.push_back(std::move(finest));
  // Each coarser level: the union of its children's marks (2 × 2 cells, 2 sectors while there are).
  while (levels_.back().cells > 1 || levels_.back().sectors > 1) {
    const Level& f = levels_.back();
    Level c{(f.cells + 1) / 2, (f.sectors + 1) / 2, {}};
    c.marks.assign(static_cast<std::size_t>(c.cells) * c.cells * c.sectors, 0);
    for (int j = 0; j < f.cells; ++j)
      for (int i = 0; i < f.cells; ++i)
        for (int s = 0; s < f.sectors; ++s)
          c.marks[(static_cast<std::size_t>(j / 2) * c.cells + i / 2) * c.sectors + s / 2] |=
              f.marks[(static_cast<std::size_t>(j) * f.cells + i) * f.sectors + s];
    levels_.push_back(std::move(c));
  }
}

// A cone's sectors run from the one holding its clockwise edge to the one holding its other edge,
// each edge taken a tenth of the widening inward: far more than atan2's error, so the widened
// cones of those sectors cover the cone.
int ReachTable::sector_first(Point2 cw) const {
  const int S = options_.sectors;
  const double w = 2 * std::numbers::pi / S;
  const int s = static_cast<int>(std::floor((std::atan2(cw.y, cw.x) + std::numbers::pi + 0.1 * kWiden) / w));
  return ((s % S) + S) % S;
}

int ReachTable::sector_last(Point2 ccw) const {
  const int S = options_.sectors;
  const double w = 2 * std::numbers::pi / S;
  const int s = static_cast<int>(std::ceil((std::atan2(ccw.y, ccw.x) + std::numbers::pi - 0.1 * kWiden) / w)) - 1;
  return ((s % S) + S) % S;
}

std::uint64_t ReachTable::marks(const Fan& fan) const {
  if (!fan.narrow) return marks(fan.px, fan.py, 0, options_.sectors - 1);
  return marks(fan.px, fan.py, sector_first(fan.cw), sector_last(fan.ccw));
}

std::uint64_t ReachTable::marks(const Interval& px, const Interval& py, int first, int last) const {
  if (levels_.empty()) return ~std::uint64_t{0};
  if (!(px.sup() >= box_.xmin && px.inf() <= box_.xmax && py.sup() >= box_.ymin && py.inf() <= box_.ymax))
    return 0;
  const int N = options_.cells, S = options_.sectors;
  // The cells whose widened regions cover the positions: each end of the box taken a tenth of the
  // widening inward lands in one, whatever the rounding of these quotients.
  const double in = 0.1 * widen_;
  auto lower = [in](double v, double lo, double width, int n) {
    return static_cast<int>(std::clamp(std::floor((v - lo) / width * n + in), 0.0, n - 1.0));
  };
  auto upper = [in](double v, double lo, double width, int n) {
    return static_cast<int>(std::clamp(std::ceil((v - lo) / width * n - in) - 1, 0.0, n - 1.0));
  };
  const int i0 = lower(px.inf(), box_.xmin, box_.width(), N), i1 = std::max(i0, upper(px.sup(), box_.xmin, box_.width(), N));
  const int j0 = lower(py.inf(), box_.ymin, box_.height(), N), j1 = std::max(j0, upper(py.sup(), box_.ymin, box_.height(), N));
  // A span that wraps past the last sector is two runs; this many or more of a level's sectors is all of them.
  const bool all = first == (last + 1) % S;
  for (std::size_t l = 0; l < levels_.size(); ++l) {
    const Level& lv = levels_[l];
    const int a0 = i0 >> l, a1 = i1 >> l, b0 = j0 >> l, b1 = j1 >> l;
    int runs[2][2] = {{first >> l, last >> l}, {0, -1}};
    if (last < first) runs[0][1] = lv.sectors - 1, runs[1][1] = last >> l;
    int count = runs[0][1] - runs[0][0] + 1 + runs[1][1] + 1;
    if (all || count >= lv.sectors) runs[0][0] = 0, runs[0][1] = lv.sectors - 1, runs[1][1] = -1, count = lv.sectors;
    if ((a1 - a0 + 1) * (b1 - b0 + 1) * count > 16 && l + 1 < levels_.size()) continue;
    std::uint64_t m = 0;
    for (int b = b0; b <= b1; ++b)
      for (int a = a0; a <= a1; ++a) {
        const std::uint64_t* row = lv.marks.data() + (static_cast<std::size_t>(b) * lv.cells + a) * lv.sectors;
        for (const auto& run : runs)
          for (int t = run[0]; t <= run[1]; ++t) m |= row[t];
      }
    return m;
  }
  return ~std::uint64_t{0};
}

std::uint64_t ReachTable::key_of(std::uint64_t map_key, const Options& options) {
  Fnv f;
  f.value(kCache.format);
  f.value(map_key);
  f.value(options.cells);
  f.value(options.sectors);
  return f.h;
}

void ReachTable::write(std::ostream& out, std::uint64_t key) const {
  std::string buf;
  auto value = [&](const auto& v) { buf.append(reinterpret_cast<const char*>(&v), sizeof v); };
  value(options_.cells), value(options_.sectors);
  value(box_.xmin), value(box_.ymin), value(box_.xmax), value(box_.ymax);
  value(static_cast<std::uint32_t>(levels_.size()));
  for (const Level& lv : levels_) {
    value(lv.cells), value(lv.sectors);
    buf.append(reinterpret_cast<const char*>(lv.marks.data()), lv.marks.size() * sizeof(std::uint64_t));
  }
  write_cache(out, kCache, key, buf);
}

bool ReachTable::read(std::istream& in, std::uint64_t key, const BBox2& box, Options options, ReachTable& out,
                      std::string& why) {
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (!check_cache(reinterpret_cast<const unsigned char*>(bytes.data()), bytes.size(), kCache, key, why)) return false;
  std::size_t at = kCacheHeader;
  auto take = [&](auto& v) {
    if (at + sizeof v > bytes.size()) return false;
    std::memcpy(&v, bytes.data() + at, sizeof v);
    at += sizeof v;
    return true;
  };
  // The payload must be the table a build makes for this box and these options, so that look-ups
  // stay in range and its cells are where they are looked for.
  Options file{};
  BBox2 file_box{};
  std::uint32_t levels = 0;
  if (!take(file.cells) || !take(file.sectors) || !take(file_box.xmin) || !take(file_box.ymin) || !take(file_box.xmax) ||
      !take(file_box.ymax) || !take(levels))
    return why = "damaged: its payload is cut short", false;
  if (file.cells != options.cells || file.sectors != options.sectors || file_box.xmin != box.xmin ||
      file_box.ymin != box.ymin || file_box.xmax != box.xmax || file_box.ymax != box.ymax || levels > 64)
    return why = "damaged: its options or box are not this map's", false;
  ReachTable t(box, options);
  int cells = options.cells, sectors = options.sectors;
  for (std::uint32_t l = 0; l < levels; ++l) {
    Level lv;
    if (!take(lv.cells) || !take(lv.sectors) || lv.cells != cells || lv.sectors != sectors)
      return why = "damaged: its levels do not match its options", false;
    const std::size_t n = static_cast<std::size_t>(cells) * cells * sectors;
    if (at + n * sizeof(std::uint64_t) > bytes.size()) return why = "damaged: its payload is cut short", false;
    lv.marks.resize(n);
    std::memcpy(lv.marks.data(), bytes.data() + at, n * sizeof(std::uint64_t));
    at += n * sizeof(std::uint64_t);
    t.levels_.push_back(std::move(lv));
    cells = (cells + 1) / 2, sectors = (sectors + 1) / 2;
  }
  if (t.levels_.empty() || t.levels_.back().cells != 1 || t.levels_.back().sectors != 1 || at != bytes.size())
    return why = "damaged: its levels do not match its options", false;
  out = std::move(t);
  return true;
}

std::size_t ReachTable::bytes() const {
  std::size_t b = 0;
  for (const Level& lv : levels_) b += lv.marks.size() * sizeof(std::uint64_t);
  return b;
}

}  // namespace fdml::detail
