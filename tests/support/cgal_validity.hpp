#pragma once
// A second opinion for the tests: CGAL's validity check of a polygon with holes (exact kernel,
// general polygon set traits). GPL-3.0-or-later (Boolean_set_operations_2): tests only.
#include <vector>

#include "fdml/geometry/types.hpp"

namespace fdml {

/// `rings` must already be oriented (outer counter-clockwise, holes clockwise).
bool cgal_is_valid_polygon_with_holes(const std::vector<Ring>& rings);

}  // namespace fdml
