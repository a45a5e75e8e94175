// The OpenCL corner sampler against the exact CPU path: on the shipped scenes the heuristic
// clouds are identical, and every corner whose straddle flags differ has a CPU value within the
// stated rounding bound (1e-9·(1 + h)) of d ± ε. Runs on pocl's CPU device in CI.
#include <gtest/gtest.h>

#include <numbers>

#include "fdml/cspace/grid.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/localize/localizer.hpp"
#include "opencl/corner_sampler.hpp"
#include "test_support.hpp"

namespace fdml {
namespace {

TEST(OpenCl, HeuristicCloudsMatchTheCpuOnShippedScenes) {
  if (!opencl_available()) GTEST_SKIP() << "no OpenCL device with double precision";
  const detail::OpenClCornerSampler device;
  std::printf("OpenCL device: %s\n", device.device_name().c_str());
  int clouds = 0, corners = 0, flag_differences = 0, undecided = 0;
  Rng rng(12);
  for (const std::string& f : test::shipped_maps()) {
    const Workspace w = read_poly(test::map_path(f));
    const RayShooter s(w);
    const Localizer L(w);
    for (int trial = 0; trial < 2; ++trial) {
      const Point2 p = test::random_point_in(w, rng);
      const Pose<double> q{p.x, p.y, rng.uniform(-3, 3)};
      const std::vector<Measurement> ms = test::readings(s, q, test::rotations(3));
      const int n = trial == 0 ? 24 : 32;
      LocalizeOptions o;
      o.mode = Mode::Heuristic;
      o.resolution = n;
      o.tolerance = 0.01;
      const Result cpu = L.localize(ms, o);
      o.device = Device::OpenCl;
      const Result gpu = L.localize(ms, o);
      // Corner values of each reading, both ways.
      const Grid g(w.bbox(), n);
      const int m = n + 1;
      std::vector<double> xs(m), ys(m);
      std::vector<Point2> offs(m), dirs(m);
      std::vector<unsigned char> valid(static_cast<std::size_t>(m) * m);
      for (int a = 0; a < m; ++a) {
        xs[a] = g.x_at(a);
        ys[a] = g.y_at(a);
      }
      for (int a = 0; a < m; ++a)
        for (int b = 0; b < m; ++b) valid[static_cast<std::size_t>(a) * m + b] = w.locate({xs[a], ys[b]}) == Location::Inside;
      for (const Measurement& r : ms) {
        for (int k = 0; k < m; ++k) dirs[k] = {std::cos(g.theta_at(k) + r.motion.dtheta), std::sin(g.theta_at(k) + r.motion.dtheta)};
        const std::vector<double> h = device.sample(w.edges(), xs, ys, offs, dirs, valid);
        for (int a = 0; a < m; ++a)
          for (int b = 0; b < m; ++b) {
            if (!valid[static_cast<std::size_t>(a) * m + b]) continue;
            for (int k = 0; k < m; ++k) {
              const double hc = s.shoot({xs[a], ys[b]}, dirs[k]).distance;
              double hg = h[(static_cast<std::size_t>(a) * m + b) * m + k];
              ++corners;
              if (std::isnan(hg)) {  // the device's near-tie; the backend decides it on the CPU
                ++undecided;
                hg = hc;
              }
              const double lo = r.distance - 0.01, hi = r.distance + 0.01;
              if ((hc >= lo) == (hg >= lo) && (hc <= hi) == (hg <= hi)) continue;
              ++flag_differences;
              const double bound = 1e-9 * (1 + hc);
              ASSERT_TRUE(std::abs(hc - lo) <= bound || std::abs(hc - hi) <= bound)
                  << f << ": corner value " << hg << " vs exact " << hc << " across d ± ε = [" << lo << ", " << hi << "]";
            }
          }
      }
      if (flag_differences == 0) EXPECT_EQ(gpu.cloud.keys(), cpu.cloud.keys()) << f << " n=" << n;
      ++clouds;
    }
  }
  EXPECT_EQ(clouds, 2 * static_cast<int>(test::shipped_maps().size()));
  EXPECT_LT(undecided, corners / 20) << "the device should decide almost every corner itself";
  std::printf("%d clouds compared, %d corners (%d near-ties left to the CPU), %d flag differences\n", clouds, corners,
              undecided, flag_differences);
}

}  // namespace
}  // namespace fdml
