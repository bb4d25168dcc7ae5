// The parts of `magcal report` that `magcal fit --report` shares.
#pragma once

#include <Eigen/Core>
#include <span>
#include <string>

#include "magcal/io/calibration_json.hpp"
#include "magcal/io/html_report.hpp"

namespace magcal::cli {

/// A report input with what a calibration record and its samples give: method, calibration,
/// residuals over `samples`, units (the record's, for the raw samples; for m_cal too when
/// det(W) = 1), the record's "quality" block as JSON, and the coverage of the calibrated samples.
/// `samples` is borrowed (ReportInput::samples points at it).
io::ReportInput report_input_from_record(const io::CalibrationRecord& record,
                                         std::span<const Eigen::Vector3d> samples,
                                         const std::string& display_name);

}  // namespace magcal::cli
