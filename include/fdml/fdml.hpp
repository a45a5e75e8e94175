#pragma once
/// \file
/// Umbrella header of fdml: everything a consumer needs, and nothing heavy (no CGAL, Boost,
/// MPFR or TBB headers), so that including it costs a few seconds at most.
#include "fdml/cloud/voxel_cloud.hpp"
#include "fdml/cspace/grid.hpp"
#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/pose.hpp"
#include "fdml/geometry/predicates.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "fdml/geometry/types.hpp"
#include "fdml/geometry/workspace.hpp"
#include "fdml/interval/trig_table.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"
#include "fdml/localize/localizer.hpp"
#include "fdml/localize/session.hpp"
#include "fdml/version.hpp"
