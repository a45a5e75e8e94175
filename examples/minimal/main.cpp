// Minimal fdml consumer: load a map, build readings, localize, print the estimates.
//   minimal MAP.poly [x y theta]
#include <fdml/fdml.hpp>

#include <cstdio>
#include <numbers>
#include <string>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s MAP.poly [x y theta]\n", argv[0]);
    return 2;
  }
  try {
    fdml::Workspace map = fdml::load_map(argv[1]);
    // A pose to simulate readings from; a robot would read its sensor instead.
    const fdml::Pose<double> truth = argc >= 5 ? fdml::Pose<double>{std::stod(argv[2]), std::stod(argv[3]), std::stod(argv[4])}
                                               : fdml::Pose<double>{0.5 * (map.bbox().xmin + map.bbox().xmax),
                                                                     0.5 * (map.bbox().ymin + map.bbox().ymax), 0.3};
    const fdml::RayShooter sensor(map);
    std::vector<fdml::Measurement> readings;
    for (int i = 0; i < 6; ++i) {
      fdml::Measurement m;
      m.motion = {0, 0, i * std::numbers::pi / 4};  // turn in place by 45° between readings
      const fdml::Pose<double> s = fdml::compose(truth, m.motion);
      m.distance = sensor.h(s.x, s.y, s.theta);
      readings.push_back(m);
    }
    fdml::Localizer localizer(std::move(map));
    fdml::LocalizeOptions options;
    options.resolution = 200;
    options.tolerance = 1e-6;
    const fdml::Result r = localizer.localize(readings, options);
    std::printf("status %s, %zu voxels, %d component(s)\n", fdml::to_string(r.status), r.cloud.size(), r.components);
    for (const fdml::Estimate& e : r.estimates)
      std::printf("  x %.4f  y %.4f  theta %+.4f  loss %.2g  (%zu voxels)\n", e.pose.x, e.pose.y, e.pose.theta, e.loss,
                  e.voxels);
    return r.status == fdml::Status::Inconsistent ? 1 : 0;
  } catch (const fdml::Error& e) {
    std::fprintf(stderr, "%s\n", e.what());
    return e.exit_code();
  }
}
