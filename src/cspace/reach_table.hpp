#pragma once
// Where h may reach over small cells of sensor poses: a table of a map at one resolution, built
// once for every reading, so that refinement drops a box at a few look-ups where enclosing h over
// it would cost an enclosure per reading (issue "Real building maps"). Internal: build and query
// under a RoundingGuard.
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "cspace/enclosure.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/workspace.hpp"

namespace fdml::detail {

class ListIndex;

/// For the cells of a grid of sensor positions over the map's box crossed with sectors of sensor
/// headings, the distance bins that h may fall in at some pose of the cell, as 64 bits: at the
/// finest level from one enclosure of h over the cell's fan with no reading (widened by a sliver,
/// so that a fan of a grid whose cells nest in the table's looks up one cell), and at each
/// coarser level (halved cells and sectors) the union of its children's. A reading whose bins no
/// cell under a fan marks holds for no pose of the fan. A fixed function of the map, its box and
/// the options: deterministic whatever the thread count. Proof: proofs/04-completeness.md (C10).
class ReachTable {
 public:
  struct Options {
    int cells = 128;   ///< finest level: cells per axis
    int sectors = 64;  ///< finest level: heading sectors (at least 4)
  };

  ReachTable() = default;
  /// `inner`, `entry` and `inner_map` (W⁻'s edges, their reversal, W⁻) are null for an exact map;
  /// `index`, when given, starts each block's enclosures from its lists. Builds in parallel.
  ReachTable(const std::vector<EdgeData>& outer, const Workspace& outer_map, const std::vector<EdgeData>* inner,
             const std::vector<EdgeData>* entry, const Workspace* inner_map, const ListIndex* index, Options options);

  bool empty() const { return levels_.empty(); }
  /// The bins that hold some distance of [lo, hi] (hi = ∞: "no return").
  std::uint64_t bins(double lo, double hi) const;
  /// The union of the marks of the cells that may hold a pose of the fan: 0 when every sensor
  /// position lies outside W⁺'s box; every bin when the table is empty.
  std::uint64_t marks(const Fan& fan) const;
  /// The same for sensor positions px × py and the sectors from `first` on to `last` (mod the
  /// sector count): sector_first() of a narrow cone's clockwise edge, sector_last() of the other.
  std::uint64_t marks(const Interval& px, const Interval& py, int first, int last) const;
  int sector_first(Point2 cw) const;
  int sector_last(Point2 ccw) const;
  int sectors() const { return options_.sectors; }
  std::size_t bytes() const;

  /// The table as bytes: magic, format, key, payload size and checksum, then the payload (the
  /// options, the box and each level's marks).
  void write(std::ostream& out, std::uint64_t key) const;
  /// Reads what write() wrote for `key`, a table of `box` and `options`; false, with the reason
  /// in `why`, when the bytes are not such a table (another format, key, box or options) or are
  /// damaged (size, checksum or layout). `out` is unchanged then.
  static bool read(std::istream& in, std::uint64_t key, const BBox2& box, Options options, ReachTable& out,
                   std::string& why);
  /// What a table is a function of besides the map (whose key `map_key` is, ListIndex::key_of):
  /// its options and the format.
  static std::uint64_t key_of(std::uint64_t map_key, const Options& options);

 private:
  // An empty table of this box and these options: the bins' scale and the widening, which both
  // follow from them.
  ReachTable(const BBox2& box, Options options);
  int bin(double t) const;
  struct Level {
    int cells = 0, sectors = 0;
    std::vector<std::uint64_t> marks;  // (j · cells + i) · sectors + s
  };
  Options options_{};
  BBox2 box_{};
  double r0_ = 0, per_log_ = 0;  // bin b in 1..62 starts at r0 · e^((b − 1) / per_log)
  double widen_ = 0;             // cells are widened by this fraction of a cell each side
  std::vector<Level> levels_;
};

}  // namespace fdml::detail
