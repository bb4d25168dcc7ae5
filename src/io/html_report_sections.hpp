// Internal to magcal_io: the sections of the HTML report (render_report_html in html_report.cpp
// puts them together). Not installed.
#pragma once

#include <nlohmann/json.hpp>

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "magcal/io/html_report.hpp"

namespace magcal::io::report_detail {

// What the sections share, worked out once from the ReportInput: the calibrated samples, their
// norms and residuals, the x axis of the series plots and the samples thinned for the scatter
// plots.
struct ReportData {
  explicit ReportData(const ReportInput& input) : in(input) {}

  const ReportInput& in;
  std::size_t n = 0;  ///< samples
  double f = 0;       ///< field strength F
  std::string raw_units, cal_units, x_label;
  bool have_rejected = false;  ///< some sample is flagged as rejected
  std::size_t n_rejected = 0;
  std::vector<Eigen::Vector3d> m_cal;
  std::vector<double> norm, residual, xs;  ///< |m_cal|, |m_cal| - F, time or row number
  std::vector<std::size_t> accepted_idx, rejected_idx;  ///< thinned for the scatter plots

  bool rejected(std::size_t i) const { return have_rejected && (*in.rejected)[i]; }
};

// The summary section: the calibration, residuals, rejected samples, coverage and notes.
std::string summary_section_html(const ReportData& d);

// The quality section: verdict, reasons and the other quality fields as a table.
std::string quality_html(const nlohmann::json& q);

// The raw and the calibrated samples sections, projected on the coordinate planes.
std::string projection_sections_html(const ReportData& d);

// The residuals section: the histogram of |m_cal| - F and |m_cal| along the recording.
std::string residuals_section_html(const ReportData& d);

// The coverage section: the sphere of directions' cells on an equal-area map.
std::string coverage_section_html(const ReportData& d);

// The heading section: heading along the recording and, with a reference, the difference.
std::string heading_section_html(const ReportData& d);

}  // namespace magcal::io::report_detail
