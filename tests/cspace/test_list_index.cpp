// The map's index of edge lists for coarse fans (proofs/04 C9): for every fan it finds, its lists
// hold the edge each ray of the fan stops at first, by a ray caster of this file's own.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <numeric>
#include <sstream>

#include "cspace/enclosure.hpp"
#include "cspace/list_index.hpp"
#include "support/map_edges.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

using detail::EdgeData;
using test::MapEdges;
using test::ray_hit;
using detail::ListIndex;

// The segments (by entry) that the ray meets first, within a relative 1e-9 of the nearest.
std::vector<std::uint32_t> first_stops(Point2 p, long double phi, const std::vector<Edge>& segments) {
  long double best = INFINITY;
  std::vector<long double> t(segments.size());
  for (std::size_t e = 0; e < segments.size(); ++e) {
    t[e] = ray_hit(p, phi, segments[e].a, segments[e].b);
    if (t[e] >= 0) best = std::min(best, t[e]);
  }
  std::vector<std::uint32_t> out;
  for (std::size_t e = 0; e < segments.size(); ++e)
    if (t[e] >= 0 && t[e] <= best * (1 + 1e-9L) + 1e-12L) out.push_back(static_cast<std::uint32_t>(e));
  return out;
}

bool holds_one_of(const std::uint32_t* list, std::size_t n, const std::vector<std::uint32_t>& wanted) {
  for (std::size_t k = 0; k < n; ++k)
    if (std::find(wanted.begin(), wanted.end(), list[k]) != wanted.end()) return true;
  return false;
}

// A fan of a box a fortieth of the map wide, anywhere, with a cone of 0.1 rad.
detail::Fan small_fan(Rng& rng, const BBox2& box) {
  detail::Fan fan;
  const double x = rng.uniform(box.xmin, box.xmax), y = rng.uniform(box.ymin, box.ymax), r = box.width() / 40;
  const double from = rng.uniform(-3.2, 3.2);
  fan.px = Interval(x - r, x + r);
  fan.py = Interval(y - r, y + r);
  fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + 0.1), std::sin(from + 0.1)});
  return fan;
}

std::vector<std::uint32_t> outer_of(const ListIndex::Lists& l) { return {l.outer, l.outer + l.n_outer}; }
std::vector<std::uint32_t> inner_of(const ListIndex::Lists& l) { return {l.inner, l.inner + l.n_inner}; }

TEST(ListIndex, ListsHoldTheFirstStopOfEveryRayOfEveryFanFound) {
  long found = 0, rays_outer = 0, rays_inner = 0;
  for (const test::IndexScene& sc : test::index_scenes()) {
    RoundingGuard guard;
    const MapInterval& m = sc.map;
    ASSERT_TRUE(m.strips().empty());
    const MapEdges e(m);
    const ListIndex index(e.outer, m.exact() ? nullptr : &e.inner, m.exact() ? nullptr : &e.entry, m.outer().bbox(), {});
    ASSERT_FALSE(index.empty()) << sc.name;
    // The stops of W⁺'s list as segments, by entry: its edges, then each wall twice.
    std::vector<Edge> stops = m.outer().edges();
    for (const Edge& w : m.walls()) stops.push_back(w), stops.push_back(w);
    const BBox2& box = m.outer().bbox();
    Rng rng(7);
    int tries = 0, here = 0;
    while (here < test::scaled(300, 40) && ++tries < 20000) {
      // A fan of level 3 or 4's size, anywhere: a box no wider than a cell, a cone no wider than
      // a sector step.
      const int level = 3 + static_cast<int>(rng.next() % 2);
      const double cw = box.width() / (1 << level), ch = box.height() / (1 << level);
      const double w = rng.uniform(0, cw), h = rng.uniform(0, ch);
      const double x0 = rng.uniform(box.xmin - 0.1 * cw, box.xmax - w + 0.1 * cw);
      const double y0 = rng.uniform(box.ymin - 0.1 * ch, box.ymax - h + 0.1 * ch);
      const double from = rng.uniform(-std::numbers::pi, std::numbers::pi);
      const double width = rng.uniform(0.5, 0.95) * std::numbers::pi / (1 << level);
      detail::Fan fan;
      fan.px = Interval(x0, x0 + w);
      fan.py = Interval(y0, y0 + h);
      fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + width), std::sin(from + width)});
      ListIndex::Lists lists;
      if (!index.find(fan, lists)) continue;
      ++here;
      for (int r = 0; r < 30; ++r) {
        const Point2 p{rng.uniform(x0, x0 + w), rng.uniform(y0, y0 + h)};
        // Strictly inside the cone, off its rounded end vectors; a third near each end, where a
        // list built for a narrower cone would fail first.
        const double along = r % 3 == 0 ? rng.uniform(1e-6, 0.02) : r % 3 == 1 ? rng.uniform(0.98, 1 - 1e-6) : rng.uniform(1e-6, 1 - 1e-6);
        const long double phi = from + width * along;
        // A sorted list cut at a reading just beyond the first stop still holds it.
        auto beyond = [&](const std::vector<std::uint32_t>& first, const std::vector<Edge>& segments) {
          const long double t = ray_hit(p, phi, segments[first.front()].a, segments[first.front()].b);
          return static_cast<double>(t * t * (1 + 1e-9L));
        };
        auto cut_beyond = [&](const std::vector<std::uint32_t>& first, const std::vector<Edge>& segments) {
          return lists.cut_at(beyond(first, segments));
        };
        if (m.outer().locate(p) == Location::Inside) {
          const std::vector<std::uint32_t> first = first_stops(p, phi, stops);
          ASSERT_FALSE(first.empty());
          ++rays_outer;
          ASSERT_TRUE(holds_one_of(lists.outer, lists.n_outer, first))
              << sc.name << ": level " << lists.level << " outer list misses the first stop of the ray from (" << p.x
              << ", " << p.y << ") at " << static_cast<double>(phi);
          if (m.exact())
            ASSERT_TRUE(holds_one_of(lists.outer, cut_beyond(first, stops), first))
                << sc.name << ": the sorted list cut beyond the first stop misses it";
          else
            ASSERT_TRUE(holds_one_of(lists.outer, lists.outer_within(beyond(first, stops)), first))
                << sc.name << ": the sorted W+ list cut beyond the first stop misses it";
        }
        if (!m.exact() && m.inner().locate(p) == Location::Inside) {
          const std::vector<std::uint32_t> first = first_stops(p, phi, m.inner().edges());
          ASSERT_FALSE(first.empty());
          ++rays_inner;
          ASSERT_TRUE(holds_one_of(lists.inner, lists.n_inner, first))
              << sc.name << ": level " << lists.level << " inner list misses the first exit of the ray from (" << p.x
              << ", " << p.y << ") at " << static_cast<double>(phi);
          ASSERT_TRUE(holds_one_of(lists.inner, cut_beyond(first, m.inner().edges()), first))
              << sc.name << ": the sorted W- list cut beyond the first exit misses it";
        }
      }
    }
    found += here;
    EXPECT_GE(here, test::scaled(300, 40)) << sc.name << ": the index held too few of the fans drawn";
  }
  EXPECT_GT(rays_outer, test::scaled(8000, 800));
  EXPECT_GT(rays_inner, test::scaled(1000, 100));
  std::printf("%ld fans found, %ld rays on W+ lists, %ld on W- lists\n", found, rays_outer, rays_inner);
}

// A fan that sticks out of every block or sector is not served, and the lists of a fan inside
// another's are served from a level at least as fine.
TEST(ListIndex, FindServesOnlyFansInsideABlockAndSector) {
  RoundingGuard guard;
  const Workspace w = read_poly(test::map_path("lab_lidar.poly"));
  const std::vector<EdgeData> edges = detail::make_edge_data(w);
  const ListIndex index(edges, nullptr, nullptr, w.bbox(), {});
  const BBox2& box = w.bbox();
  detail::Fan wide;
  wide.px = Interval(box.xmin, box.xmax);
  wide.py = Interval(box.ymin, box.ymax);
  wide.set_cone({1, 0}, {0.9, 0.1});
  ListIndex::Lists lists;
  EXPECT_FALSE(index.find(wide, lists)) << "a fan over the whole map";
  detail::Fan wide_cone;
  wide_cone.px = Interval(box.xmin + 0.01 * box.width(), box.xmin + 0.02 * box.width());
  wide_cone.py = Interval(box.ymin + 0.01 * box.height(), box.ymin + 0.02 * box.height());
  wide_cone.set_cone({1, 0}, {std::cos(1.5), std::sin(1.5)});  // wider than a level-3 sector (1.37 rad)
  EXPECT_FALSE(index.find(wide_cone, lists)) << "a cone wider than every sector";
  Rng rng(3);
  int nested = 0;
  for (int t = 0; t < 200; ++t) {
    const double cx = rng.uniform(box.xmin, box.xmax), cy = rng.uniform(box.ymin, box.ymax);
    const double r = rng.uniform(0, box.width() / 16), from = rng.uniform(-3, 3), width = rng.uniform(0.01, 0.3);
    detail::Fan outer_fan, inner_fan;
    outer_fan.px = Interval(cx - r, cx + r);
    outer_fan.py = Interval(cy - r, cy + r);
    outer_fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + width), std::sin(from + width)});
    inner_fan.px = Interval(cx - r / 2, cx + r / 2);
    inner_fan.py = Interval(cy - r / 2, cy + r / 2);
    inner_fan.set_cone({std::cos(from + width / 4), std::sin(from + width / 4)},
                       {std::cos(from + width / 2), std::sin(from + width / 2)});
    ListIndex::Lists a, b;
    if (!index.find(outer_fan, a)) continue;
    ASSERT_TRUE(index.find(inner_fan, b));
    EXPECT_GE(b.level, a.level);
    ++nested;
  }
  EXPECT_GT(nested, 50);
}

// The memory bound: a level that would not fit is dropped whole, and a bound below the first
// level leaves no index (every box is then classified from every edge, as without one).
TEST(ListIndex, LevelsThatWouldNotFitAreDropped) {
  RoundingGuard guard;
  const Workspace w = read_poly(test::map_path("lab_lidar.poly"));
  const std::vector<EdgeData> edges = detail::make_edge_data(w);
  const ListIndex full(edges, nullptr, nullptr, w.bbox(), {});
  ASSERT_EQ(full.first_level(), 3);
  ASSERT_EQ(full.last_level(), 4);
  ListIndex::Options tight;
  tight.max_entries = full.entries() - 1;
  const ListIndex one(edges, nullptr, nullptr, w.bbox(), tight);
  EXPECT_EQ(one.first_level(), 3);
  EXPECT_EQ(one.last_level(), 3);
  EXPECT_GT(one.entries(), 0u);
  EXPECT_LT(one.entries(), full.entries());
  tight.max_entries = one.entries() - 1;
  const ListIndex none(edges, nullptr, nullptr, w.bbox(), tight);
  EXPECT_TRUE(none.empty());
  detail::Fan fan;
  fan.px = Interval(w.bbox().xmin, w.bbox().xmin + 0.01);
  fan.py = Interval(w.bbox().ymin, w.bbox().ymin + 0.01);
  fan.set_cone({1, 0}, {0.99, 0.01});
  ListIndex::Lists lists;
  EXPECT_FALSE(none.find(fan, lists));
}

// A leaf's children read no lists, so its scans may stop once the class is known: near the walls
// of a grid (boxes about a voxel wide at n = 256, cones of 2π/256, short and long readings), the
// class is the same as with the lists written in full.
TEST(ListIndex, ALeafIsClassifiedAsWithItsListsWritten) {
  const MapInterval m = load_map_interval(test::map_path("ros/depot.yaml"));
  RoundingGuard guard;
  const MapEdges e(m);
  const BBox2& box = m.outer().bbox();
  std::vector<std::uint32_t> all_outer(e.outer.size()), all_inner(e.inner.size()), out_outer, out_inner;
  std::iota(all_outer.begin(), all_outer.end(), 0u);
  std::iota(all_inner.begin(), all_inner.end(), 0u);
  Rng rng(12);
  long excluded = 0, undecided = 0;
  for (int t = 0; t < test::scaled(20000, 3000); ++t) {
    // A box beside a W⁻ edge, where positions may lie in the band.
    const EdgeData& near = e.inner[rng.next() % e.inner.size()];
    const double f = rng.uniform(), w = rng.uniform(0.2, 1) * box.width() / 256, h = rng.uniform(0.2, 1) * box.height() / 256;
    const double x = near.ax + f * (near.bx - near.ax) + rng.uniform(-w, w), y = near.ay + f * (near.by - near.ay) + rng.uniform(-h, h);
    const double from = rng.uniform(-std::numbers::pi, std::numbers::pi), width = 2 * std::numbers::pi / 256;
    detail::Fan fan;
    fan.px = Interval(x - w / 2, x + w / 2);
    fan.py = Interval(y - h / 2, y + h / 2);
    fan.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + width), std::sin(from + width)});
    const double d = t % 2 ? rng.uniform(0, 0.4) : rng.uniform(0, 10);
    const detail::Reading r{std::max(0.0, d - 0.01), d + 0.01};
    const detail::EdgeList outer{&e.outer, all_outer.data(), all_outer.size(), &out_outer};
    const detail::EdgeList inner{&e.inner, all_inner.data(), all_inner.size(), &out_inner};
    const auto with_lists = detail::classify_interval(outer, inner, true, fan, r, true, nullptr, nullptr, &e.entry, true);
    const auto leaf = detail::classify_interval(outer, inner, true, fan, r, true, nullptr, nullptr, &e.entry, false);
    ASSERT_EQ(with_lists, leaf) << "box [" << fan.px.inf() << ", " << fan.px.sup() << "] x [" << fan.py.inf() << ", "
                                << fan.py.sup() << "], heading " << from << ", reading " << d;
    ++(with_lists == detail::BoxClass::Excluded ? excluded : undecided);
  }
  EXPECT_GT(excluded, test::scaled(2000, 300));
  EXPECT_GT(undecided, test::scaled(2000, 300));
}

// W⁺'s far edges (those beyond the reading over a fan holding the box's, after kFarEdges in the
// list its parent wrote) change no class: beside the depot grid's walls and in its open space,
// a box classified from its parent's lists gets the same class whether their far edges are
// scanned as far edges or in full.
TEST(ListIndex, FarEdgesOfWPlusChangeNoClass) {
  const MapInterval m = load_map_interval(test::map_path("ros/depot.yaml"));
  RoundingGuard guard;
  const MapEdges e(m);
  const BBox2& box = m.outer().bbox();
  std::vector<std::uint32_t> all_outer(e.outer.size()), all_inner(e.inner.size()), o1, i1, o2, i2;
  std::iota(all_outer.begin(), all_outer.end(), 0u);
  std::iota(all_inner.begin(), all_inner.end(), 0u);
  Rng rng(13);
  long excluded = 0, undecided = 0, with_far = 0;
  for (int t = 0; t < test::scaled(20000, 3000); ++t) {
    // A parent box two voxels wide at n = 256, beside a W⁻ edge or anywhere, and a child inside it.
    const bool beside = t % 2 == 0;
    const double w = 2 * box.width() / 256, h = 2 * box.height() / 256, width = 4 * std::numbers::pi / 256;
    double x, y;
    if (beside) {
      const EdgeData& near = e.inner[rng.next() % e.inner.size()];
      const double f = rng.uniform();
      x = near.ax + f * (near.bx - near.ax) + rng.uniform(-w, w), y = near.ay + f * (near.by - near.ay) + rng.uniform(-h, h);
    } else {
      x = rng.uniform(box.xmin, box.xmax), y = rng.uniform(box.ymin, box.ymax);
    }
    const double from = rng.uniform(-std::numbers::pi, std::numbers::pi);
    detail::Fan parent;
    parent.px = Interval(x - w / 2, x + w / 2);
    parent.py = Interval(y - h / 2, y + h / 2);
    parent.set_cone({std::cos(from), std::sin(from)}, {std::cos(from + width), std::sin(from + width)});
    const int cx = static_cast<int>(rng.next() % 2), cy = static_cast<int>(rng.next() % 2), ck = static_cast<int>(rng.next() % 2);
    detail::Fan child;
    child.px = Interval(x - w / 2 + cx * w / 2, x + cx * w / 2);
    child.py = Interval(y - h / 2 + cy * h / 2, y + cy * h / 2);
    const double cf = from + ck * width / 2;
    child.set_cone({std::cos(cf), std::sin(cf)}, {std::cos(cf + width / 2), std::sin(cf + width / 2)});
    const double d = t % 3 == 0 ? rng.uniform(0, 0.4) : rng.uniform(0, 12);
    const detail::Reading r{std::max(0.0, d - 0.01), d + 0.01};
    // The band flag as refine() would pass it for a box beside a wall; in open space both ways.
    const bool band = beside || t % 4 == 1;
    const detail::EdgeList po{&e.outer, all_outer.data(), all_outer.size(), &o1};
    const detail::EdgeList pi{&e.inner, all_inner.data(), all_inner.size(), &i1};
    if (detail::classify_interval(po, pi, band, parent, r, true, nullptr, nullptr, &e.entry, true) ==
        detail::BoxClass::Excluded)
      continue;
    const auto mark = std::find(o1.begin(), o1.end(), detail::kFarEdges);
    const std::size_t n_near = static_cast<std::size_t>(mark - o1.begin());
    with_far += mark != o1.end();
    const detail::EdgeList so{&e.outer, o1.data(), n_near, &o2, mark == o1.end() ? nullptr : o1.data() + n_near + 1,
                              mark == o1.end() ? 0 : o1.size() - n_near - 1};
    const detail::EdgeList si{&e.inner, i1.data(), i1.size(), &i2};
    const auto split = detail::classify_interval(so, si, band, child, r, true, nullptr, nullptr, &e.entry, true);
    std::vector<std::uint32_t> joined(o1.begin(), o1.end());
    joined.erase(std::remove(joined.begin(), joined.end(), detail::kFarEdges), joined.end());
    const detail::EdgeList jo{&e.outer, joined.data(), joined.size(), &o2};
    const auto full = detail::classify_interval(jo, si, band, child, r, true, nullptr, nullptr, &e.entry, true);
    ASSERT_EQ(split, full) << "box [" << child.px.inf() << ", " << child.px.sup() << "] x [" << child.py.inf() << ", "
                           << child.py.sup() << "], heading " << cf << ", reading " << d << ", band " << band;
    ++(full == detail::BoxClass::Excluded ? excluded : undecided);
  }
  EXPECT_GT(excluded, test::scaled(500, 60));
  EXPECT_GT(undecided, test::scaled(2000, 300));
  EXPECT_GT(with_far, test::scaled(2000, 300));
  std::printf("%ld excluded, %ld kept, %ld parents with far edges\n", excluded, undecided, with_far);
}

// Built under 1, 2 or 8 threads, the index is the same: every fan gets the same lists.
TEST(ListIndex, TheSameWhateverTheThreadCount) {
  const MapInterval m = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  RoundingGuard guard;
  const MapEdges e(m);
  std::vector<ListIndex> built;
  for (int threads : {1, 2, 8}) {
    tbb::global_control c(tbb::global_control::max_allowed_parallelism, threads);
    built.emplace_back(e.outer, &e.inner, &e.entry, m.outer().bbox(), ListIndex::Options{});
  }
  Rng rng(5);
  int compared = 0;
  for (int t = 0; t < 500; ++t) {
    const detail::Fan fan = small_fan(rng, m.outer().bbox());
    ListIndex::Lists a;
    if (!built[0].find(fan, a)) continue;
    ++compared;
    for (std::size_t b = 1; b < built.size(); ++b) {
      ListIndex::Lists other;
      ASSERT_TRUE(built[b].find(fan, other));
      ASSERT_EQ(outer_of(a), outer_of(other));
      ASSERT_EQ(inner_of(a), inner_of(other));
    }
  }
  EXPECT_GT(compared, 300);
  EXPECT_EQ(built[0].entries(), built[2].entries());
}

// Written and read back, from a stream or in place from a file, the index is the same; read with
// another key, cut short, with a byte changed, or for a map with fewer edges than its lists name,
// it is refused with the reason, both ways.
TEST(ListIndex, ACacheReadsBackTheSameIndexAndRefusesAnyOther) {
  const MapInterval m = load_map_interval(test::map_path("ros/tb3_sandbox.yaml"));
  RoundingGuard guard;
  const MapEdges e(m);
  const std::vector<EdgeData>&outer = e.outer, &inner = e.inner;
  const ListIndex built(outer, &inner, &e.entry, m.outer().bbox(), {});
  const std::uint64_t key = ListIndex::key_of(outer, &inner, m.outer().bbox(), {});
  std::ostringstream out;
  built.write(out, key);
  const std::string bytes = out.str();
  const std::string path = ::testing::TempDir() + "fdml_list_index_cache.idx";
  auto save = [&](const std::string& data) { std::ofstream(path, std::ios::binary | std::ios::trunc) << data; };
  std::string why;
  ListIndex streamed, mapped;
  {
    std::istringstream in(bytes);
    ASSERT_TRUE(ListIndex::read(in, key, outer.size(), inner.size(), streamed, why)) << why;
    save(bytes);
    ASSERT_TRUE(ListIndex::read_file(path, key, outer.size(), inner.size(), mapped, why)) << why;
    std::filesystem::remove(path);  // the mapping outlives the file's name
  }
  int compared = 0;
  for (const ListIndex* back : {&streamed, &mapped}) {
    EXPECT_EQ(back->entries(), built.entries());
    EXPECT_EQ(back->bytes(), built.bytes());
    Rng rng(9);
    for (int t = 0; t < 400; ++t) {
      const detail::Fan fan = small_fan(rng, m.outer().bbox());
      ListIndex::Lists a, b;
      if (!built.find(fan, a)) continue;
      ASSERT_TRUE(back->find(fan, b));
      ++compared;
      ASSERT_EQ(outer_of(a), outer_of(b));
      ASSERT_EQ(inner_of(a), inner_of(b));
      ASSERT_EQ(std::vector<std::uint16_t>(a.outer_lo2, a.outer_lo2 + a.n_outer), std::vector<std::uint16_t>(b.outer_lo2, b.outer_lo2 + b.n_outer));
      ASSERT_EQ(std::vector<std::uint16_t>(a.inner_lo2, a.inner_lo2 + a.n_inner), std::vector<std::uint16_t>(b.inner_lo2, b.inner_lo2 + b.n_inner));
    }
  }
  EXPECT_GT(compared, 400);
  auto refused = [&](const std::string& data, std::uint64_t k, std::size_t n_outer, const std::string& reason) {
    for (const bool from_file : {false, true}) {
      ListIndex unchanged;
      std::string w;
      bool ok = false;
      if (from_file) {
        save(data);
        ok = ListIndex::read_file(path, k, n_outer, inner.size(), unchanged, w);
      } else {
        std::istringstream in(data);
        ok = ListIndex::read(in, k, n_outer, inner.size(), unchanged, w);
      }
      EXPECT_FALSE(ok) << reason;
      EXPECT_NE(w.find(reason), std::string::npos) << "got '" << w << "', expected '" << reason << "'";
      EXPECT_TRUE(unchanged.empty());
    }
  };
  refused(bytes, key ^ 1, outer.size(), "another map");
  refused(bytes.substr(0, bytes.size() / 2), key, outer.size(), "cut short");
  refused(bytes.substr(0, 20), key, outer.size(), "cut short");
  refused("not an index at all", key, outer.size(), "not an fdml map index");
  for (const std::size_t at : {bytes.size() - 1, bytes.size() / 2, std::size_t{60}}) {
    std::string flipped = bytes;
    flipped[at] = static_cast<char>(flipped[at] ^ 0x10);
    refused(flipped, key, outer.size(), "checksum");
  }
  std::string other_format = bytes;
  other_format[8] = static_cast<char>(other_format[8] + 1);
  refused(other_format, key, outer.size(), "cache format");
  refused(bytes, key, outer.size() / 2, "do not fit");
  refused(bytes + '\0', key, outer.size(), "bytes after its end");
  refused("", key, outer.size(), "not an fdml map index");  // an empty file is not mapped: read as a stream
  std::filesystem::remove(path);
  ListIndex none;
  EXPECT_FALSE(ListIndex::read_file(path, key, outer.size(), inner.size(), none, why));
  EXPECT_EQ(why, "no cache yet");
}

}  // namespace
}  // namespace fdml
