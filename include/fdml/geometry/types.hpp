#pragma once
/// \file
/// Plain geometric value types shared by every layer.
#include <initializer_list>
#include <vector>

namespace fdml {

/// A point or vector in the plane (metres).
struct Point2 {
  double x = 0, y = 0;
  friend bool operator==(const Point2&, const Point2&) = default;
};

/// Axis-aligned box [xmin, xmax] × [ymin, ymax].
struct BBox2 {
  double xmin = 0, ymin = 0, xmax = 0, ymax = 0;
  double width() const { return xmax - xmin; }
  double height() const { return ymax - ymin; }
  /// The largest absolute coordinate: the scale of the rounding of coordinates in the box.
  double magnitude() const {
    double m = 0;
    for (const double v : {xmin, xmax, ymin, ymax}) m = v > m ? v : -v > m ? -v : m;
    return m;
  }
};

/// A closed polygonal ring, vertices in order, without repeating the first at the end.
using Ring = std::vector<Point2>;

/// A boundary edge of the workspace, oriented so that the free space lies on its left.
struct Edge {
  Point2 a, b;
  int ring = 0;   ///< 0 = outer boundary, i > 0 = hole i
  int index = 0;  ///< index of vertex a within its ring
};

}  // namespace fdml

namespace fdml {

/// floor(v) clamped to [0, n − 1], for cell indices; NaN gives 0. Clamping happens in double, so
/// values far outside the grid cannot overflow the int conversion.
inline int cell_index(double v, int n) {
  if (!(v >= 0)) return 0;
  if (v >= n - 1) return n - 1;
  return static_cast<int>(v);
}

}  // namespace fdml
