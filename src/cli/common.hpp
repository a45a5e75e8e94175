#pragma once
// Shared helpers of the command-line tool (adapters only: no algorithm lives here).
#include <string>
#include <vector>

#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/workspace.hpp"
#include "fdml/io/measurements.hpp"

namespace CLI {
class App;
class ParseError;
}  // namespace CLI

namespace fdml::cli {

/// Help and version go to stdout as CLI11 prints them; a usage error becomes one line on stderr,
/// like every other error of the tool. Returns the exit code.
int exit_after_parse(const CLI::App& app, const CLI::ParseError& e);

/// A map path, or the name of a bundled scene (lab, lab_lidar, checkpoint, floor-plan, square-room, ...).
/// Where the bundled maps live: $FDML_DATA_DIR, else share/fdml beside the executable's bin/.
std::string data_dir();
std::string resolve_map(const std::string& map);
Workspace load_workspace(const std::string& map);
/// Any map (polygon or occupancy grid) as an interval; `tolerance` offsets walls by ±δ.
/// What an occupancy grid's unknown pixels and thin walls hold, and the sensor's clearance
/// (--unknown, --thin-walls, --clearance).
struct GridReading {
  std::string unknown = "may-be-free", thin_walls = "may-have-gaps";
  double clearance = 0;
};
MapInterval load_map_cli(const std::string& map, double tolerance, const std::string& seed, const GridReading& grid = {});

/// Uniform random pose in W (rejection sampling in the bounding box), deterministic per seed;
/// with `map`, only where it lets the robot stand (MapInterval::may_stand_at).
Pose<double> random_pose(const Workspace& w, std::uint64_t seed, const MapInterval* map = nullptr);

/// One reading after each motion (relative to `truth`, DESIGN §1), distances h + uniform noise in
/// [−σ, σ] clamped at 0. A move whose straight path from the pose meets a wall is an error.
MeasurementSet simulate_readings(const Workspace& w, const Pose<double>& truth, const std::vector<Motion<double>>& motions,
                                 double noise, double tolerance, std::uint64_t noise_seed);
/// k readings at headings θ + i·step (pure rotations).
MeasurementSet simulate_readings(const Workspace& w, const Pose<double>& truth, int k, double step, double noise,
                                 double tolerance, std::uint64_t noise_seed);

int run_bench(int argc_rest, const std::vector<std::string>& args);

}  // namespace fdml::cli
