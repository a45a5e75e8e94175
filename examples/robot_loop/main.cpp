// A robot loop: the robot drives, reads one distance per step, and tracks its pose by
// localizing a sliding window of readings. When the readings stop fitting any pose (status
// `inconsistent`, e.g. after it is carried elsewhere), it drops the window and re-localizes.
//   robot_loop MAP.poly
#include <fdml/fdml.hpp>

#include <cstdio>
#include <deque>
#include <numbers>

namespace {

// g1 then g2, both in the robot's frame: q ⊕ g1 ⊕ g2 = q ⊕ then(g1, g2).
fdml::Motion<double> then(const fdml::Motion<double>& g1, const fdml::Motion<double>& g2) {
  const double c = std::cos(g1.dtheta), s = std::sin(g1.dtheta);
  return {g1.dx + c * g2.dx - s * g2.dy, g1.dy + s * g2.dx + c * g2.dy, g1.dtheta + g2.dtheta};
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s MAP.poly\n", argv[0]);
    return 2;
  }
  try {
    const fdml::Workspace map = fdml::load_map(argv[1]);
    const fdml::RayShooter world(map);  // stands in for the real sensor
    const fdml::Localizer localizer(map);
    fdml::LocalizeOptions options;
    options.resolution = 160;
    options.tolerance = 0.005;
    fdml::Rng rng(7);

    fdml::Pose<double> truth{0.5 * (map.bbox().xmin + map.bbox().xmax), 0.5 * (map.bbox().ymin + map.bbox().ymax), 0};
    while (map.locate({truth.x, truth.y}) != fdml::Location::Inside)
      truth = {rng.uniform(map.bbox().xmin, map.bbox().xmax), rng.uniform(map.bbox().ymin, map.bbox().ymax), 0};

    std::deque<fdml::Measurement> window;  // motions relative to the pose at the window's start
    fdml::Motion<double> since_start{0, 0, 0};
    int relocalizations = 0, tracked = 0;
    for (int step = 0; step < 30; ++step) {
      if (step == 15) {  // kidnapped: carried to another place without odometry
        do {
          truth = {rng.uniform(map.bbox().xmin, map.bbox().xmax), rng.uniform(map.bbox().ymin, map.bbox().ymax),
                   rng.uniform(-3, 3)};
        } while (map.locate({truth.x, truth.y}) != fdml::Location::Inside);
        std::printf("step %2d: (robot carried away)\n", step);
      }
      // Read the sensor (here: the map plus bounded noise).
      fdml::Measurement m;
      m.motion = since_start;
      m.distance = world.h(truth.x, truth.y, truth.theta) + rng.uniform(-0.004, 0.004);
      window.push_back(m);
      if (window.size() > 6) {
        // Slide: re-express the remaining motions relative to the second reading's pose.
        const fdml::Motion<double> first = window[1].motion;
        const fdml::Motion<double> inv{-(std::cos(first.dtheta) * first.dx + std::sin(first.dtheta) * first.dy),
                                       -(-std::sin(first.dtheta) * first.dx + std::cos(first.dtheta) * first.dy),
                                       -first.dtheta};
        window.pop_front();
        for (fdml::Measurement& w : window) w.motion = then(inv, w.motion);
        since_start = then(inv, since_start);
      }
      if (window.size() >= 4) {
        const std::vector<fdml::Measurement> readings(window.begin(), window.end());
        const fdml::Result r = localizer.localize(readings, options);
        if (r.status == fdml::Status::Inconsistent) {
          std::printf("step %2d: readings no longer fit the map: re-localizing from the newest reading\n", step);
          ++relocalizations;
          window.erase(window.begin(), window.end() - 1);
          window.back().motion = {0, 0, 0};
          since_start = {0, 0, 0};
        } else if (r.status == fdml::Status::Unique) {
          const fdml::Pose<double> now = fdml::compose(r.estimates[0].pose, since_start);
          std::printf("step %2d: unique   estimate (%.3f, %.3f, %+.3f)  truth (%.3f, %.3f, %+.3f)\n", step, now.x, now.y,
                      now.theta, truth.x, truth.y, truth.theta);
          ++tracked;
        } else {
          std::printf("step %2d: %s with %d hypotheses\n", step, fdml::to_string(r.status), r.components);
        }
      }
      // Turn 45° between readings (informative), and every third step also drive 0.2 m if free.
      fdml::Motion<double> g{0, 0, std::numbers::pi / 4};
      if (step % 3 == 2 && world.h(truth.x, truth.y, truth.theta) > 0.5) g = {0.2, 0, std::numbers::pi / 4};
      truth = fdml::compose(truth, g);
      since_start = then(since_start, g);
    }
    std::printf("tracked %d steps, re-localized %d time(s)\n", tracked, relocalizations);
    return 0;
  } catch (const fdml::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return e.exit_code();
  }
}
