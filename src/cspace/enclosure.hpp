#pragma once
// Certified enclosure of h∘g over a box (DESIGN §3). Internal: needs a RoundingGuard.
#include <cstdint>
#include <limits>
#include <numbers>
#include <utility>
#include <vector>

#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/workspace.hpp"
#include "interval/interval.hpp"
#include "fdml/interval/trig_table.hpp"

namespace fdml::detail {

/// Edge with its free side on the left, and its unit left normal n̂ and offset n̂·a enclosed.
struct EdgeData {
  double ax, ay, bx, by;
  Interval nx, ny, c;
  std::uint32_t prev, next;  ///< the edges before and after it on its ring
  /// 0 for an edge of the boundary. Otherwise the far face of a wall strip (WallStrip): no part of
  /// the boundary, only a certain hit that bounds h from above for the rays that also cross its
  /// gate, the face moved this far along n̂. Proof: proofs/04-completeness.md (C7).
  double gate = 0;
};

/// Precomputes EdgeData; must run under a RoundingGuard.
std::vector<EdgeData> make_edge_data(const Workspace& w);

/// Appends each wall segment (MapInterval::walls) twice, once per direction, so that a ray from
/// either side stops at it; each is its own chain (prev = next = itself: E9 finds no chain in it).
/// Must run under a RoundingGuard. Proof: proofs/04-completeness.md (C6).
void append_two_sided(const std::vector<Edge>& walls, std::vector<EdgeData>& out);

/// Appends each strip's far face with its gate (EdgeData::gate). Must run under a RoundingGuard.
/// Only W⁺'s list may hold them: their lower bounds are no bounds of h. Proof: proofs/04 (C7).
void append_strips(const std::vector<WallStrip>& strips, std::vector<EdgeData>& out);

/// Sensor positions P (an axis box) and the cone of headings, as Cone(cw, ccw) when narrow.
struct Fan {
  Interval px, py;
  bool narrow = false;
  Point2 cw, ccw;     ///< valid when narrow
  /// When narrow, from set_cone: the cone's half-plane normals nr, nl (cw and ccw turned inward)
  /// and lower bounds cr, cl of nr·p, nl·p over P; which box faces bound the fan behind.
  Point2 nr, nl;
  double cr = 0, cl = 0;
  bool face_x0 = false, face_x1 = false, face_y0 = false, face_y1 = false;
  /// Makes the fan narrow with cone (cw, ccw) over the current P. Must run under a RoundingGuard.
  void set_cone(Point2 cw, Point2 ccw);
};

/// A fan's sensor positions: the box x × y moved by the table's offsets over heading cells
/// [k0, k1] and widened by `pos_tol` (motion tolerance δxy). Proof: proofs/03-enclosure.md (E0).
void fan_positions(const HeadingTable& t, int k0, int k1, double pos_tol, Interval& x, Interval& y);

/// Whether the fan of heading cells [k0, k1] is narrow: its cone spans less than π/2, so it is
/// convex and some box face bounds it behind.
inline bool fan_narrow(const HeadingTable& t, int k0, int k1) { return (k1 - k0 + 1) * t.cell_angle < 0.5 * std::numbers::pi; }

/// The fan of a box of heading cells [k0, k1] and xy bounds, for one measurement's table.
/// `pos_tol` widens P (motion tolerance δxy). Proof: proofs/03-enclosure.md (E0).
Fan make_fan(const HeadingTable& t, Interval x, Interval y, int k0, int k1, double pos_tol);

/// What one edge contributes: squared-distance bounds to its part inside the fan.
struct EdgeBound {
  double lo2, hi2;
  bool certain_hit;
  /// The edge may meet P: every edge that does is flagged (a superset).
  bool may_meet_positions;
};

/// Bounds for edge e; false if no ray of the fan can reach e from its free side. With `wall`, the
/// edge is also clipped to the closed free side of wall's line.
/// Proof: proofs/03-enclosure.md (E1, E2, E3, E4, E5, E8).
bool bound_edge(const EdgeData& e, const Fan& fan, EdgeBound& out, const EdgeData* wall = nullptr);

/// Whether e may hold a point p + t·u with p ∈ P, u in the fan's cone and t² ∈ [r_lo2, r_hi2]:
/// false only if it certainly holds none (either side of e). Proof: proofs/03-enclosure.md (E10).
bool may_meet_annulus(const EdgeData& e, const Fan& fan, double r_lo2, double r_hi2);

/// Each vertex's tests for chain_hit2 against one fan, computed once: begin() it with the fan
/// before the first call.
class ChainMemo {
 public:
  ChainMemo& begin(std::size_t vertices, const Fan& fan);

 private:
  enum class Side : std::uint8_t { Right, Left, Between, Behind };
  std::vector<Side> side_;
  std::vector<double> far2_;
  std::vector<std::uint32_t> stamp_;
  std::uint32_t epoch_ = 0;
  double ahead_cw_ = 0, ahead_ccw_ = 0;  // upper bounds of u·p over P for the cone edges u
  Interval cross_cw_, cross_ccw_;        // cross(u, p) over P
  friend double chain_hit2(const std::vector<EdgeData>&, std::uint32_t, const Fan&, ChainMemo&, double);
};
/// A bound on h² for the poses of the fan in W, from a chain of consecutive edges through edge
/// e: from a vertex right of every ray to one left of every ray, every vertex ahead of every
/// position (so every ray crosses it), the squared distance to its farthest vertex; ∞ when there
/// is none within a few edges, or none whose bound is below `below`. Proof: proofs/03-enclosure.md (E9).
double chain_hit2(const std::vector<EdgeData>& edges, std::uint32_t e, const Fan& fan, ChainMemo& memo,
                  double below = std::numeric_limits<double>::infinity());

/// What a box of positions cut by one wall e (the only edge that may meet P) tells about its rays
/// from P ∩ W, all of which start on e's free side: Hit, every ray heads into e's line and crosses
/// it within e (a certain hit); Away, no ray heads into the line (every first hit is on its free
/// side); None, neither is certain. Proof: proofs/03-enclosure.md (E8).
enum class Straddle { None, Hit, Away };
/// With `strict`, Hit also asks every crossing to lie in e's relative interior (not at a vertex).
Straddle straddled_wall(const EdgeData& e, const Fan& fan, bool strict = false);

/// The reading interval a measurement accepts: h ∈ [lo, hi] (hi = ∞ for "no return").
struct Reading {
  double lo, hi;
};

/// The reading's ends squared, rounded outward: 0 without a lower end, ∞ without an upper one.
/// Must run under a RoundingGuard.
inline double squared_lo(const Reading& r) { return r.lo > 0 ? (Interval(r.lo) * r.lo).inf() : 0.0; }
inline double squared_hi(const Reading& r) {
  return r.hi == std::numeric_limits<double>::infinity() ? r.hi : (Interval(r.hi) * r.hi).sup();
}

enum class BoxClass : std::uint8_t { Excluded, Undecided };

/// A condition that the sensor position p of every pose of a fan consistent with a reading meets:
/// n·p ∈ [lo, hi] for some n in (nx, ny) (lo may be −∞, hi +∞). Proof: proofs/03-enclosure.md (E12).
struct Slab {
  Interval nx, ny;
  double lo, hi;
  /// This slab or the next one is met (a clause of alternatives, ending at a slab without it).
  bool or_next = false;
};

/// Up to this many edges a consistent pose's first hit may lie on make one clause of E12 (8 did as
/// well on the bundled grids and the lab; 32 took the campus at n = 512 from 5.8 to 3.8 M boxes).
inline constexpr std::size_t kSlabAlternatives = 32;

/// A narrow fan's cone vectors over their norms, enclosed: computed once per fan for edge_slab().
/// Must run under a RoundingGuard.
struct UnitCone {
  Interval cw_x, cw_y, ccw_x, ccw_y;
  explicit UnitCone(const Fan& fan);
};

/// E12's conditions from edge e of a narrow fan, with D = −n·u over the fan's unit headings u and
/// t_e = (n·p − c)/D the distance along the ray to e's line: `at_least` when h ≤ t_e for every pose
/// of the fan (a certain hit), giving n·p − c ≥ r.lo·D; `at_most` when every consistent pose's
/// first hit, or for a map interval its exit from W⁻, lies on e (h ≥ t_e), giving
/// n·p − c ≤ r.hi·D. Appends nothing when neither gives a bound. Must run under a RoundingGuard.
void edge_slab(const EdgeData& e, const Fan& fan, const UnitCone& unit, const Reading& r, bool at_least, bool at_most,
               std::vector<Slab>& out);

/// Narrows the box x × y to a box that holds every point of it meeting each clause of slabs;
/// false when none does (E12). Must run under a RoundingGuard.
bool contract_by_slabs(Interval& x, Interval& y, const std::vector<Slab>& slabs);

/// Whether some point of the box x × y may meet every clause of slabs: false only when none does (E12).
/// Must run under a RoundingGuard.
inline bool slabs_meet(Interval x, Interval y, const std::vector<Slab>& slabs) { return contract_by_slabs(x, y, slabs); }

/// Classifies the fan against one reading. `in` is the inherited list of candidate edges; the
/// surviving list is written to `out` (may alias nothing). With prune, edges farther than
/// min(hU, reading.hi) are dropped (sound for every pose consistent with this reading), a box
/// cut by one wall is tightened (E8) and chains of short edges bound hU (E9); without, the
/// enclosure is the plain monotone one.
/// `h_lo`, `h_hi` receive the enclosure of h over the fan (over the kept edges).
/// Proof: proofs/03-enclosure.md (E, soundness) and proofs/03-enclosure.md (E6, pruning).
/// With `slabs`, an undecided box appends E12's conditions from its nearest certain hit and, when
/// at most kSlabAlternatives edges are left, one of those edges' (a clause).
BoxClass classify(const std::vector<EdgeData>& edges, const std::uint32_t* in, std::size_t n_in,
                  std::vector<std::uint32_t>& out, const Fan& fan, const Reading& r, bool prune,
                  double* h_lo = nullptr, double* h_hi = nullptr, std::vector<Slab>* slabs = nullptr);

/// In a W⁺ list that classify_interval() wrote, the edges after this mark lay beyond the
/// reading's far end over the fan it was written for (C5 step 1b).
inline constexpr std::uint32_t kFarEdges = UINT32_MAX;

/// An edge set with its inherited candidate list `in` and the list written for the children.
/// For W⁺ in classify_interval(), `far` may hold more candidates known to lie beyond the reading's
/// far end over this fan (those after kFarEdges in a list it wrote).
struct EdgeList {
  const std::vector<EdgeData>* edges;
  const std::uint32_t* in;
  std::size_t n_in;
  std::vector<std::uint32_t>* out;
  const std::uint32_t* far = nullptr;
  std::size_t n_far = 0;
};

/// classify() for a map interval W⁻ ⊆ W ⊆ W⁺ (DESIGN §6): upper bounds from W⁺'s edges, lower
/// bounds from W⁻'s. When the fan's positions may meet W⁺ \ W⁻ (`may_meet_band`) the lower bound
/// is 0, unless (with prune and `entry`, W⁻'s edges reversed, indexed as inner's) every ray
/// certainly enters W⁻ within T: then h ∈ [0, T] ∪ [exit from W⁻, h_U] (C5 step 2b).
/// `h_lo` is 0 in that case. Without `lists` (a leaf: no child reads them) the lists written are
/// incomplete, and a scan stops once the class is known. With `lists` and `prune`, W⁺'s list
/// written puts the edges beyond the reading's far end after kFarEdges; of those (`outer.far`),
/// a scan asks only whether one may be hit. With `slabs`, an undecided box appends E12's
/// conditions from W⁺'s nearest certain hit and, for positions in W⁻ with at most
/// kSlabAlternatives W⁻ edges left, one of those edges' (a clause). Proof: proofs/04-completeness.md (C5).
BoxClass classify_interval(const EdgeList& outer, const EdgeList& inner, bool may_meet_band, const Fan& fan,
                           const Reading& r, bool prune, double* h_lo = nullptr, double* h_hi = nullptr,
                           const std::vector<EdgeData>* entry = nullptr, bool lists = true,
                           std::vector<Slab>* slabs = nullptr);

/// The edges reversed: free side on the right of the originals (W⁻'s edges as seen from outside
/// W⁻). Exact: the normal and offset intervals are negated. Proof: proofs/04-completeness.md (C5).
std::vector<EdgeData> reversed_edges(const std::vector<EdgeData>& edges);

/// Edges by a lower bound of their squared distance from a box of sensor positions: `lb2` by
/// edge index; `order` holds the `sorted` nearest first, in order, then the rest (each no nearer).
/// Per edge, too, whether its free side may hold a position of the box, and an arc of headings
/// [arc_from, arc_from + arc_width] that holds every direction from the box to the edge, in
/// diamond angles: (x, y) ↦ its position in [0, 4) along |x| + |y| = 1, counter-clockwise from
/// (1, 0) (arc_width ≥ 4: any direction).
struct EdgeOrder {
  std::vector<std::uint32_t> order;
  std::vector<double> lb2;
  std::size_t sorted = 0;
  std::vector<char> faces;
  std::vector<double> arc_from, arc_width;
};

/// The EdgeOrder of the box [px] × [py]. O(E) plus sorting the nearest few.
void edges_by_distance(const std::vector<EdgeData>& edges, const Interval& px, const Interval& py, EdgeOrder& out);

/// The readings that poses of the fan may produce, as sorted disjoint intervals: each reachable
/// edge contributes [lo, min(hi, nearest certain hit or chain, E9)], its own bounds. classify() keeps the fan
/// for a reading interval R exactly when R meets this set, so it predicts the classification of
/// a reading not yet taken. Empty when no edge is reachable. With `by_distance` (of a box that
/// holds the fan's positions) the scan skips, and in the sorted part stops at, edges beyond the
/// nearest certain hit, and skips edges that face away from the box or lie outside a narrow fan's
/// cone of headings from every point of it. Proof: proofs/03-enclosure.md (E7, E10).
void acceptance(const std::vector<EdgeData>& edges, const Fan& fan, std::vector<std::pair<double, double>>& out,
                const EdgeOrder* by_distance = nullptr);

/// Sorts the intervals and merges those that overlap (or touch) into sorted disjoint ones.
void merge_intervals(std::vector<std::pair<double, double>>& v);

/// Bounds [lo, hi] of h; lo > hi means that no pose of the fan can see the boundary from inside W.
struct HBounds {
  double lo, hi;
};

/// The enclosure of h over the fan from the full edge list (no reading): contains h(p, φ) for
/// every p ∈ P ∩ W and heading φ of the fan. For tests and diagnostics.
/// Proof: proofs/03-enclosure.md (E).
HBounds enclose(const std::vector<EdgeData>& edges, const Fan& fan);

}  // namespace fdml::detail
