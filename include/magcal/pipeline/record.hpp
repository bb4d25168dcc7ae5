// magcal/pipeline/record.hpp - an Outcome as the calibration file's record and as a report's
// input: the one place that decides which figures the JSON and the HTML report show.
#pragma once

#include <Eigen/Core>
#include <array>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <utility>

#include "magcal/io/axis_remap.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/html_report.hpp"
#include "magcal/pipeline/outcome.hpp"

namespace magcal::pipeline {

/// Where the samples came from, as the record names it ("input": {"file", "columns", "axes"}).
struct InputDescription {
  std::string name;  ///< the input as messages name it ("<stdin>" for standard input)
  std::array<std::string, 3> columns{"x", "y", "z"};
  io::AxisRemap axes;  ///< the remap applied before fitting (recorded when not the identity)
  Sensor sensor = Sensor::kMagnetometer;

  InputDescription() = default;
  InputDescription(std::string name_, std::array<std::string, 3> columns_ = {"x", "y", "z"},
                   io::AxisRemap axes_ = {}, Sensor sensor_ = Sensor::kMagnetometer)
      : name(std::move(name_)), columns(std::move(columns_)), axes(axes_), sensor(sensor_) {}
};

/// The calibration file's record of an accepted outcome: calibration, method, the residual and
/// coverage figures, "quality" (geometry, outliers, uncertainty, verdict: quality_json), and
/// "input", "sensor", "model_selection" or "plane".
io::CalibrationRecord make_record(const Outcome& outcome, const InputDescription& input);

/// The keys added to "quality": geometry, outliers (ml), uncertainty (ml), verdict.
nlohmann::json quality_json(const Outcome& outcome);

/// A report's input from a record and the samples it was fitted to (or is shown against):
/// residuals and coverage recomputed with the record's calibration, its "quality" as written.
io::ReportInput report_input(const io::CalibrationRecord& record,
                             std::span<const Eigen::Vector3d> samples, const std::string& name);

}  // namespace magcal::pipeline
