// `fdml bench`: query-time benchmark of the certified localizer (medians over seeded poses).
#include <CLI/CLI.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <numbers>
#include <sstream>

#include "cli/common.hpp"
#include "fdml/cspace/grid.hpp"

namespace fdml::cli {
namespace {

double percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

long peak_rss_kib() {
  std::ifstream f("/proc/self/status");
  std::string line;
  while (std::getline(f, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stol(line.substr(6));
  return -1;
}

}  // namespace

int run_bench(int, const std::vector<std::string>& args) {
  CLI::App app{"fdml bench"};
  std::string map = "lab_lidar", resolutions = "200,256,512,1024", csv;
  int poses = 20, k = 6, dense_n = 0;
  app.add_option("--map", map);
  app.add_option("--resolutions", resolutions);
  app.add_option("--poses", poses);
  app.add_option("--k", k);
  app.add_option("--dense", dense_n, "also time the dense per-voxel classification at this n");
  app.add_option("--csv", csv);
  std::vector<std::string> rev(args.rbegin(), args.rend());
  app.parse(rev);

  Workspace w = load_workspace(map);
  std::vector<MeasurementSet> sets;
  for (int s = 0; s < poses; ++s)
    sets.push_back(simulate_readings(w, random_pose(w, 1000 + s), k, std::numbers::pi / 4, 0, 0, s));
  const std::string name = w.name();
  const std::size_t nedges = w.edges().size();
  Localizer L(std::move(w));
  std::vector<int> ns;
  std::stringstream rs(resolutions);
  for (std::string t; std::getline(rs, t, ',');) ns.push_back(std::stoi(t));
  std::printf("scene %s (%zu edges), k = %d, %d poses\n", name.c_str(), nedges, k, poses);
  std::printf("%6s %10s %10s %10s %10s %12s %8s %10s\n", "n", "median_ms", "p90_ms", "max_ms", "boxes", "voxels",
              "truth%", "rss_MiB");
  std::ofstream out;
  if (!csv.empty()) {
    out.open(csv);
    out << "scene,n,median_ms,p90_ms,max_ms,median_boxes,median_voxels,truth_rate,peak_rss_mib\n";
  }
  for (int n : ns) {
    std::vector<double> t, boxes, voxels;
    int truth_in = 0;
    LocalizeOptions o;
    o.resolution = n;
    L.localize(sets[0].measurements, o);  // warm the per-resolution cache, as a robot would
    for (const MeasurementSet& s : sets) {
      const auto t0 = std::chrono::steady_clock::now();
      const Result r = L.localize(s.measurements, o);
      t.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      boxes.push_back(static_cast<double>(r.boxes_classified));
      voxels.push_back(static_cast<double>(r.cloud.size()));
      const Grid g(L.workspace().bbox(), n);
      truth_in += r.cloud.contains(g.cell_x(s.truth->x), g.cell_y(s.truth->y), g.cell_theta(s.truth->theta));
    }
    const double rss = peak_rss_kib() / 1024.0;
    std::printf("%6d %10.2f %10.2f %10.2f %10.0f %12.0f %7.1f%% %10.1f\n", n, percentile(t, 0.5), percentile(t, 0.9),
                percentile(t, 1.0), percentile(boxes, 0.5), percentile(voxels, 0.5), 100.0 * truth_in / sets.size(), rss);
    if (out)
      out << name << "," << n << "," << percentile(t, 0.5) << "," << percentile(t, 0.9) << "," << percentile(t, 1.0)
          << "," << percentile(boxes, 0.5) << "," << percentile(voxels, 0.5) << "," << 1.0 * truth_in / sets.size()
          << "," << rss << "\n";
  }
  if (dense_n > 0) {
    LocalizeOptions o;
    o.resolution = dense_n;
    const auto t0 = std::chrono::steady_clock::now();
    const VoxelCloud dense = L.classify_dense(sets[0].measurements, o);
    const double td = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    const auto t1 = std::chrono::steady_clock::now();
    const Result r = L.localize(sets[0].measurements, o);
    const double ta = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t1).count();
    std::printf("dense n = %d: %.1f ms (%zu voxels); adaptive %.2f ms (%zu voxels); ratio %.0fx\n", dense_n, td,
                dense.size(), ta, r.cloud.size(), td / ta);
  }
  return 0;
}

}  // namespace fdml::cli
