// How good a calibration is: the geometry gate before trusting a fit, the rejected samples, the
// uncertainty, and the verdict with its reasons (docs/quality.md has the rules and thresholds).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "magcal/core/coverage.hpp"
#include "magcal/core/geometry.hpp"
#include "methods.hpp"

namespace magcal::cli {

/// The samples' geometry against their noise (core/geometry.hpp). The noise is the smallest
/// residual scale of the fits that succeeded: the run's own (ml: its residual sigma or robust
/// scale), the algebraic ellipsoid's robust residual sigma, and the circle fit's RMS residual.
struct GeometryCheck {
  core::SampleGeometry geometry;
  core::GeometryKind kind = core::GeometryKind::kVolume;
  double noise_sigma = 0;  ///< input units
};

GeometryCheck check_geometry(std::span<const Eigen::Vector3d> samples, const MethodRun& run);

/// Why data of this geometry cannot give a 3-D calibration, with what to do; "" for kVolume.
std::string geometry_refusal(const GeometryCheck& g);

/// Why the fit is too ill-conditioned to trust, or "" (ml only: J^T J singular at the solution,
/// or a predicted hard-iron 1-sigma above 10 % of F).
std::string conditioning_refusal(const MethodRun& run);

/// Rejected samples of a robust fit (|geometric residual| above the run's rejection threshold).
struct Outliers {
  std::vector<bool> rejected;  ///< one per sample; empty when no robust loss was used
  std::size_t count = 0;
  /// 1-based row ranges [first, last] (rows counted from first_row); gaps of accepted rows up to
  /// 0.5 % of the samples (at least 5) are merged.
  std::vector<std::pair<std::size_t, std::size_t>> ranges;
};

/// rows: the 1-based row of each sample (empty: first_row + index).
Outliers find_outliers(std::span<const Eigen::Vector3d> samples, const MethodRun& run,
                       std::size_t first_row = 1, std::span<const std::size_t> rows = {});

struct Verdict {
  std::string rating = "good";  ///< good, acceptable or poor
  std::vector<std::string> reasons;
};

struct Assessment {
  GeometryCheck geometry;
  Outliers outliers;
  std::optional<double> heading_sigma_deg;  ///< ml: predicted RMS heading error at dip_deg
  double dip_deg = 60;
  Verdict verdict;
  bool fell_back_to_2d = false;  ///< auto chose offset-2d because the data are planar
};

struct VerdictInputs {
  double residual_std_percent = 0;  ///< of the accepted samples when some were rejected
  std::optional<double> coverage_percent;
  std::optional<double> angle_coverage_percent;  ///< offset-2d: share of the circle covered
};

/// The verdict from the figures (thresholds in docs/quality.md).
Verdict judge(const Assessment& a, const MethodRun& run, const VerdictInputs& in,
              std::size_t samples);

/// The predicted RMS heading error of an ml fit at the given dip, degrees (nullopt otherwise).
std::optional<double> predicted_heading_sigma_deg(const MethodRun& run, double dip_deg);

/// A fit that passed (or failed) the checks before any figure is trusted.
struct CheckedFit {
  MethodRun run;
  Assessment assess;
  std::string refusal_kind;  ///< "" when accepted; else e.g. "planar", "degenerate"
  std::string refusal;       ///< why, with what to do
  std::string warning;       ///< e.g. the fallback to offset-2d
};

/// Runs the method, then the geometry gate (planar data with ml --model auto fall back to
/// offset-2d), the fit's own status and its conditioning. `display` names the input in messages.
/// `streamed`: the result of a StreamingFit that saw every row (used instead of running the method
/// on `samples`, which may be a selection of them).
CheckedFit fit_checked(std::span<const Eigen::Vector3d> samples, const std::string& method,
                       const FitSettings& settings, bool magnetometer, const std::string& display,
                       const MethodRun* streamed = nullptr);

/// Outliers, predicted heading error at dip_deg (magnetometer only) and the verdict, from the
/// fit's residual std (% of F, all samples) and coverage. Rows count from first_row.
void assess_quality(CheckedFit* fit, std::span<const Eigen::Vector3d> samples,
                    std::size_t first_row, double dip_deg, double residual_std_percent,
                    std::optional<double> coverage_percent, bool magnetometer = true,
                    std::span<const std::size_t> rows = {});

/// The JSON added to "quality": geometry, outliers, uncertainty, verdict.
nlohmann::json quality_json(const Assessment& a, const MethodRun& run);

}  // namespace magcal::cli
