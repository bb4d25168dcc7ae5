// magcal/pipeline/options.hpp - the typed options of the calibration pipeline.
//
// Desktop tier (magcal::pipeline): every front end (the magcal CLI, the HTML report, the
// benchmarks, the examples, later the live calibrator and the Python module) fills these and calls
// pipeline::calibrate(); none re-implements the rules. Names are the CLI's, without its dashes:
// Method::kSphereNewton is `--method sphere-newton`. The thresholds and rules are in
// docs/quality.md.
#pragma once

#include <array>
#include <cstddef>
#include <optional>
#include <span>
#include <string_view>

#include "magcal/core/calibration.hpp"
#include "magcal/core/ml_fit.hpp"

namespace magcal::pipeline {

/// The calibration methods (docs/model.md).
enum class Method {
  kMinMax,        ///< per-axis extremes, (max + min) / 2; offset only; streaming
  kSphereNewton,  ///< the seed's sphere fit as Gauss-Newton; offset only
  kEllipsoidRls,  ///< the seed's recursive least squares, axis-aligned; streaming
  kEllipsoid,     ///< algebraic ellipsoid fit, full soft iron
  kMl,            ///< maximum-likelihood geometric fit (Levenberg-Marquardt), robust, by model
};

/// Every method, in the order a comparison lists them.
inline constexpr std::array<Method, 5> kAllMethods = {
    Method::kMinMax, Method::kSphereNewton, Method::kEllipsoidRls, Method::kEllipsoid, Method::kMl};

/// Stable name: "minmax", "sphere-newton", "ellipsoid-rls", "ellipsoid", "ml".
const char* to_string(Method m);
/// The method of that name, or nullopt.
std::optional<Method> parse_method(std::string_view name);

/// True for the methods that update one sample at a time (StreamingFit).
constexpr bool is_streaming(Method m) {
  return m == Method::kMinMax || m == Method::kEllipsoidRls;
}

/// The model of the ml method: nullopt is `auto` (the smallest model the data support, by the
/// Bayesian information criterion; planar data fall back to kOffset2d).
using ModelChoice = std::optional<core::ModelKind>;
/// "auto", "offset", "diagonal", "full", "offset-2d".
const char* to_string(const ModelChoice& m);
/// The model of that name in *out ("auto": empty); false, *out untouched, for an unknown name.
bool parse_model(std::string_view name, ModelChoice* out);
/// core::RobustLoss from "auto", "none", "huber", "cauchy", or nullopt.
std::optional<core::RobustLoss> parse_robust(std::string_view name);

/// How one method fits.
struct FitOptions {
  Method method = Method::kMl;
  ModelChoice model;                                  ///< ml only; empty = auto
  core::RobustLoss robust = core::RobustLoss::kAuto;  ///< ml only
  /// Rescale W so |m_cal| = F (input units otherwise: det W = 1). With sensor kAccelerometer and
  /// no field strength, |a| = g (9.80665, or 1 when the data are in g).
  std::optional<double> field_strength;
  bool fix_radius = false;         ///< sphere-newton: hold R at field_strength (needs it)
  int max_iterations = 0;          ///< 0 = the method's default (sphere-newton 50, ml 100)
  double tolerance = 0;            ///< step tolerance in normalised units; 0 = default 1e-10
  double forgetting_factor = 1.0;  ///< ellipsoid-rls, in (0, 1]
  /// ml: how many chunks each pass over the samples is split into, each on a thread of its own
  /// (0 = one per hardware thread, as the magcal CLI does; at most core::TaskRunner::kMaxTasks;
  /// passes over fewer than 16,384 samples per chunk use fewer). The chunks' sums are added in
  /// chunk order, so the result depends on this count (in the last bits), never on timing.
  unsigned tasks = 0;
};

/// The largest FitOptions::max_iterations (valid: 0, the default, to this).
inline constexpr int kMaxIterationsLimit = 100000;
/// The largest FitOptions::tolerance (valid: 0, the default, to this; normalised units, the field
/// radius is about 1, so a larger step tolerance would stop at the first step).
inline constexpr double kMaxTolerance = 1.0;

/// The verdict's thresholds (docs/quality.md): a figure is good when at most (or at least) the
/// first value, acceptable when within the second, poor beyond it. The defaults are magcal's.
struct VerdictThresholds {
  double heading_good_deg = 0.5;        ///< predicted RMS heading error, at most
  double heading_acceptable_deg = 2.0;  ///<
  double coverage_good_percent = 50;    ///< share of the sphere of directions, at least
  double coverage_acceptable_percent = 25;
  double angle_coverage_good_percent = 90;  ///< offset-2d: share of the circle, at least
  double angle_coverage_acceptable_percent = 50;
  double residual_good_percent = 2;  ///< residual std as % of F, at most
  double residual_acceptable_percent = 5;
  double rejected_good_percent = 1;  ///< samples rejected as disturbed, % of all, at most
  double rejected_acceptable_percent = 10;
  /// Refused below this many samples, for every method (an ellipsoid has 9 parameters).
  std::size_t min_samples = 10;
  /// Refused when the predicted hard-iron 1-sigma exceeds this share of F (ml).
  double max_hard_iron_sigma_of_field = 0.10;
};

/// Which sensor the samples are from.
enum class Sensor { kMagnetometer, kAccelerometer };

/// Everything pipeline::calibrate() needs besides the samples.
struct CalibrateOptions {
  FitOptions fit;
  Sensor sensor = Sensor::kMagnetometer;
  /// Inclination (degrees, positive down) at which the predicted heading error is stated: the
  /// local value (from the geomagnetic model) when known.
  double dip_deg = 60;
  VerdictThresholds thresholds;
  /// 1-based row of samples[0] in the recording, for the outlier row ranges.
  std::size_t first_row = 1;
  /// The 1-based row of each sample when they are a selection (empty: first_row + index).
  std::span<const std::size_t> rows;
  /// Look for a Remedy of a refusal or a failing verdict criterion (Outcome's refusal.remedy and
  /// verdict.findings): each candidate is a second calibrate() on the same samples, run only for
  /// a refusal or a criterion that is not good.
  bool find_remedies = true;
};

}  // namespace magcal::pipeline
