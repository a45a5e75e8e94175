#pragma once
// A map's index of edge lists for coarse fans (issue "Real building maps"): the lists that
// classification would inherit at the first levels of refinement, computed once per map for every
// reading and resolution, so that a query starts from them instead of enclosing every edge.
// Internal: build and query under a RoundingGuard.
#include <cstdint>
#include <iosfwd>
#include <memory>
#include <string>
#include <vector>

#include "cspace/enclosure.hpp"

namespace fdml::detail {

/// Edge lists by fan: for the blocks of a quadtree over the map's box (each cell widened by a
/// quarter cell) crossed with overlapping heading sectors (at level l, sectors of a little over
/// 1.5·2π/2^l starting every π/2^l), the lists that classify() or classify_interval() keep for
/// that fan with no reading (the interval [0, ∞]). Lists kept for a fan serve every fan inside it,
/// as a parent's serve its children, whatever the reading. Deterministic: a fixed function of the
/// map's edges and box. Proof: proofs/04-completeness.md (C9).
class ListIndex {
 public:
  struct Options {
    int first_level = 3;  ///< coarsest level held (2^l cells an axis)
    int last_level = 4;   ///< finest level held
    std::size_t max_entries = std::size_t{24} << 20;  ///< all lists together; finer levels are dropped first
  };
  /// A fan's lists: into W⁺'s edges (with walls and strips) and, for a map interval, W⁻'s.
  /// Each is sorted by its edges' lower bounds over the index's fan, rounded down to 16 bits
  /// beside it (the top half of a float): the edges beyond a reading's far end are a suffix
  /// (cut_at, outer_within).
  struct Lists {
    const std::uint32_t* outer = nullptr;
    std::size_t n_outer = 0;
    const std::uint32_t* inner = nullptr;
    std::size_t n_inner = 0;
    const std::uint16_t* outer_lo2 = nullptr;
    const std::uint16_t* inner_lo2 = nullptr;
    int level = -1;
    /// How many of the list that a reading prunes (the exact map's, or W⁻'s) have a lower bound of
    /// at most r_hi2: the others are beyond the reading for every fan inside the index's
    /// (proofs/04 C9).
    std::size_t cut_at(double r_hi2) const;
    /// The same count over W⁺'s list (of a map interval): the rest are classify_interval()'s far
    /// edges (proofs/04 C5 step 1b).
    std::size_t outer_within(double r_hi2) const;
  };

  ListIndex() = default;
  /// `inner` and `entry` (W⁻'s edges and their reversal) are null for an exact map. Builds each level
  /// from the one above, in parallel (its tasks hold their own RoundingGuard).
  ListIndex(const std::vector<EdgeData>& outer, const std::vector<EdgeData>* inner,
            const std::vector<EdgeData>* entry, const BBox2& box, const Options& options);

  /// The lists of the finest block and sector holding the fan (its positions in the block's
  /// region, its cone in the sector's, both checked rigorously); false if none does or the fan is
  /// not narrow. Must run under a RoundingGuard.
  bool find(const Fan& fan, Lists& out) const;

  /// What the index is a function of: the edges (end points and strip depths), the box, the
  /// options, the format and fdml's version. A cache holding another key is another map's.
  static std::uint64_t key_of(const std::vector<EdgeData>& outer, const std::vector<EdgeData>* inner, const BBox2& box,
                              const Options& options);
  /// The index as bytes: a header (magic, format, key, payload size and checksum), then the payload,
  /// whose arrays start at multiples of 8 bytes so that they can be used where they lie.
  void write(std::ostream& out, std::uint64_t key) const;
  /// Reads what write() wrote for `key`; false, with the reason in `why`, when the bytes are not
  /// such an index (another format or key) or are damaged (size, checksum, or a list or offset
  /// out of range for edge counts `n_outer`, `n_inner`). `out` is unchanged then.
  static bool read(std::istream& in, std::uint64_t key, std::size_t n_outer, std::size_t n_inner, ListIndex& out,
                   std::string& why);
  /// The same from a file, whose lists are used in place: its pages are mapped, not copied (a
  /// quarter of the time on nav2's warehouse in a fresh process). So a cache must be replaced (a new
  /// file renamed over it, as Localizer does), never rewritten in place while a process reads it.
  static bool read_file(const std::string& path, std::uint64_t key, std::size_t n_outer, std::size_t n_inner,
                        ListIndex& out, std::string& why);

  bool empty() const { return levels_.empty(); }
  int first_level() const { return levels_.empty() ? -1 : levels_.front().level; }
  int last_level() const { return levels_.empty() ? -1 : levels_.back().level; }
  std::size_t entries() const { return n_entries_; }
  std::size_t bytes() const;

 private:
  struct Level {
    int level = 0;
    int cells = 0, sectors = 0;           // 2^l cells an axis, 2^(l+1) sectors
    std::vector<double> x0, x1, y0, y1;   // each cell's region (widened)
    std::vector<Point2> cw, ccw;          // each sector's cone
    std::vector<std::uint64_t> begin;     // (cell, sector) → entries_ offsets, kinds interleaved
  };
  void lists_at(const Level& lv, int a, int b, int s, Lists& out) const;
  static bool from_bytes(std::shared_ptr<const void> storage, const unsigned char* bytes, std::size_t size,
                         std::uint64_t key, std::size_t n_outer, std::size_t n_inner, ListIndex& out, std::string& why);

  std::vector<Level> levels_;
  // Every list's edges, and beside each its lower bound: in the built index's arrays or in a cache
  // file's mapped pages, which storage_ keeps.
  std::shared_ptr<const void> storage_;
  const std::uint32_t* entries_ = nullptr;
  const std::uint16_t* lo2_ = nullptr;
  std::size_t n_entries_ = 0;
  bool interval_ = false;
  BBox2 box_{};
};

}  // namespace fdml::detail
