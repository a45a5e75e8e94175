#include <nlohmann/json.hpp>

#include <cmath>

#include "fdml/error.hpp"
#include "fdml/io/map.hpp"
#include "fdml/io/measurements.hpp"

namespace fdml {
namespace {

using nlohmann::json;

double number(const json& v, const std::string& where) {
  if (!v.is_number()) throw InvalidMeasurement(where + ": expected a number, found " + std::string(v.type_name()));
  const double d = v.get<double>();
  if (!std::isfinite(d)) throw InvalidMeasurement(where + ": non-finite value");
  return d;
}

}  // namespace

MeasurementSet parse_measurements(const std::string& text, const std::string& name) {
  json j;
  try {
    j = json::parse(text);
  } catch (const json::parse_error& e) {
    // nlohmann reports a byte offset; turn it into a line number.
    const std::size_t at = std::min<std::size_t>(e.byte, text.size());
    const long line = 1 + std::count(text.begin(), text.begin() + static_cast<long>(at), '\n');
    std::string what = e.what();
    if (const auto p = what.find("parse error"); p != std::string::npos) what = what.substr(p);
    throw IoError(name + ":" + std::to_string(line) + ": malformed JSON (" + what + ")");
  } catch (const json::exception& e) {
    throw IoError(name + ": malformed JSON (" + e.what() + ")");
  }
  const std::string f = name + ": ";
  if (!j.is_object()) throw InvalidMeasurement(f + "top level must be a JSON object");
  MeasurementSet s;
  if (j.contains("tolerance")) {
    s.tolerance = number(j["tolerance"], f + "tolerance");
    if (s.tolerance < 0) throw InvalidMeasurement(f + "tolerance: must be ≥ 0");
  }
  if (!j.contains("measurements")) throw InvalidMeasurement(f + "missing field 'measurements'");
  const json& ms = j["measurements"];
  if (!ms.is_array()) throw InvalidMeasurement(f + "measurements: expected an array");
  if (ms.empty()) throw InvalidMeasurement(f + "measurements: the list is empty");
  for (std::size_t i = 0; i < ms.size(); ++i) {
    const std::string w = f + "measurements[" + std::to_string(i) + "]";
    const json& m = ms[i];
    if (!m.is_object()) throw InvalidMeasurement(w + ": expected an object");
    Measurement r;
    if (!m.contains("motion")) throw InvalidMeasurement(w + ": missing field 'motion'");
    const json& g = m["motion"];
    if (!g.is_array() || g.size() != 3) throw InvalidMeasurement(w + ".motion: expected [dx, dy, dtheta]");
    r.motion = {number(g[0], w + ".motion[0]"), number(g[1], w + ".motion[1]"), number(g[2], w + ".motion[2]")};
    if (std::abs(r.motion.dx) > kMaxMotionStep || std::abs(r.motion.dy) > kMaxMotionStep)
      throw InvalidMeasurement(w + ".motion: a move above 1e150 (squared distances would overflow)");
    if (std::abs(r.motion.dtheta) > kMaxMotionTurn) throw InvalidMeasurement(w + ".motion: a turn above 1e6 rad");
    if (!m.contains("distance")) throw InvalidMeasurement(w + ": missing field 'distance'");
    if (m.contains("max_range")) {
      r.max_range = number(m["max_range"], w + ".max_range");
      if (r.max_range <= 0) throw InvalidMeasurement(w + ".max_range: must be > 0");
    }
    if (m["distance"].is_null()) {
      if (!std::isfinite(r.max_range))
        throw InvalidMeasurement(w + ".distance: null ('no return') needs a 'max_range'");
    } else {
      r.distance = number(m["distance"], w + ".distance");
      if (r.distance < 0) throw InvalidMeasurement(w + ".distance: must be ≥ 0, found " + m["distance"].dump());
      if (r.distance > 1e150) throw InvalidMeasurement(w + ".distance: above 1e150 (squared distances would overflow)");
    }
    if (m.contains("tolerance")) {
      r.tolerance = number(m["tolerance"], w + ".tolerance");
      if (r.tolerance < 0) throw InvalidMeasurement(w + ".tolerance: must be ≥ 0");
    }
    s.measurements.push_back(r);
  }
  if (j.contains("truth")) {
    const json& t = j["truth"];
    if (!t.is_array() || t.size() != 3) throw InvalidMeasurement(f + "truth: expected [x, y, theta]");
    s.truth = Pose<double>{number(t[0], f + "truth[0]"), number(t[1], f + "truth[1]"), number(t[2], f + "truth[2]")};
  }
  return s;
}

MeasurementSet read_measurements(const std::string& path) { return parse_measurements(read_text_file(path), path); }

std::string to_json(const MeasurementSet& s) {
  json j;
  j["tolerance"] = s.tolerance;
  j["measurements"] = json::array();
  for (const Measurement& m : s.measurements) {
    json o;
    o["motion"] = {m.motion.dx, m.motion.dy, m.motion.dtheta};
    o["distance"] = m.no_return() ? json(nullptr) : json(m.distance);
    if (!std::isnan(m.tolerance)) o["tolerance"] = m.tolerance;
    if (std::isfinite(m.max_range)) o["max_range"] = m.max_range;
    j["measurements"].push_back(o);
  }
  if (s.truth) j["truth"] = {s.truth->x, s.truth->y, s.truth->theta};
  return j.dump(2) + "\n";
}

}  // namespace fdml
