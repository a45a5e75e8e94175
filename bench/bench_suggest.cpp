// Google Benchmark: suggest_next over the default candidates, on the ambiguous answers that the
// active loop meets (two and three readings of random poses, n = 128). One iteration asks every
// stored answer once; items are suggestions.
#include <benchmark/benchmark.h>
#include <sys/resource.h>

#include <numbers>

#include "fdml/geometry/scene_generator.hpp"
#include "fdml/io/map.hpp"
#include "fdml/localize/localizer.hpp"

namespace {

double process_cpu_ms() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return 1e3 * static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) + 1e-3 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

struct Case {
  fdml::Result result;
  std::vector<fdml::Measurement> measured;
};

void BM_Suggest(benchmark::State& state, const char* file) {
  const fdml::Localizer L(fdml::read_poly(std::string(FDML_DATA_DIR) + "/maps/" + file));
  const fdml::Workspace& w = L.workspace();
  const std::vector<fdml::Motion<double>> candidates = fdml::default_candidates();
  fdml::LocalizeOptions o;
  o.resolution = 128;
  fdml::Rng rng(5);
  std::vector<Case> cases;
  for (int trial = 0; trial < 24; ++trial) {
    fdml::Point2 p;
    do p = {rng.uniform(w.bbox().xmin, w.bbox().xmax), rng.uniform(w.bbox().ymin, w.bbox().ymax)};
    while (w.locate(p) != fdml::Location::Inside);
    const fdml::Pose<double> truth{p.x, p.y, rng.uniform(-std::numbers::pi, std::numbers::pi)};
    std::vector<fdml::Measurement> rs;
    for (int k = 0; k < 2 + trial % 2; ++k) {
      fdml::Measurement m;
      m.motion = {0, 0, fdml::wrap_angle(k * std::numbers::pi / 4)};
      m.distance = L.predicted_reading(truth, m.motion);
      rs.push_back(m);
    }
    fdml::Result r = L.localize(rs, o);
    if (r.status == fdml::Status::Ambiguous) cases.push_back({std::move(r), rs});
  }
  auto ask = [&](const Case& c) {
    fdml::SuggestOptions so;
    so.measured = c.measured;
    return L.suggest_next(c.result, candidates, so);
  };
  ask(cases.front());  // the first suggestion on a map builds its candidates' heading tables
  const double cpu0 = process_cpu_ms();
  for (auto _ : state)
    for (const Case& c : cases) benchmark::DoNotOptimize(ask(c));
  const double suggestions = static_cast<double>(state.iterations()) * static_cast<double>(cases.size());
  state.SetItemsProcessed(static_cast<std::int64_t>(suggestions));
  state.counters["suggestions"] = static_cast<double>(cases.size());
  // CPU time of all threads: steadier than wall time on a shared machine.
  state.counters["cpu_ms_per_suggestion"] = (process_cpu_ms() - cpu0) / suggestions;
}

BENCHMARK_CAPTURE(BM_Suggest, lab_lidar, "lab_lidar.poly")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Suggest, checkpoint, "checkpoint.poly")->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
