// Google Benchmark: ray-shooting throughput (random interior origins and headings).
#include <benchmark/benchmark.h>

#include <numbers>

#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/geometry/scene_generator.hpp"
#include "fdml/io/map.hpp"

namespace {

void BM_Shoot(benchmark::State& state, const char* file) {
  const fdml::Workspace w = fdml::read_poly(std::string(FDML_DATA_DIR) + "/maps/" + file);
  const fdml::RayShooter s(w);
  fdml::Rng rng(1);
  std::vector<fdml::Point2> origins;
  std::vector<double> headings;
  while (origins.size() < 4096) {
    const fdml::Point2 p{rng.uniform(w.bbox().xmin, w.bbox().xmax), rng.uniform(w.bbox().ymin, w.bbox().ymax)};
    if (w.locate(p) != fdml::Location::Inside) continue;
    origins.push_back(p);
    headings.push_back(rng.uniform(-std::numbers::pi, std::numbers::pi));
  }
  std::size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(s.shoot(origins[i], headings[i]));
    i = (i + 1) & 4095;
  }
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_CAPTURE(BM_Shoot, lab_lidar, "lab_lidar.poly");
BENCHMARK_CAPTURE(BM_Shoot, checkpoint, "checkpoint.poly");
BENCHMARK_CAPTURE(BM_Shoot, square_room, "square_room_2m.poly");

}  // namespace

BENCHMARK_MAIN();
