#pragma once
/// \file
/// Certified localization from a few distance readings (DESIGN §3, §5, §6).
#include <array>
#include <cstdint>
#include <limits>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fdml/cloud/voxel_cloud.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Bounds on a motion's parts that the localizer accepts: |dx|, |dy| ≤ 1e150 (their squares stay
/// finite) and |dθ| ≤ 1e6 rad (a turn's double still resolves the finest heading cell).
inline constexpr double kMaxMotionStep = 1e150;
inline constexpr double kMaxMotionTurn = 1e6;

/// One reading: the sensor at q ⊕ motion measured `distance` along its heading.
struct Measurement {
  Motion<double> motion;
  /// Measured distance d > 0; NaN means "no return" (then h > max_range).
  double distance = std::numeric_limits<double>::quiet_NaN();
  /// Absolute tolerance ε_abs for this reading; NaN means "use the set's default".
  double tolerance = std::numeric_limits<double>::quiet_NaN();
  /// Sensor range; +∞ if unlimited. Required (finite) for a "no return" reading.
  double max_range = std::numeric_limits<double>::infinity();
  bool no_return() const { return distance != distance; }
};

/// Certified: interval enclosures, never loses a consistent pose. Heuristic: the paper's marching
/// voxels (corner sampling + dilation), the baseline.
enum class Mode { Certified, Heuristic };
/// Where the heuristic's corner sampling runs (the certified mode always runs on the CPU).
enum class Device { Cpu, OpenCl };
/// One component; several; none (no pose of this map fits the readings); a budget ran out.
enum class Status { Unique, Ambiguous, Inconsistent, BudgetExceeded };

/// "certified" / "heuristic", and the status names of DESIGN §5 ("unique", …).
const char* to_string(Mode m);
/// "certified" or "heuristic". \throws InvalidMeasurement naming the unknown mode.
Mode parse_mode(const std::string& name);
/// Whether this build has OpenCL and a usable double-precision device.
bool opencl_available();
const char* to_string(Status s);

/// Query options; the defaults are the paper's setting at n = 200 with exact readings.
struct LocalizeOptions {
  int resolution = 200;            ///< n: cells per axis
  Mode mode = Mode::Certified;
  Device device = Device::Cpu;     ///< OpenCl: heuristic corner sampling on an OpenCL device
  double tolerance = 0;            ///< default ε_abs for readings without their own
  double relative_tolerance = 0;   ///< ε_rel: ε = ε_abs + ε_rel·d
  int max_outliers = 0;            ///< a box survives if at most this many readings discard it
  double motion_tolerance_xy = 0;  ///< δxy: bound on each motion's translation error (metres)
  double motion_tolerance_theta = 0;  ///< δθ: bound on each motion's rotation error (radians)
  /// Prune inherited edge lists (DESIGN §3) and tighten boxes of positions cut by one wall
  /// (proofs/03 E8); off, the plain enclosure that dense classification equals, for tests.
  bool prune_edges = true;
  /// With prune_edges, start from the map's index of edge lists for coarse fans (built on the
  /// first query that uses it, once per map) instead of enclosing every edge at the first levels.
  /// The answer stays certified; off, the first levels enclose every edge, for comparison.
  /// Proof: proofs/04-completeness.md (C9).
  bool map_index = true;
  /// With prune_edges, discard a box for a reading when no point at the reading's distance from
  /// it, along its headings, may lie where a ray could stop (the reading's annulus meets no wall,
  /// proofs/03 E11): what removes the boxes whose rays graze an obstacle's silhouette but read a
  /// distance between its near and far walls. Off only for comparison.
  bool annulus = true;
  /// With prune_edges and no outliers allowed, discard a box that every reading keeps when no
  /// position of it meets all of the slabs the readings' nearest walls put the sensor in (proofs/03
  /// E12): the readings must fit one pose, not each some pose of the box. Off only for comparison.
  bool slabs = true;
  /// With map_index, also the map's table (one per resolution, built on first use) of the
  /// distances h may take over small cells of sensor poses: a box goes for a reading whose
  /// distance no cell under it may take, at a few look-ups (proofs/04 C10). Off only for comparison.
  bool reach_table = true;
  /// Certified: classify on the grid of subdivision·n cells and keep a voxel of n only when one
  /// of its subdivision³ sub-voxels survives. Each test holds for a whole box, so a voxel that
  /// passes every reading alone (each somewhere else in it) but no sub-voxel passes them all is
  /// dropped; the cloud stays certified. 1: the plain classification.
  int subdivision = 1;
  /// Certified: each voxel of a component with at most polish_max_voxels voxels is tested again
  /// on polish³ sub-voxels (depth first, stopping at the first that fits every reading) and
  /// dropped when none fits. The small components that readings met in different corners of a
  /// voxel leave disappear; the cloud stays certified. 1: off. Capped so that the sub-voxel grid
  /// has at most 8192 cells per axis. The heuristic mode ignores it.
  int polish = 8;
  std::size_t polish_max_voxels = 64;
  /// Box classifications of one polished voxel's search; a voxel whose search is not done by then
  /// stays (sound: keeping is always certified). 0 keeps every voxel: the plain cloud. 4096 is 17×
  /// the most any search took on the floor plan and lab (233, k = 2–6): a bound for hostile input.
  long polish_max_boxes = 4096;
  int refine_estimates = 32;       ///< refine this many best components by local least squares
  double time_budget_ms = 60000;   ///< then status BudgetExceeded
  double memory_budget_mib = 2048; ///< for the cloud and the per-resolution tables
};

/// One pose hypothesis: a connected component of the cloud.
struct Estimate {
  Pose<double> pose;   ///< refined estimate (inside the component's box)
  double loss = 0;     ///< Σ (d_i − h(q ⊕ g_i))² at `pose`
  std::size_t voxels = 0;
  /// Label of the component in `Result::cloud.components()` order.
  int component = -1;
  /// Certified box of the component: x, y ranges and a θ range [theta_min, theta_max] with
  /// theta_max possibly > π when the component wraps.
  std::array<double, 6> box{};
};

/// Wall-clock time of each stage of one query, in milliseconds.
struct Timing {
  double setup_ms = 0, classify_ms = 0, polish_ms = 0, components_ms = 0, estimates_ms = 0, total_ms = 0;
};

/// The answer to one query (DESIGN §5): status, cloud, components and ranked estimates.
struct Result {
  Status status = Status::Inconsistent;
  Mode mode = Mode::Certified;
  int resolution = 0;
  int readings = 0;  ///< how many readings the query had (the terms of each estimate's loss)
  VoxelCloud cloud;
  int components = 0;
  std::vector<int> labels;          ///< each cloud voxel's component (VoxelCloud::components)
  std::vector<Estimate> estimates;  ///< sorted by loss
  Timing timing;
  std::uint64_t boxes_classified = 0;  ///< certified: boxes classified; heuristic: corners sampled
  std::uint64_t edge_bounds = 0;  ///< certified: edges bounded over those boxes (the work that follows the map)
  std::string message;              ///< why, for BudgetExceeded
  /// Where the answer assumes the robot stands (MapInterval::positions_note): the cloud is
  /// certified for poses there only.
  std::string positions;
};

/// How suggest_next predicts and groups the next reading.
/// The most voxel-centre hypotheses one suggestion may ask for (each is a ray per candidate).
inline constexpr int kMaxHypotheses = 100000;

struct SuggestOptions {
  double tolerance = 0;            ///< ε of the next reading: predictions closer than 2ε are confusable
  /// Voxels per component, besides the one nearest its estimate; their centres are hypotheses of
  /// the truth in proportion to the component's prior weight.
  int samples_per_component = 8;
  int max_components = 160;        ///< the heaviest components considered
  /// Voxel-centre hypotheses shared by the components in proportion to their prior weight (each
  /// costs a ray per candidate; bench/RESULTS.md has what 500 changed against 8 per component).
  int max_hypotheses = 500;        ///< 1 … kMaxHypotheses
  /// Voxel acceptance sets per suggestion, shared evenly by the kept candidates and the components
  /// (at most 1 + samples_per_component each). When there are fewer than one per component and
  /// candidate, the likeliest components get the voxel nearest their estimate and the others none.
  int enclosure_budget = 3000;
  double clearance = 0.02;         ///< a move keeps the sensor this far from the walls (metres)
  /// Readings already taken: their motions are not suggested again, and among equally good
  /// candidates the one farthest from them (in heading, and position in metres) ranks first. A
  /// reading taken from the initial position along a move's direction proves the move free for
  /// the truth when it exceeds the step, the clearance and its tolerance.
  std::vector<Measurement> measured;
};

/// One candidate motion (relative to the initial pose, DESIGN §1) and how well it separates.
struct Suggestion {
  Motion<double> motion;
  /// E[components left] when the truth is drawn from the components by voxel count times the
  /// likelihood of the estimate's residuals: the ranking key (lower is better). A component is
  /// left when the reading falls in the union of its sampled voxels' acceptance sets (widened by
  /// 2ε), or within 2ε of one of its hypotheses' readings.
  double expected_components = 0;
  /// E[share of the voxels left]: each component's sampled voxels that the reading keeps
  double expected_mass = 0;
  double novelty = 0;        ///< distance to the nearest motion in SuggestOptions::measured
  double entropy_bits = 0;         ///< entropy of the groups of confusable components
  /// Groups of confusable components: runs of the estimates' readings, in order, each within
  /// the confusion spread of the one before.
  int groups = 0;
  /// Per considered component: the reading at its estimate, and the range it may read (the hull
  /// of the readings that keep its sampled voxels in the localizer, widened by 2ε; for the
  /// components that the enclosure budget leaves without acceptance sets, of its hypotheses'
  /// readings widened by a voxel's spread).
  std::vector<std::array<double, 3>> predicted;
};

struct SuggestResult {
  std::vector<Suggestion> ranked;  ///< best first: fewest expected components, then novelty, mass, entropy, motion size
  std::vector<int> components;     ///< indices into Result::estimates of the components considered
  /// Sets of considered components (indices into `components`, ascending) that no candidate
  /// separates: an exact symmetry of the map (or of what the candidates can see). Singletons are
  /// left out; empty when no candidate is usable (`ranked` empty: every candidate measured
  /// already or blocked by a wall).
  std::vector<std::vector<int>> inseparable;
  /// Whether some candidate splits the components considered (false: only twins remain).
  bool separable = false;
  std::string message;  ///< why `ranked` is empty, when it is
  double time_ms = 0;
};

/// Rotations in place by k·π/12 (k = 1 … 23) and straight moves of ±0.1 and ±0.25 m along the
/// initial heading, each followed by a reading at every heading k·π/12.
std::vector<Motion<double>> default_candidates();

/// Real bounds of voxel (i, j, k) of a resolution-n grid over `box` (nearest doubles).
std::array<double, 6> voxel_bounds(const BBox2& box, int n, int i, int j, int k);

/// The map's index of edge lists for coarse fans (LocalizeOptions::map_index), once built.
struct MapIndexInfo {
  double build_ms = 0;        ///< wall time of its build, or of reading it from its cache
  std::size_t bytes = 0;      ///< memory it holds
  int first_level = -1, last_level = -1;  ///< quadtree levels held (2^l cells an axis); -1: none
  bool from_cache = false;    ///< read from the cache file, not built
  /// The tables of where h may reach that queries have built so far, one per resolution (with
  /// the index, at a query's or prepare()'s first use of a resolution): their memory and time.
  std::size_t reach_bytes = 0;
  double reach_ms = 0;
  /// With a cache file: why it was not used ("" when it was, or when there was none), and
  /// whether writing the rebuilt index there failed.
  std::string note;
};
/// "levels 3-4, 11.7 MiB, built in 400 ms" (or "no levels, ..." when none fitted its bound), then
/// "; reach tables 9.1 MiB, built in 900 ms" when there are.
std::string to_string(const MapIndexInfo& info);

/// Preprocesses a workspace once (ray-shooting index, edge data), then answers many queries.
/// Thread-safe: localize() is const and may run concurrently.
class Localizer {
 public:
  /// \throws InternalError if the rounding self-test fails on this machine.
  explicit Localizer(Workspace w);
  /// For a map known up to its error: certified for every true map between W⁻ and W⁺ (lower
  /// bounds from W⁻, upper bounds from W⁺, DESIGN §6); predictions use the nominal map.
  /// \throws as above.
  explicit Localizer(MapInterval map);
  ~Localizer();
  Localizer(Localizer&&) noexcept;
  Localizer& operator=(Localizer&&) noexcept;

  /// The nominal workspace (the map itself when it is exact).
  const Workspace& workspace() const;
  /// The map interval it was built for.
  const MapInterval& map() const;
  /// Builds the map's index of edge lists now if no query has (a robot may call it at start-up, so
  /// that its first answer does not wait for it), and describes it. Thread-safe. The build
  /// encloses the map's edges once per block and sector of its coarsest level (1,024 fans), and
  /// those lists once per block and sector of the next (8,192).
  MapIndexInfo map_index() const;
  /// As map_index(), with a cache file beside the map (any path): when it holds this map's index
  /// (the same edges, map options, cache format and fdml version, checked by a key; its size,
  /// checksum and every list offset checked too), the index is read from it instead of built;
  /// otherwise the index is built and written there (to a temporary file, then renamed), and
  /// `note` says why the file was not used. A file that fails a check is never used.
  MapIndexInfo map_index(const std::string& cache_path) const;

  /// Builds now what localize() builds on its first call with these options and keeps for later
  /// ones: the map index (when the options use it), the grid's cell masks at their resolution
  /// and, with the index, polish's masks of the whole map. A robot may call it at start-up, so
  /// that its first answer costs what later ones do. Thread-safe; the results do not change.
  /// \throws InvalidMeasurement (resolution, subdivision or polish out of range).
  void prepare(const LocalizeOptions& options) const;

  /// Every pose consistent with the readings, as a cloud, components and ranked estimates.
  /// \throws InvalidMeasurement (empty set, NaN motion, distance ≤ 0, bad tolerance, more than
  ///   32 readings, resolution < 4 or > 2^21), ResourceLimit (memory budget too small for n).
  /// Running time follows the size of the answer (adaptive refinement); see DESIGN §3.
  /// Certified mode: proofs/04-completeness.md (C) and proofs/06-proximity.md (N).
  Result localize(const std::vector<Measurement>& readings, const LocalizeOptions& options) const;

  /// h(q ⊕ g) by exact ray shooting; NaN if the sensor pose is outside W or not finite. O(V) for the
  /// point location plus one ray.
  double predicted_reading(const Pose<double>& q, const Motion<double>& g) const;
  /// L(q) = Σ (d_i − h(q ⊕ g_i))² (no-return readings add max(0, max_range − h)²). One ray per
  /// reading; sensor positions outside W are not checked.
  double loss(const Pose<double>& q, const std::vector<Measurement>& readings) const;

  /// Ranks candidate motions by how well the reading each would produce tells the components of
  /// `result` apart (DESIGN §1 motions: relative to the initial pose). A move is kept only if a
  /// reading in its direction proves it free (SuggestOptions::measured), or it keeps the sensor at
  /// least `clearance` inside the map for every considered component's estimate. A component is
  /// predicted to be left by a reading that meets the acceptance set of one of its sampled voxels:
  /// the readings for which the localizer keeps that voxel, from the same enclosures.
  /// O(candidates · components · samples) rays, plus `enclosure_budget` acceptance sets of O(E)
  /// each (fewer edges where a certain hit stops the scan).
  /// \throws InvalidMeasurement if `result` has no component or `candidates` is empty.
  SuggestResult suggest_next(const Result& result, const std::vector<Motion<double>>& candidates,
                             const SuggestOptions& options = {}) const;

  /// The dense reference: every voxel classified on its own with the full edge list.
  /// \throws as localize(). O(n³ · E · k): for tests and benchmarks at small n only.
  VoxelCloud classify_dense(const std::vector<Measurement>& readings, const LocalizeOptions& options) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace fdml
