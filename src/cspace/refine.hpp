#pragma once
// Adaptive refinement and the dense per-voxel reference classification (DESIGN §3).
#include <atomic>
#include <chrono>
#include <cstdint>
#include <span>
#include <vector>

#include "cspace/edge_grid.hpp"
#include "cspace/enclosure.hpp"
#include "cspace/list_index.hpp"
#include "cspace/reach_table.hpp"
#include "fdml/cloud/voxel_cloud.hpp"
#include "fdml/cspace/grid.hpp"

namespace fdml::detail {

/// One measurement as the classifier sees it.
struct MeasurementSpec {
  HeadingTable table;
  Reading reading;
};

/// Everything a classification needs; built once per query.
struct Problem {
  const std::vector<EdgeData>* edges = nullptr;        ///< W⁺ (or the exact map)
  const std::vector<EdgeData>* inner_edges = nullptr;  ///< W⁻ for a map interval, else null
  const std::vector<EdgeData>* entry_edges = nullptr;  ///< W⁻'s edges reversed (reversed_edges), with inner_edges
  const Grid* grid = nullptr;
  const CellMask* mask = nullptr;  ///< cells that may meet W⁺
  const CellMask* band = nullptr;  ///< cells that may meet W⁺ \ W⁻ (map interval only)
  /// Cells that may meet the positions the robot may stand at, where the map bounds them
  /// (occupancy grids); null: `mask`. Sensors need only lie in W⁺.
  const CellMask* position = nullptr;
  const CellMask& position_mask() const { return position ? *position : *mask; }
  /// Those positions' pixels (null: none): with pruning, a box's fans start from the part of the
  /// box that their pixels may cover, not the whole box.
  const PixelRaster* raster = nullptr;
  std::vector<MeasurementSpec> measurements;
  /// The masks' grid has n / mask_scale cells per axis; its cells are unions of this grid's.
  int mask_scale = 1;
  double pos_tol = 0;    ///< motion tolerance δxy
  int max_outliers = 0;
  bool prune = true;
  /// With pruning and no outliers allowed: a box every reading keeps is still dropped when no
  /// position of it meets all of their E12 slabs (proofs/03-enclosure.md, E12).
  bool joint = true;
  /// With pruning: lists for coarse fans, used where shorter than the inherited ones; boxes too
  /// wide for its coarsest level are split without being classified (null: none).
  const ListIndex* list_index = nullptr;
  /// With pruning: where h may reach over small cells of sensor poses. Before any other test, a
  /// reading whose distances no cell under a box's fan may take is excluded for the box and its
  /// children (null: none).
  const ReachTable* reach = nullptr;
  /// The boundary edges (W⁻'s and W⁺'s for a map interval) by cell, for the annulus test (null: none).
  const EdgeGrid* edge_grid = nullptr;
  /// Edge lists a box carries: one per measurement, two for a map interval (W⁺ first, then W⁻).
  std::size_t lists() const { return inner_edges ? 2 * measurements.size() : measurements.size(); }
};

/// Index box: cells [i0, i1) × [j0, j1) × [k0, k1).
struct Box {
  int i0, i1, j0, j1, k0, k1;
  bool leaf() const { return i1 - i0 == 1 && j1 - j0 == 1 && k1 - k0 == 1; }
};

inline std::uint64_t voxel_key(int i, int j, int k) { return VoxelCloud::key_of(i, j, k); }

struct RefineLimits {
  std::uint64_t max_voxels = UINT64_MAX;
  std::chrono::steady_clock::time_point deadline = std::chrono::steady_clock::time_point::max();
};

struct RefineStats {
  std::uint64_t boxes = 0;        ///< boxes classified
  std::uint64_t edge_tests = 0;   ///< edge bounds evaluated
  bool budget_exceeded = false;
};

/// Adaptive refinement from the root box down to single voxels; returns the sorted keys of the
/// surviving voxels (deterministic). Parallel with oneTBB.
/// Proof: proofs/04-completeness.md (C) and proofs/05-adaptive-vs-dense.md (A).
std::vector<std::uint64_t> refine(const Problem& p, const RefineLimits& limits, RefineStats& stats);

/// The edge lists and excluded readings that classify_box() gives a box: valid for every box
/// inside it, as a parent's are for its children.
struct BoxLists {
  std::vector<std::vector<std::uint32_t>> lists;
  std::uint32_t excluded = 0;
};

/// Classifies `b` with the full edge lists; false when no voxel of it survives.
bool box_lists(const Problem& p, const Box& b, BoxLists& out);

/// Whether some voxel of the index box `root` survives every measurement: a depth-first search
/// that stops at the first survivor, or answers true after `max_boxes` classifications (a bound
/// on the work, deterministic, and sound). `within`, when given, holds box_lists() of a box that
/// contains `root`: the search starts from its shorter lists instead of every edge.
/// Proof: proofs/05-adaptive-vs-dense.md (P).
bool any_survivor(const Problem& p, const Box& root, long max_boxes, const BoxLists* within = nullptr);

/// Classifies every voxel independently with the full edge list (the reference for tests and
/// the "dense" benchmark). O(n³ · E · k). Proof: proofs/05-adaptive-vs-dense.md (A).
std::vector<std::uint64_t> classify_dense(const Problem& p);

/// The fan of voxel (i, j, k) for measurement `m` of p; false when no sensor position of the
/// voxel lies in W⁺ (then no reading keeps it). Must run under a RoundingGuard.
bool voxel_fan(const Problem& p, std::size_t m, int i, int j, int k, Fan& fan);

/// The readings that keep a voxel whose fan (voxel_fan()) is `fan`, as sorted disjoint intervals
/// from the full edge lists: acceptance() for an exact map; for a map interval, the one enclosure
/// [lo, hi]. `by_distance` (edges_by_distance() of a box holding the fan's positions) lets an exact
/// map's scan stop early. Must run under a RoundingGuard.
/// Proof: proofs/03-enclosure.md (E, E7), proofs/04-completeness.md (C5).
void voxel_acceptance(const Problem& p, const Fan& fan, std::vector<std::pair<double, double>>& out,
                      const EdgeOrder* by_distance = nullptr);

/// Positions (x, y) of a box.
struct Positions {
  Interval x, y;
};

/// Narrows the box x × y of positions to the part that the raster's pixels may cover (closed
/// squares, widened by far more than the rounding of their corners); false when they cover none.
/// An axis-aligned raster only: a turned one leaves the box as it is. Must run under a
/// RoundingGuard. Proof: proofs/04-completeness.md (C: its step 1).
bool raster_hull(const PixelRaster& r, Interval& x, Interval& y);

/// Whether the box survives all measurements given inherited lists (nullptr = all edges);
/// writes the children's lists, unless `lists` is false (a leaf: they may then be incomplete).
/// `within`, when given, receives a part of the box's positions that holds every consistent
/// pose's (E12's contraction; the whole box without slabs). Exposed for tests.
/// Proof: proofs/04-completeness.md (C, C2), proofs/03-enclosure.md (E12).
bool classify_box(const Problem& p, const Box& b, std::span<const std::vector<std::uint32_t>* const> in,
                  std::vector<std::vector<std::uint32_t>>& out, std::uint32_t& excluded, std::uint64_t* edge_tests,
                  bool lists = true, Positions* within = nullptr);

}  // namespace fdml::detail
