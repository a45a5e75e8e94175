// Google Benchmark: building one rigorous heading table (the cost of a motion's first use).
#include <benchmark/benchmark.h>

#include "fdml/interval/trig_table.hpp"

namespace {

void BM_HeadingTable(benchmark::State& state, double dx, double dy, double dtheta) {
  const int n = static_cast<int>(state.range(0));
  for (auto _ : state) benchmark::DoNotOptimize(fdml::make_heading_table(n, dx, dy, dtheta, 1e-3));
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK_CAPTURE(BM_HeadingTable, turn, 0.0, 0.0, 0.5235987755982988)->Arg(128)->Arg(1024)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_HeadingTable, move, 0.25, 0.0, 0.0)->Arg(128)->Arg(1024)->Unit(benchmark::kMicrosecond);

}  // namespace
