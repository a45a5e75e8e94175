#pragma once
/// \file
/// A map known up to its error (DESIGN §6): W⁻ ⊆ (true free space) ⊆ W⁺, and the conservative
/// offsets and occupancy-grid conversions that build one.
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "fdml/geometry/workspace.hpp"

namespace fdml {

/// Pixels of a raster in the world: pixel (i, j), j pointing up, covers
/// origin + R(yaw)·([i, i+1] × [j, j+1])·resolution.
struct PixelRaster {
  int width = 0, height = 0;
  double resolution = 0, origin_x = 0, origin_y = 0, yaw = 0;
  std::vector<std::uint8_t> on;  ///< row-major, row 0 at the bottom
  bool at(int i, int j) const {
    return i >= 0 && j >= 0 && i < width && j < height && on[static_cast<std::size_t>(j) * width + i];
  }
};

/// A strip of wall a ray crosses only through the obstacle (proofs/04 C7): a ray from a point
/// beyond the gate (the face moved `depth` along its left normal, toward the free side) that
/// crosses the gate and then the face has met the obstacle by the time it reaches the face.
struct WallStrip {
  Edge face;     ///< the far face, its free side (where such rays start) on its left
  double depth;  ///< the strip's width, > 0
};

/// W⁻ (certainly free), W⁺ (possibly free), the positions the robot may stand at (a subset of
/// W⁺; all of W⁺ unless the map says more) and a nominal map for predictions (losses, simulated
/// readings, the heuristic mode). A plain polygon is the case W⁻ = W = W⁺. Copies share the
/// workspaces.
class MapInterval {
 public:
  /// The exact map: W⁻ = W⁺ = w.
  explicit MapInterval(Workspace w);
  /// \pre inner ⊆ outer and nominal between them; the constructors of this file guarantee it.
  /// `positions`, when given, holds every position the robot may stand at (a subset of outer).
  /// `walls`: segments inside W⁺ that no ray of the true free space crosses (proofs/04 C6, the
  /// seams where the wall faces of two sides may meet); upper bounds stop at them too.
  MapInterval(Workspace nominal, Workspace inner, Workspace outer, std::shared_ptr<const PixelRaster> positions = {},
              std::string positions_note = {}, std::vector<Edge> walls = {}, std::vector<WallStrip> strips = {});

  const Workspace& nominal() const { return *nominal_; }
  const Workspace& inner() const { return inner_ ? *inner_ : *nominal_; }
  const Workspace& outer() const { return outer_ ? *outer_ : *nominal_; }
  /// Whether W⁻ = W⁺ (then inner() and outer() are nominal()).
  bool exact() const { return !inner_; }
  /// The pixels that hold every position the robot may stand at, or null: anywhere in W⁺.
  const PixelRaster* positions() const { return positions_.get(); }
  /// Segments inside W⁺ that bound the true free space as walls do (see the constructor).
  const std::vector<Edge>& walls() const { return walls_; }
  /// Strips of walls one pixel thick that rays cross only through the obstacle (ThinWalls::Solid).
  const std::vector<WallStrip>& strips() const { return strips_; }
  /// Where the answer assumes the robot stands, in words (for results and messages).
  std::string positions_note() const;
  /// Whether the robot may stand at p: inside a position pixel, or in W⁺ when the map does not
  /// bound positions. O(1) with a raster, O(log E)-ish point location otherwise.
  bool may_stand_at(Point2 p) const;
  /// The same interval with every workspace named `name` (the name errors and results use).
  MapInterval renamed(const std::string& name) const;

 private:
  std::shared_ptr<const Workspace> nominal_, inner_, outer_;
  std::shared_ptr<const PixelRaster> positions_;
  std::string positions_note_;
  std::vector<Edge> walls_;
  std::vector<WallStrip> strips_;
};

/// How offset_map rasterises.
struct OffsetOptions {
  /// Pixel size of the conservative raster; 0 = δ/4, enlarged if needed so that neither axis
  /// exceeds `max_pixels` pixels.
  double pixel = 0;
  int max_pixels = 4000;
};

/// The interval of every map whose walls lie within δ of w's: W⁻ ⊆ w ⊖ B(δ) and W⁺ ⊇ w ⊕ B(δ)
/// (erosion and dilation by the closed disc), nominal = w. Conservative raster offset: a pixel
/// joins W⁻ only if its centre is inside w at distance ≥ δ + s/√2 from ∂w, and W⁺ if its centre is
/// within δ + s/√2 of w; the traced rings are then simplified only inward (W⁻) or outward (W⁺).
/// W⁻ keeps its largest connected piece. δ = 0 gives the exact map.
/// \throws InvalidWorkspace if δ is negative or not finite, or leaves no certainly-free pixel.
/// Proof: proofs/04-completeness.md (C5). Running time O(E · (L/s) · (δ/s) + P) for P pixels.
MapInterval offset_map(const Workspace& w, double delta, const OffsetOptions& options = {});

/// A ROS map_server occupancy grid after thresholding (DESIGN §7).
enum class Occupancy : std::uint8_t { Free, Unknown, Occupied };

struct OccupancyGrid {
  int width = 0, height = 0;     ///< pixels
  double resolution = 0;         ///< metres per pixel
  double origin_x = 0, origin_y = 0, origin_yaw = 0;  ///< pose of the lower-left pixel's corner
  std::vector<Occupancy> cells;  ///< row-major as in the image: row 0 is the top (largest y)
  std::string name = "<memory>";
  Occupancy at(int col, int row) const { return cells[static_cast<std::size_t>(row) * width + col]; }
};

/// What an unknown pixel may hold (proofs/04 C6, C6′).
enum class UnknownPixels : std::uint8_t {
  MayBeFree,  ///< map_server's meaning: never observed, so free space or obstacle
  Obstacle,   ///< AMCL's convention (its rays stop at unknown cells): obstacle like an occupied pixel
};

/// "may-be-free" or "obstacle". \throws InvalidWorkspace naming the value and the choices.
UnknownPixels parse_unknown_pixels(const std::string& name);
const char* to_string(UnknownPixels u);

/// What a wall one pixel thick with free space on both sides holds (proofs/04 C6, C7).
enum class ThinWalls : std::uint8_t {
  MayHaveGaps,  ///< map_server's meaning alone: each pixel holds some obstacle, rays may pass between
  Solid,        ///< a straight run of occupied pixels holds one connected obstacle across the run
};

/// "may-have-gaps" or "solid". \throws InvalidWorkspace naming the value and the choices.
ThinWalls parse_thin_walls(const std::string& name);
const char* to_string(ThinWalls t);

struct OccupancyOptions {
  /// A point of the certainly-free space W⁻ must contain; default: its largest component.
  std::optional<Point2> seed;
  /// The stronger UnknownPixels::Obstacle holds when the map covers every place a ray can reach
  /// (no unexplored room behind a gap); it makes clouds far smaller where outlines are dotted.
  UnknownPixels unknown = UnknownPixels::MayBeFree;
  /// The stronger ThinWalls::Solid holds for walls a scan saw whole; it stops rays at walls one
  /// pixel thick, which the default lets them cross.
  ThinWalls thin_walls = ThinWalls::MayHaveGaps;
  /// The sensor's least distance to any obstacle, in metres (a round robot's radius less the
  /// sensor's offset from its centre): positions nearer than that to every point of an occupied
  /// pixel are dropped, and so are those the robot cannot reach at that clearance from the largest
  /// region of the rest (or the seed's). 0: no such bound (proofs/04 C8).
  double clearance = 0;
  /// Largest distance, in pixels, by which simplification may move W⁺ outward (and the nominal
  /// walls); W⁻ keeps the free pixels' edges.
  int simplify_pixels = 1;
};

/// map_server's meaning (DESIGN §6, proofs/04 C6): a free pixel is free; an occupied pixel holds
/// part of an obstacle's surface somewhere inside it; an unknown pixel may be either; the robot
/// stands in mapped free space. Outside the image counts as occupied.
/// - W⁻ = the free pixels 4-connected to the seed (default: the largest such region);
/// - W⁺ = the pixels of the robot's region R (below) and the free pixels of any region, and the
///   occupied ones 8-adjacent to those (a wall face may lie anywhere inside them), 8-connected to
///   W⁻; unknown space walled off from R stays out;
/// - positions = the free pixels of the robot's region R (the pixels not occupied 8-connected to
///   W⁻) and the occupied pixels 8-adjacent to R and to a free pixel (the free space in front of
///   a wall face); unknown pixels hold no position;
/// - nominal = the pixels not occupied grown by half a pixel into the occupied ones (walls in the
///   middle of their pixels), except that an occupied pixel this growth would clear whole (a wall
///   one pixel thick, a speckle) stays whole, for predictions only;
/// - walls = the pixel edges between two occupied pixels of W⁺ that no free pixel and no pixel
///   of R touches both of (the seams of walls two or more pixels thick), merged into runs.
/// - strips (ThinWalls::Solid) = in each straight run of occupied pixels, the part over its
///   inner pixels (all but the two ends) whose neighbours across the run are not occupied, once
///   per side a ray may come from (proofs/04 C7).
/// - with a clearance c > 0, the position raster loses each pixel Q for which some occupied pixel
///   P 8-adjacent to a pixel not occupied has every point of Q within c of every point of P, and
///   keeps the 8-connected part of the rest holding the seed (default: the largest) (C8).
/// With UnknownPixels::Obstacle every unknown pixel is read as occupied (C6′): a wall face may
/// lie inside the unknown pixels bordering free space too, and no ray goes farther into them.
/// W⁻ and W⁺ are traced on pixel edges and simplified only inward and outward. Pixel (col, row)
/// covers origin + R(yaw)·([col, col+1]·res, [height−row−1, height−row]·res).
/// \throws InvalidWorkspace naming the map if there is no free pixel, the seed is not free, the
///   clearance is negative or not finite, or it leaves no position (or not the seed's).
/// \throws ResourceLimit when the clearance is so large that its disc would not fit in memory.
MapInterval occupancy_to_map(const OccupancyGrid& grid, const OccupancyOptions& options = {});

/// A world that the grid's meaning allows (proofs/04 C6), for benchmarks and tests that must not
/// read the grid's own polygons: the free pixels grown by `quarters`/4 pixel (in the 8-neighbour
/// steps of a 4× lattice) into the occupied pixels, except that no occupied pixel is cleared whole
/// (its obstacle stays), unknown pixels taken as obstacles, traced
/// exactly on that lattice; the 4-connected part holding the point `at`, which must be free.
/// \throws InvalidWorkspace if `at` is not in it, or quarters is outside [0, 3].
Workspace occupancy_world(const OccupancyGrid& grid, int quarters, Point2 at);

}  // namespace fdml
