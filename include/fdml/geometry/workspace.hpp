#pragma once
/// \file
/// The workspace W: a validated polygon with holes.
#include <string>
#include <vector>

#include "fdml/geometry/types.hpp"

namespace fdml {

enum class Location { Inside, Boundary, Outside };

/// Where each vertex came from, so that validation errors can name a file and a line.
struct RingSource {
  std::string file = "<memory>";
  std::vector<std::vector<int>> lines;  ///< lines[r][v]: source line of vertex v of ring r (or empty)
};

/// A closed polygonal region with holes. Invariants established by from_rings: the outer ring is
/// counter-clockwise, holes are clockwise, rings are simple, holes lie strictly inside the outer
/// ring and are pairwise disjoint, so the free space is always on the left of every edge.
class Workspace {
 public:
  /// Validates and normalises `rings` (first = outer boundary, then holes; orientation free).
  /// \throws InvalidWorkspace naming the file, line and reason (fewer than 3 vertices, repeated
  ///   consecutive vertex, non-finite coordinate, self-intersecting ring, hole outside or crossing
  ///   the outer ring, overlapping holes, zero area).
  /// Running time O(V log V) expected for V vertices (grid-accelerated crossing search with exact
  /// predicates). The tests hold these checks against CGAL's is_valid_polygon_with_holes.
  static Workspace from_rings(std::vector<Ring> rings, const RingSource& source = {});

  /// Rings as normalised (outer first, counter-clockwise; holes clockwise).
  const std::vector<Ring>& rings() const { return rings_; }
  /// All boundary edges, free space on their left; indices are RayHit::edge values.
  const std::vector<Edge>& edges() const { return edges_; }
  /// Bounding box of the outer ring.
  const BBox2& bbox() const { return bbox_; }
  /// A label for messages and output (the file name by default).
  const std::string& name() const { return name_; }
  void set_name(std::string name) { name_ = std::move(name); }
  /// Area of the free space (outer area minus holes).
  double area() const { return area_; }

  /// Exact point location (exact orientation predicates on the double inputs). O(V).
  Location locate(Point2 p) const;

 private:
  std::vector<Ring> rings_;
  std::vector<Edge> edges_;
  BBox2 bbox_;
  double area_ = 0;
  std::string name_;
};

/// Signed area of a ring (positive when counter-clockwise).
double signed_area(const Ring& ring);

/// Euclidean distance from p to the segment [a, b], in double (for sampling, never a decision).
double distance_to_segment(Point2 p, Point2 a, Point2 b);

}  // namespace fdml
