#pragma once
// Binary pixel sets on the integer lattice and their boundary rings (internal to geometry).
// Pixel (i, j) is the unit square [i, i+1] × [j, j+1], j pointing up. Everything here is exact
// integer arithmetic; coordinates become metres only when a caller maps the rings.
#include <cstdint>
#include <vector>

namespace fdml::detail {

struct PixelMask {
  int width = 0, height = 0;
  std::vector<std::uint8_t> on;  ///< row-major, row 0 at the bottom

  PixelMask() = default;
  PixelMask(int w, int h) : width(w), height(h), on(static_cast<std::size_t>(w) * h, 0) {}
  bool at(int i, int j) const {
    return i >= 0 && j >= 0 && i < width && j < height && on[static_cast<std::size_t>(j) * width + i];
  }
  void set(int i, int j, bool v) { on[static_cast<std::size_t>(j) * width + i] = v; }
  std::size_t count() const;
};

struct IPoint {
  std::int64_t x, y;
  friend bool operator==(const IPoint&, const IPoint&) = default;
};
using IRing = std::vector<IPoint>;

/// Which way a conservative change may move the set: Shrink only removes, Grow only adds.
enum class Bias { Shrink, Grow };

/// Removes (Shrink) or adds (Grow) pixels until no 2×2 block holds exactly two diagonal pixels,
/// so that every boundary is a set of disjoint simple lattice curves.
void make_well_composed(PixelMask& m, Bias bias);

/// Which pixels count as a pixel's neighbours: those sharing an edge, or a corner too.
enum class Neighbours { Four, Eight };

/// Connected components: a label per pixel (−1 for off pixels) and the pixel count of each.
std::vector<int> label_components(const PixelMask& m, std::vector<std::size_t>& sizes,
                                  Neighbours neighbours = Neighbours::Four);

/// Keeps only the pixels labelled `keep`.
void keep_component(PixelMask& m, const std::vector<int>& labels, int keep);

/// Boundary rings of a well-composed set with one 4-connected component: the outer ring first
/// (counter-clockwise), then the holes (clockwise), so the set lies on the left of every edge.
/// Collinear vertices are dropped.
std::vector<IRing> trace_rings(const PixelMask& m);

/// One-sided simplification: Shrink only cuts off convex corners (the region can only lose area),
/// Grow only fills reflex corners (it can only gain area). A cut is made only if no other vertex
/// lies in the cut triangle, so rings stay simple and disjoint, and only if every original vertex
/// it removes lies within `max_dev` pixels of the new edge.
void simplify_rings(std::vector<IRing>& rings, Bias bias, int max_dev);

}  // namespace fdml::detail
