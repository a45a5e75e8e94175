// libFuzzer targets for the readers (build with scripts/fuzz). Any fdml::Error is a proper
// rejection; anything else — another exception, a crash, a sanitizer report, a hang — is a finding.
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

#include "fdml/error.hpp"
#include "fdml/geometry/map_interval.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"

namespace {

// An accepted map must be usable: its invariants hold and a ray from its centre is defined.
void use(const fdml::Workspace& w) {
  const fdml::BBox2 b = w.bbox();
  if (!(w.area() > 0) || !(b.xmax >= b.xmin)) __builtin_trap();
  const fdml::RayShooter s(w);
  (void)s.shoot({0.5 * (b.xmin + b.xmax), 0.5 * (b.ymin + b.ymax)}, 0.7);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
#if defined(FDML_FUZZ_POLY)
    use(fdml::parse_poly(text, "fuzz.poly"));
#elif defined(FDML_FUZZ_WKT)
    use(fdml::parse_wkt(text, "fuzz.wkt"));
#elif defined(FDML_FUZZ_YAML)
    // The YAML names its image; a small valid PGM and PNG sit next to it (see scripts/fuzz).
    const std::string dir = std::filesystem::temp_directory_path().string() + "/fdml_fuzz_yaml";
    const fdml::OccupancyGrid g = fdml::parse_occupancy_yaml(text, dir + "/fuzz.yaml");
    if (g.cells.size() != static_cast<std::size_t>(g.width) * g.height) __builtin_trap();
#elif defined(FDML_FUZZ_PGM)
    // Image bytes through the whole occupancy pipeline: decode, threshold as map_server, trace.
    const fdml::Image img = fdml::decode_pgm(text, "fuzz.pgm");
    fdml::OccupancyGrid g;
    g.width = img.width;
    g.height = img.height;
    g.resolution = 0.05;
    g.cells.resize(img.pixels.size());
    for (std::size_t i = 0; i < img.pixels.size(); ++i)
      g.cells[i] = img.pixels[i] > 250 ? fdml::Occupancy::Free
                   : img.pixels[i] < 50 ? fdml::Occupancy::Occupied : fdml::Occupancy::Unknown;
    if (g.cells.size() <= 4096) {
      const fdml::MapInterval m = fdml::occupancy_to_map(g);
      use(m.inner());
      use(m.outer());
      if (m.inner().area() > m.outer().area()) __builtin_trap();
    }
#else
    const fdml::MeasurementSet m = fdml::parse_measurements(text, "fuzz.json");
    if (m.measurements.empty()) __builtin_trap();
    (void)fdml::parse_measurements(fdml::to_json(m), "again.json");  // what we write, we read
#endif
  } catch (const fdml::Error&) {
  }
  return 0;
}
