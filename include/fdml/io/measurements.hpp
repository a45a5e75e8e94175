#pragma once
/// \file
/// Measurement and result files (DESIGN §7, §8).
#include <optional>
#include <string>
#include <vector>

#include "fdml/localize/localizer.hpp"

namespace fdml {

/// A measurement file: readings, the default tolerance, and an optional ground truth.
struct MeasurementSet {
  double tolerance = 0;
  std::vector<Measurement> measurements;
  std::optional<Pose<double>> truth;
};

/// Parses `{"tolerance": ε, "measurements": [{"motion": [dx, dy, dθ], "distance": d}, ...]}`.
/// \throws IoError (unreadable, malformed JSON) or InvalidMeasurement naming the file and field.
MeasurementSet parse_measurements(const std::string& text, const std::string& name);
/// Reads and parses a measurement file. \throws IoError, InvalidMeasurement (as above).
MeasurementSet read_measurements(const std::string& path);
/// Writes a measurement file (17 significant digits; what read_measurements reads back).
std::string to_json(const MeasurementSet& set);

/// The `fdml localize --json` object (DESIGN §8). Without `timings`, "timing_ms" is an empty
/// object, so that equal inputs give byte-identical output.
std::string result_to_json(const Result& r, const std::optional<Pose<double>>& truth, int indent = -1,
                           bool timings = true);

/// The cloud file (DESIGN §7): `#` header lines (the first names the status; a
/// `budget_exceeded` cloud says that it is partial and certifies nothing), then
/// `xmin xmax ymin ymax thetamin thetamax` per voxel with 17 significant digits.
std::string cloud_to_text(const VoxelCloud& cloud, const BBox2& box, Status status);
/// Writes `text` to `path`. \throws IoError naming the file if it cannot be written.
void write_text_file(const std::string& path, const std::string& text);

}  // namespace fdml
