#include "cspace/list_index.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fstream>
#include <istream>
#include <iterator>
#include <limits>
#include <ostream>
#include <type_traits>

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include "fdml/version.hpp"

#include "common/cache_file.hpp"
#include "common/fnv.hpp"
#include "common/parallel.hpp"

namespace fdml::detail {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Bump the format when the lists an index holds change for the same edges (the build, the sort,
// the layout).
constexpr CacheKind kCache{{'F', 'D', 'M', 'L', 'I', 'D', 'X', '\n'}, 4, "map index",
                           "the index of another map, map options or fdml version"};

// Appends plain values and arrays (this machine's byte order; the key holds it). Each array (its
// length, then its elements) starts at a multiple of 8 bytes of the file.
struct Writer {
  std::string buf;
  template <class T>
  void value(const T& v) {
    buf.append(reinterpret_cast<const char*>(&v), sizeof v);
  }
  template <class T>
  void array(const T* v, std::size_t n) {
    buf.append((8 - buf.size() % 8) % 8, '\0');
    value(static_cast<std::uint64_t>(n));
    buf.append(reinterpret_cast<const char*>(v), n * sizeof(T));
  }
  template <class T>
  void array(const std::vector<T>& v) {
    array(v.data(), v.size());
  }
};

// Reads the values and arrays that Writer wrote from bytes in memory; `at` is the offset in the
// file, for the arrays' alignment. The bytes have passed the checksum; the layout is checked here.
struct Cursor {
  const unsigned char* p;
  std::uint64_t left;
  std::uint64_t at;
  bool ok = true;
  const unsigned char* take(std::uint64_t n) {
    if (!ok || n > left) return ok = false, nullptr;
    const unsigned char* q = p;
    p += n, left -= n, at += n;
    return q;
  }
  template <class T>
  T value() {
    T v{};
    if (const unsigned char* q = take(sizeof v)) std::memcpy(&v, q, sizeof v);
    return v;
  }
  // An array of at most `at_most` elements, where it lies (aligned for T).
  template <class T>
  std::pair<const T*, std::uint64_t> array_in_place(std::uint64_t at_most) {
    static_assert(alignof(T) <= 8);
    take((8 - at % 8) % 8);
    const auto n = value<std::uint64_t>();
    if (!ok || n > at_most || left / sizeof(T) < n) return ok = false, std::pair<const T*, std::uint64_t>{nullptr, 0};
    return {reinterpret_cast<const T*>(take(n * sizeof(T))), n};
  }
  template <class T>
  std::vector<T> array(std::uint64_t at_most) {
    const auto [v, n] = array_in_place<T>(at_most);
    return v ? std::vector<T>(v, v + n) : std::vector<T>{};
  }
};

// Whether direction d lies in the closed cone from u counter-clockwise to w (narrower than π).
bool in_cone(Point2 u, Point2 w, Point2 d) {
  if ((d.x == u.x && d.y == u.y) || (d.x == w.x && d.y == w.y)) return true;
  const Interval dx(d.x), dy(d.y);
  return (dy * u.x - dx * u.y).inf() >= 0 && (Interval(w.y) * dx - Interval(w.x) * dy).inf() >= 0;
}

// A lower bound b as stored: the top half of a float no larger than b (a bfloat16, truncated; the
// bits of non-negative floats are in the order of their values), within 0.8 %; 0 unless b > 0.
std::uint16_t bound_below(double b) {
  if (!(b > 0)) return 0;
  float f = static_cast<float>(b);
  if (static_cast<double>(f) > b) f = std::nextafter(f, 0.0f);
  std::uint32_t bits;
  std::memcpy(&bits, &f, sizeof bits);
  return static_cast<std::uint16_t>(bits >> 16);
}

double stored_bound(std::uint16_t code) {
  const std::uint32_t bits = std::uint32_t{code} << 16;
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

// atan2(y, x) within 0.005 rad, for (x, y) ≠ 0: a guess of a sector, which find() then checks.
double rough_angle(double x, double y) {
  const double ax = std::abs(x), ay = std::abs(y);
  const double t = std::min(ax, ay) / std::max(ax, ay);
  double a = t * (M_PI / 4 + 0.273 * (1 - t));  // atan(t) for t ∈ [0, 1]
  if (ay > ax) a = M_PI / 2 - a;
  if (x < 0) a = M_PI - a;
  return y < 0 ? -a : a;
}

}  // namespace

ListIndex::ListIndex(const std::vector<EdgeData>& outer, const std::vector<EdgeData>* inner,
                     const std::vector<EdgeData>* entry, const BBox2& box, const Options& o)
    : interval_(inner != nullptr), box_(box) {
  if (o.first_level < 3 || o.last_level < o.first_level) return;  // wider sectors are not narrow fans
  // One table of headings for every level, four cells to a sector step of the finest level: a
  // sector of level l is the cells [s·u − 1, s·u + 3u] for u of them a step, so the sectors of a
  // level nest in those of the level above (proofs/05 A1), and the cell added at each end keeps a
  // fan whose cone starts or ends where a sector's nominal arc does inside it (no ties).
  const int finest = o.last_level;
  const HeadingTable table = make_heading_table(1 << (finest + 3), 0, 0, 0, 0);
  const int n_table = table.n;
  std::vector<std::uint32_t> all_outer(outer.size()), all_inner(inner ? inner->size() : 0);
  for (std::uint32_t e = 0; e < all_outer.size(); ++e) all_outer[e] = e;
  for (std::uint32_t e = 0; e < all_inner.size(); ++e) all_inner[e] = e;
  const std::size_t kinds = interval_ ? 2 : 1;
  auto built = std::make_shared<std::pair<std::vector<std::uint32_t>, std::vector<std::uint16_t>>>();
  std::vector<std::uint32_t>& entries = built->first;
  std::vector<std::uint16_t>& lo2 = built->second;
  storage_ = built;
  for (int l = o.first_level; l <= o.last_level; ++l) {
    Level lv;
    lv.level = l;
    lv.cells = 1 << l;
    lv.sectors = 2 << l;
    const double w = box.width(), h = box.height();
    const double scale = 1.0 / lv.cells, margin = 0.25 / lv.cells;
    for (int a = 0; a < lv.cells; ++a) {
      // Dyadic fractions times the box: a child's bounds are its parent's or between them.
      lv.x0.push_back(box.xmin + w * (a * scale) - w * margin);
      lv.x1.push_back(box.xmin + w * ((a + 1) * scale) + w * margin);
      lv.y0.push_back(box.ymin + h * (a * scale) - h * margin);
      lv.y1.push_back(box.ymin + h * ((a + 1) * scale) + h * margin);
    }
    const int u = 1 << (finest + 2 - l);
    for (int s = 0; s < lv.sectors; ++s) {
      lv.cw.push_back(table.cw[static_cast<std::size_t>((s * u - 1 + n_table) % n_table)]);
      lv.ccw.push_back(table.ccw[static_cast<std::size_t>((s * u + 3 * u) % n_table)]);
    }
    const Level* parent = levels_.empty() ? nullptr : &levels_.back();
    const int regions = lv.cells * lv.cells;
    std::vector<std::vector<std::uint32_t>> kept(static_cast<std::size_t>(regions) * lv.sectors * kinds);
    std::vector<std::vector<std::uint16_t>> bounds(kept.size());  // beside each list
    // A level that would not fit is dropped whole; its tasks stop as soon as their count says so
    // (the count only grows, so whether it overflows does not depend on the threads).
    std::atomic<std::size_t> counted{0};
    std::atomic<bool> over{false};
    detail::parallel_for(0, regions, [&](int cell) {
      RoundingGuard guard;
      const int a = cell % lv.cells, b = cell / lv.cells;
      const Interval px(lv.x0[static_cast<std::size_t>(a)], lv.x1[static_cast<std::size_t>(a)]);
      const Interval py(lv.y0[static_cast<std::size_t>(b)], lv.y1[static_cast<std::size_t>(b)]);
      for (int s = 0; s < lv.sectors && !over.load(std::memory_order_relaxed); ++s) {
        Fan fan;
        fan.px = px;
        fan.py = py;
        fan.set_cone(lv.cw[static_cast<std::size_t>(s)], lv.ccw[static_cast<std::size_t>(s)]);
        // From the parent's lists where its block and sector hold this one's (they do by
        // construction; the check keeps it so if rounding ever disagreed), else from every edge.
        Lists from{.outer = all_outer.data(), .n_outer = all_outer.size(), .inner = all_inner.data(), .n_inner = all_inner.size()};
        if (parent) {
          const int pa = a / 2, pb = b / 2, ps = s / 2;
          const bool holds = parent->x0[static_cast<std::size_t>(pa)] <= fan.px.inf() &&
                             parent->x1[static_cast<std::size_t>(pa)] >= fan.px.sup() &&
                             parent->y0[static_cast<std::size_t>(pb)] <= fan.py.inf() &&
                             parent->y1[static_cast<std::size_t>(pb)] >= fan.py.sup() &&
                             in_cone(parent->cw[static_cast<std::size_t>(ps)], parent->ccw[static_cast<std::size_t>(ps)], fan.cw) &&
                             in_cone(parent->cw[static_cast<std::size_t>(ps)], parent->ccw[static_cast<std::size_t>(ps)], fan.ccw);
          if (holds) lists_at(*parent, pa, pb, ps, from);
        }
        const std::size_t slot = (static_cast<std::size_t>(cell) * lv.sectors + s) * kinds;
        if (!interval_) {
          classify(outer, from.outer, from.n_outer, kept[slot], fan, Reading{0, kInf}, true);
        } else {
          const EdgeList eo{&outer, from.outer, from.n_outer, &kept[slot]};
          const EdgeList ei{inner, from.inner, from.n_inner, &kept[slot + 1]};
          // As if the fan met the band W⁺ \ W⁻: the lists then hold for positions on either side.
          classify_interval(eo, ei, true, fan, Reading{0, kInf}, true, nullptr, nullptr, entry);
        }
        // Each list nearest first, with its lower bounds over this fan (plain: E1–E3, which hold
        // for positions on either side; 0 where bound_edge declines).
        for (std::size_t sorted = slot; sorted < slot + kinds; ++sorted) {
          std::vector<std::uint32_t>& cut = kept[sorted];
          const std::vector<EdgeData>& edges = sorted > slot ? *inner : outer;
          std::vector<std::pair<std::uint16_t, std::uint32_t>> by;
          by.reserve(cut.size());
          for (const std::uint32_t e : cut) {
            EdgeBound eb{};
            by.push_back({bound_below(bound_edge(edges[e], fan, eb) ? eb.lo2 : 0.0), e});
          }
          std::sort(by.begin(), by.end());
          for (std::size_t k = 0; k < by.size(); ++k) cut[k] = by[k].second;
          bounds[sorted].resize(by.size());
          for (std::size_t k = 0; k < by.size(); ++k) bounds[sorted][k] = by[k].first;
        }
        const std::size_t here = kept[slot].size() + (interval_ ? kept[slot + 1].size() : 0);
        if (entries.size() + (counted += here) > o.max_entries) over = true;
      }
    });
    if (over) break;
    lv.begin.reserve(kept.size() + 1);
    for (std::size_t slot = 0; slot < kept.size(); ++slot) {
      lv.begin.push_back(entries.size());
      entries.insert(entries.end(), kept[slot].begin(), kept[slot].end());
      lo2.insert(lo2.end(), bounds[slot].begin(), bounds[slot].end());
    }
    lv.begin.push_back(entries.size());
    levels_.push_back(std::move(lv));
    // The next level reads this one's lists; the arrays grow only here, between levels.
    entries_ = entries.data(), lo2_ = lo2.data(), n_entries_ = entries.size();
  }
}

void ListIndex::lists_at(const Level& lv, int a, int b, int s, Lists& out) const {
  const std::size_t kinds = interval_ ? 2 : 1;
  const std::size_t slot = ((static_cast<std::size_t>(b) * lv.cells + a) * lv.sectors + s) * kinds;
  out.outer = entries_ + lv.begin[slot];
  out.n_outer = lv.begin[slot + 1] - lv.begin[slot];
  out.outer_lo2 = lo2_ + lv.begin[slot];
  if (interval_) {
    out.inner = entries_ + lv.begin[slot + 1];
    out.n_inner = lv.begin[slot + 2] - lv.begin[slot + 1];
    out.inner_lo2 = lo2_ + lv.begin[slot + 1];
  }
  out.level = lv.level;
}

namespace {
std::size_t within(const std::uint16_t* lo2, std::size_t n, double r_hi2) {
  auto below = [](double v, std::uint16_t b) { return v < stored_bound(b); };
  return static_cast<std::size_t>(std::upper_bound(lo2, lo2 + n, r_hi2, below) - lo2);
}
}  // namespace

std::size_t ListIndex::Lists::cut_at(double r_hi2) const {
  return inner ? within(inner_lo2, n_inner, r_hi2) : within(outer_lo2, n_outer, r_hi2);
}

std::size_t ListIndex::Lists::outer_within(double r_hi2) const { return within(outer_lo2, n_outer, r_hi2); }

bool ListIndex::find(const Fan& fan, Lists& out) const {
  if (!fan.narrow || levels_.empty()) return false;
  const double cx = 0.5 * (fan.px.inf() + fan.px.sup()), cy = 0.5 * (fan.py.inf() + fan.py.sup());
  const double angle = rough_angle(fan.cw.x, fan.cw.y);  // a guess of the sector; checked below
  for (auto lv = levels_.rbegin(); lv != levels_.rend(); ++lv) {
    const int a = static_cast<int>(std::floor((cx - box_.xmin) / box_.width() * lv->cells));
    const int b = static_cast<int>(std::floor((cy - box_.ymin) / box_.height() * lv->cells));
    if (a < 0 || b < 0 || a >= lv->cells || b >= lv->cells) continue;
    if (!(lv->x0[static_cast<std::size_t>(a)] <= fan.px.inf() && lv->x1[static_cast<std::size_t>(a)] >= fan.px.sup() &&
          lv->y0[static_cast<std::size_t>(b)] <= fan.py.inf() && lv->y1[static_cast<std::size_t>(b)] >= fan.py.sup()))
      continue;
    const int guess = static_cast<int>(std::floor((angle + M_PI) / (2 * M_PI) * lv->sectors));
    for (const int d : {0, -1, 1, -2}) {
      const int s = ((guess + d) % lv->sectors + lv->sectors) % lv->sectors;
      const Point2 u = lv->cw[static_cast<std::size_t>(s)], w = lv->ccw[static_cast<std::size_t>(s)];
      if (in_cone(u, w, fan.cw) && in_cone(u, w, fan.ccw)) {
        lists_at(*lv, a, b, s, out);
        return true;
      }
    }
  }
  return false;
}

std::uint64_t ListIndex::key_of(const std::vector<EdgeData>& outer, const std::vector<EdgeData>* inner, const BBox2& box,
                                 const Options& o) {
  Fnv f;
  f.value(kCache.format);
  f.bytes(version_string, std::strlen(version_string));
  f.value(std::uint32_t{0x01020304});  // byte order
  for (const std::vector<EdgeData>* v : {&outer, inner}) {
    f.value(static_cast<std::uint64_t>(v ? v->size() : ~0ull));
    if (v)
      for (const EdgeData& e : *v) {
        f.value(e.ax), f.value(e.ay), f.value(e.bx), f.value(e.by), f.value(e.gate);
        f.value(e.prev), f.value(e.next);
      }
  }
  f.value(box.xmin), f.value(box.ymin), f.value(box.xmax), f.value(box.ymax);
  f.value(o.first_level), f.value(o.last_level), f.value(static_cast<std::uint64_t>(o.max_entries));
  return f.h;
}

void ListIndex::write(std::ostream& out, std::uint64_t key) const {
  Writer w;
  w.value(box_.xmin), w.value(box_.ymin), w.value(box_.xmax), w.value(box_.ymax);
  w.value(static_cast<std::uint8_t>(interval_));
  w.value(static_cast<std::uint32_t>(levels_.size()));
  for (const Level& lv : levels_) {
    w.value(lv.level), w.value(lv.cells), w.value(lv.sectors);
    w.array(lv.x0), w.array(lv.x1), w.array(lv.y0), w.array(lv.y1), w.array(lv.cw), w.array(lv.ccw), w.array(lv.begin);
  }
  w.array(entries_, n_entries_);
  w.array(lo2_, n_entries_);
  write_cache(out, kCache, key, w.buf);
}

bool ListIndex::read(std::istream& in, std::uint64_t key, std::size_t n_outer, std::size_t n_inner, ListIndex& out,
                     std::string& why) {
  const std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  auto words = std::make_shared<std::vector<std::uint64_t>>((bytes.size() + 7) / 8);  // aligned for the arrays
  if (!bytes.empty()) std::memcpy(words->data(), bytes.data(), bytes.size());
  const auto* p = reinterpret_cast<const unsigned char*>(words->data());
  return from_bytes(std::move(words), p, bytes.size(), key, n_outer, n_inner, out, why);
}

bool ListIndex::read_file(const std::string& path, std::uint64_t key, std::size_t n_outer, std::size_t n_inner,
                          ListIndex& out, std::string& why) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return why = errno == ENOENT ? "no cache yet" : std::string("could not open it: ") + std::strerror(errno), false;
  struct stat st {};
  void* mapped = MAP_FAILED;
  std::size_t size = 0;
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    size = static_cast<std::size_t>(st.st_size);
    mapped = ::mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
  }
  ::close(fd);  // the mapping holds the file
  if (mapped == MAP_FAILED) {  // empty, not a plain file, or a file system that cannot map it
    std::ifstream in(path, std::ios::binary);
    if (!in) return why = "could not read it", false;
    return read(in, key, n_outer, n_inner, out, why);
  }
  std::shared_ptr<const void> pages(mapped, [size](const void* q) { ::munmap(const_cast<void*>(q), size); });
  return from_bytes(std::move(pages), static_cast<const unsigned char*>(mapped), size, key, n_outer, n_inner, out, why);
}

bool ListIndex::from_bytes(std::shared_ptr<const void> storage, const unsigned char* bytes, std::size_t size,
                           std::uint64_t key, std::size_t n_outer, std::size_t n_inner, ListIndex& out, std::string& why) {
  if (!check_cache(bytes, size, kCache, key, why)) return false;
  const std::size_t payload = size - kCacheHeader;

  Cursor r{bytes + kCacheHeader, payload, kCacheHeader};
  ListIndex idx;
  idx.box_ = {r.value<double>(), r.value<double>(), r.value<double>(), r.value<double>()};
  idx.interval_ = r.value<std::uint8_t>() != 0;
  const auto levels = r.value<std::uint32_t>();
  const std::size_t kinds = idx.interval_ ? 2 : 1;
  bool ok = r.ok && levels <= 16 && idx.interval_ == (n_inner > 0);
  std::uint64_t end = 0;
  for (std::uint32_t l = 0; ok && l < levels; ++l) {
    Level lv;
    lv.level = r.value<int>(), lv.cells = r.value<int>(), lv.sectors = r.value<int>();
    ok = r.ok && lv.level >= 3 && lv.level <= 12 && lv.cells == (1 << lv.level) && lv.sectors == (2 << lv.level) &&
         (idx.levels_.empty() || lv.level == idx.levels_.back().level + 1);
    if (!ok) break;
    const auto cells = static_cast<std::uint64_t>(lv.cells), slots = cells * cells * lv.sectors * kinds;
    lv.x0 = r.array<double>(cells), lv.x1 = r.array<double>(cells), lv.y0 = r.array<double>(cells), lv.y1 = r.array<double>(cells);
    lv.cw = r.array<Point2>(lv.sectors), lv.ccw = r.array<Point2>(lv.sectors), lv.begin = r.array<std::uint64_t>(slots + 1);
    ok = r.ok && lv.x0.size() == cells && lv.x1.size() == cells && lv.y0.size() == cells && lv.y1.size() == cells &&
         lv.cw.size() == static_cast<std::size_t>(lv.sectors) && lv.ccw.size() == lv.cw.size() && lv.begin.size() == slots + 1 &&
         lv.begin.front() == end && std::is_sorted(lv.begin.begin(), lv.begin.end());
    if (ok) end = lv.begin.back();
    idx.levels_.push_back(std::move(lv));
  }
  if (ok) {
    const auto [entries, n_entries] = r.array_in_place<std::uint32_t>(end);
    const auto [lo2, n_lo2] = r.array_in_place<std::uint16_t>(end);  // a bound beside each edge of each list
    ok = r.ok && r.left == 0 && n_entries == end && n_lo2 == end;
    idx.entries_ = entries, idx.lo2_ = lo2, idx.n_entries_ = n_entries;
  }
  // The checksum catches damage; these checks keep even a file that passes it from indexing
  // out of range.
  for (const Level& lv : idx.levels_)
    for (std::size_t slot = 0; ok && slot + 1 < lv.begin.size(); ++slot) {
      const std::size_t edges = kinds == 2 && slot % 2 == 1 ? n_inner : n_outer;
      std::uint32_t largest = 0;
      for (std::uint64_t k = lv.begin[slot]; k < lv.begin[slot + 1]; ++k) largest = std::max(largest, idx.entries_[k]);
      ok = lv.begin[slot] == lv.begin[slot + 1] || largest < edges;
    }
  if (!ok) return why = "damaged: its lists do not fit this map", false;
  idx.storage_ = std::move(storage);
  out = std::move(idx);
  return true;
}

std::size_t ListIndex::bytes() const {
  std::size_t n = n_entries_ * (sizeof(std::uint32_t) + sizeof(std::uint16_t));
  for (const Level& lv : levels_)
    n += lv.begin.size() * sizeof(std::uint64_t) + (lv.x0.size() * 4) * sizeof(double) +
         lv.cw.size() * 2 * sizeof(Point2);
  return n;
}

}  // namespace fdml::detail
