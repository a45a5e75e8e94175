#include <nlohmann/json.hpp>

#include <cstdio>
#include <fstream>

#include "fdml/error.hpp"
#include "fdml/io/measurements.hpp"

namespace fdml {

std::string result_to_json(const Result& r, const std::optional<Pose<double>>& truth, int indent, bool timings) {
  using nlohmann::json;
  json j;
  j["status"] = to_string(r.status);
  j["mode"] = to_string(r.mode);
  j["resolution"] = r.resolution;
  j["cloud_voxels"] = r.cloud.size();
  j["components"] = r.components;
  j["estimates"] = json::array();
  for (const Estimate& e : r.estimates)
    j["estimates"].push_back({{"x", e.pose.x}, {"y", e.pose.y}, {"theta", e.pose.theta}, {"loss", e.loss},
                              {"voxels", e.voxels}, {"box", e.box}});
  j["timing_ms"] = json::object();
  if (timings)
    j["timing_ms"] = {{"setup", r.timing.setup_ms}, {"classify", r.timing.classify_ms},
                      {"polish", r.timing.polish_ms},
                      {"components", r.timing.components_ms}, {"estimates", r.timing.estimates_ms},
                      {"total", r.timing.total_ms}};
  j["boxes_classified"] = r.boxes_classified;
  j["edge_bounds"] = r.edge_bounds;
  if (!r.message.empty()) j["message"] = r.message;
  if (!r.positions.empty()) j["positions"] = r.positions;
  if (truth) {
    j["truth"] = {truth->x, truth->y, truth->theta};
    // Whether the truth's voxel is in the cloud: the certified guarantee, made checkable.
    if (r.resolution > 0 && !r.estimates.empty()) {
      bool inside = false;
      for (const Estimate& e : r.estimates) {
        double dth = truth->theta - e.box[4];
        while (dth < 0) dth += 2 * M_PI;
        inside = inside || (truth->x >= e.box[0] && truth->x <= e.box[1] && truth->y >= e.box[2] &&
                            truth->y <= e.box[3] && dth <= e.box[5] - e.box[4]);
      }
      j["truth_in_component_box"] = inside;
    }
  }
  return j.dump(indent);
}

std::string cloud_to_text(const VoxelCloud& cloud, const BBox2& box, Status status) {
  std::string out;
  out += "# fdml voxel cloud\n";
  out += std::string("# status ") + to_string(status) + "\n";
  if (status == Status::BudgetExceeded)
    out += "# partial: the budget ran out before refinement ended; these voxels certify nothing\n";
  out += "# resolution " + std::to_string(cloud.n()) + "\n";
  out += "# voxels " + std::to_string(cloud.size()) + "\n";
  out += "# xmin xmax ymin ymax thetamin thetamax\n";
  char buf[256];
  for (std::uint64_t key : cloud.keys()) {
    const VoxelIndex v = VoxelCloud::index_of(key);
    const auto b = voxel_bounds(box, cloud.n(), v.i, v.j, v.k);
    std::snprintf(buf, sizeof buf, "%.17g %.17g %.17g %.17g %.17g %.17g\n", b[0], b[1], b[2], b[3], b[4], b[5]);
    out += buf;
  }
  return out;
}

void write_text_file(const std::string& path, const std::string& text) {
  std::ofstream f(path, std::ios::binary);
  if (!f) throw IoError(path + ": cannot open for writing");
  f << text;
  if (!f) throw IoError(path + ": write error");
}

}  // namespace fdml
