#include <gtest/gtest.h>

#include "fdml/error.hpp"
#include "fdml/io/measurements.hpp"

namespace fdml {
namespace {

template <class E>
void expect_error(const std::string& json, const std::string& fragment) {
  try {
    parse_measurements(json, "m.json");
    FAIL() << "no error for " << json;
  } catch (const E& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("m.json"), std::string::npos) << msg;
    EXPECT_NE(msg.find(fragment), std::string::npos) << "'" << fragment << "' not in: " << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
}

TEST(Measurements, ParsesTheDesignFormat) {
  const MeasurementSet s = parse_measurements(
      R"({"tolerance": 0.01, "measurements": [{"motion": [0, 0, 0], "distance": 1.5},
          {"motion": [0.1, 0, 0.7853981633974483], "distance": 2.0, "tolerance": 0.05},
          {"motion": [0, 0, 1], "distance": null, "max_range": 4}], "truth": [1, 2, 0.5]})",
      "m.json");
  ASSERT_EQ(s.measurements.size(), 3u);
  EXPECT_EQ(s.tolerance, 0.01);
  EXPECT_EQ(s.measurements[1].motion.dx, 0.1);
  EXPECT_EQ(s.measurements[1].tolerance, 0.05);
  EXPECT_TRUE(std::isnan(s.measurements[0].tolerance));
  EXPECT_TRUE(s.measurements[2].no_return());
  EXPECT_EQ(s.measurements[2].max_range, 4);
  ASSERT_TRUE(s.truth);
  EXPECT_EQ(s.truth->theta, 0.5);
  const MeasurementSet r = parse_measurements(to_json(s), "again.json");
  EXPECT_EQ(r.measurements[1].distance, 2.0);
  EXPECT_TRUE(r.measurements[2].no_return());
}

TEST(Measurements, ZeroDistanceIsAReading) {
  const MeasurementSet s =
      parse_measurements(R"({"tolerance": 0.05, "measurements": [{"motion": [0, 0, 0], "distance": 0}]})", "m.json");
  ASSERT_EQ(s.measurements.size(), 1u);
  EXPECT_EQ(s.measurements[0].distance, 0.0);
  EXPECT_FALSE(s.measurements[0].no_return());
}

TEST(Measurements, BadInputNamesTheField) {
  expect_error<IoError>("{\"measurements\": [\n{\"motion\": [0,0,0], \"distance\": }]}", "m.json:2");
  expect_error<IoError>("", "malformed JSON");
  expect_error<IoError>("\xff\xfe", "malformed JSON");
  expect_error<InvalidMeasurement>("[]", "top level");
  expect_error<InvalidMeasurement>("{}", "missing field 'measurements'");
  expect_error<InvalidMeasurement>(R"({"measurements": []})", "empty");
  expect_error<InvalidMeasurement>(R"({"measurements": {}})", "expected an array");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"distance": 1}]})", "measurements[0]: missing field 'motion'");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0], "distance": 1}]})", "measurements[0].motion");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, "a", 0], "distance": 1}]})", "motion[1]");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0]}]})", "missing field 'distance'");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0], "distance": -1}]})", "must be ≥ 0");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0], "distance": -1e-300}]})", "must be ≥ 0");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0], "distance": "1"}]})", "expected a number");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0], "distance": null}]})", "max_range");
  expect_error<InvalidMeasurement>(R"({"tolerance": -1, "measurements": [{"motion": [0, 0, 0], "distance": 1}]})",
                                   "tolerance");
  expect_error<IoError>(R"({"measurements": [{"motion": [0, 0, 0], "distance": 1e999}]})", "number overflow");
  expect_error<InvalidMeasurement>(R"({"measurements": [{"motion": [0, 0, 0], "distance": 1}], "truth": [1]})", "truth");
}

}  // namespace
}  // namespace fdml
