// libFuzzer targets for the readers (build with scripts/fuzz). Any fdml::Error is a proper
// rejection; anything else — another exception, a crash, a sanitizer report, a hang — is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fdml/error.hpp"
#include "fdml/geometry/ray_shooter.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
#if defined(FDML_FUZZ_POLY) || defined(FDML_FUZZ_WKT)
#ifdef FDML_FUZZ_POLY
    const fdml::Workspace w = fdml::parse_poly(text, "fuzz.poly");
#else
    const fdml::Workspace w = fdml::parse_wkt(text, "fuzz.wkt");
#endif
    // An accepted map must be usable: its invariants hold and a ray from its centre is defined.
    const fdml::BBox2 b = w.bbox();
    if (!(w.area() > 0) || !(b.xmax >= b.xmin)) __builtin_trap();
    const fdml::RayShooter s(w);
    (void)s.shoot({0.5 * (b.xmin + b.xmax), 0.5 * (b.ymin + b.ymax)}, 0.7);
#else
    const fdml::MeasurementSet m = fdml::parse_measurements(text, "fuzz.json");
    if (m.measurements.empty()) __builtin_trap();
    (void)fdml::parse_measurements(fdml::to_json(m), "again.json");  // what we write, we read
#endif
  } catch (const fdml::Error&) {
  }
  return 0;
}
