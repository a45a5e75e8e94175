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

/// W⁻ (certainly free), W⁺ (possibly free) and a nominal map for predictions (losses, simulated
/// readings, the heuristic mode). A plain polygon is the case W⁻ = W = W⁺. Copies share the
/// workspaces.
class MapInterval {
 public:
  /// The exact map: W⁻ = W⁺ = w.
  explicit MapInterval(Workspace w);
  /// \pre inner ⊆ outer and nominal between them; the constructors of this file guarantee it.
  MapInterval(Workspace nominal, Workspace inner, Workspace outer);

  const Workspace& nominal() const { return *nominal_; }
  const Workspace& inner() const { return inner_ ? *inner_ : *nominal_; }
  const Workspace& outer() const { return outer_ ? *outer_ : *nominal_; }
  /// Whether W⁻ = W⁺ (then inner() and outer() are nominal()).
  bool exact() const { return !inner_; }

 private:
  std::shared_ptr<const Workspace> nominal_, inner_, outer_;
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

struct OccupancyOptions {
  /// A point of the certainly-free space W⁻ must contain; default: its largest component.
  std::optional<Point2> seed;
  /// Largest distance, in pixels, by which simplification may move W⁻ inward and W⁺ outward.
  int simplify_pixels = 1;
};

/// W⁻ = the free pixels 4-connected to the seed; W⁺ = the pixels not certainly occupied that are
/// 8-connected to W⁻ (outside the image counts as occupied); both traced on pixel edges; nominal
/// = W⁺ (its walls are the occupied pixels). Pixel (col, row) covers
/// origin + R(yaw)·([col, col+1]·res, [height−row−1, height−row]·res).
/// \throws InvalidWorkspace naming the map if there is no free pixel, or the seed is not free.
MapInterval occupancy_to_map(const OccupancyGrid& grid, const OccupancyOptions& options = {});

}  // namespace fdml
