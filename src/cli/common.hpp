#pragma once
// Shared helpers of the command-line tool (adapters only: no algorithm lives here).
#include <string>
#include <vector>

#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/workspace.hpp"
#include "fdml/io/measurements.hpp"

namespace fdml::cli {

/// A map path, or the name of a bundled scene (lab, lab_lidar, checkpoint, floor-plan, square-room, ...).
std::string resolve_map(const std::string& map);
Workspace load_workspace(const std::string& map);
/// Any map (polygon or occupancy grid) as an interval; `tolerance` offsets walls by ±δ.
MapInterval load_map_cli(const std::string& map, double tolerance, const std::string& seed);

/// Uniform random pose in W (rejection sampling in the bounding box), deterministic per seed.
Pose<double> random_pose(const Workspace& w, std::uint64_t seed);

/// k readings at headings θ + i·step (pure rotations), distances h + uniform noise in [−σ, σ].
MeasurementSet simulate_readings(const Workspace& w, const Pose<double>& truth, int k, double step, double noise,
                                 double tolerance, std::uint64_t noise_seed);

int run_bench(int argc_rest, const std::vector<std::string>& args);

}  // namespace fdml::cli
