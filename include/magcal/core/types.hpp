// magcal/core/types.hpp - fixed-size Eigen aliases and the status every core routine returns.
//
// Firmware tier: no heap, no exceptions, no I/O. Everything in include/magcal/core/ compiles with
// -fno-exceptions -fno-rtti and never allocates in a streaming update (checked in CI).
#pragma once

#include <Eigen/Core>

namespace magcal::core {

template <typename Scalar>
using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
template <typename Scalar>
using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

/// Outcome of a fit. Every value documents the rule that produced it; only kConverged and
/// kMaxIterations come with a calibration that may be used.
enum class FitStatus {
  kConverged,      ///< Stopping rule met: step norm (relative) or cost change below tolerance.
  kMaxIterations,  ///< Iteration limit reached before the stopping rule; result is the best seen.
  kTooFewSamples,  ///< Fewer samples than the model has parameters (plus one).
  kDegenerate,  ///< Normal equations singular or too badly conditioned: data cannot fix the model.
  kNotAnEllipsoid,  ///< The fitted quadric is not an ellipsoid (seed RLS: c2 <= 0, c4 <= 0 or G <=
                    ///< 0).
  kNonFinite,       ///< A sample or an intermediate value is NaN or infinite.
};

/// Stable lower-case name used in JSON (`quality.status`) and in messages.
constexpr const char* to_string(FitStatus s) {
  switch (s) {
    case FitStatus::kConverged:
      return "converged";
    case FitStatus::kMaxIterations:
      return "max_iterations";
    case FitStatus::kTooFewSamples:
      return "too_few_samples";
    case FitStatus::kDegenerate:
      return "degenerate";
    case FitStatus::kNotAnEllipsoid:
      return "not_an_ellipsoid";
    case FitStatus::kNonFinite:
      return "non_finite";
  }
  return "unknown";
}

/// The rule that ended an iterative fit (sphere_fit, ml_fit, circle_fit, alignment): `status` says
/// whether the result may be used, `stop_reason` which test of the loop stopped it. Each value
/// names one test, as written in the loops of src/core; a fit that refuses its result after the
/// loop (e.g. kNonFinite, kNotAnEllipsoid) keeps the reason that ended the loop.
enum class StopReason {
  kNotRun,  ///< No iteration ran: the fit stopped before its loop (too few samples, a start that
            ///< is not usable, a singular start), or the summary is default-constructed.
  kStepTolerance,  ///< The step was shorter than step_tolerance (each fit's own scale).
  kCostTolerance,  ///< ml_fit: an accepted step lowered the cost by less than cost_tolerance of it.
  /// ml_fit: the decrease the Gauss-Newton step predicts (the Newton decrement g^T (J^T J)^-1 g /
  /// 2) is below cost_tolerance of the cost; stopped without the pass that would only confirm it.
  kPredictedDecrease,
  /// ml_fit: the Gauss-Newton step still to take is shorter than standard_error_tolerance
  /// standard errors of the estimate.
  kStandardErrorTolerance,
  kZeroCost,  ///< ml_fit: the cost is zero to rounding (noise-free data); nothing left to reduce.
  /// No step lowers the cost: sphere_fit and circle_fit after 30 halvings of the step, ml_fit when
  /// the damping lambda passed 1e16 after rejected steps. The point is a minimum to rounding.
  kNoDescent,
  kMaxIterations,  ///< max_iterations steps were taken without any other rule being met.
  /// The normal equations of a step were singular or too badly conditioned (sphere_fit,
  /// circle_fit, alignment: status kDegenerate), or in ml_fit the damped system stayed singular
  /// up to lambda = 1e16 (status kDegenerate).
  kSingularSystem,
};

/// Stable lower-case snake_case name used in JSON (`quality.stop_reason`) and in messages.
constexpr const char* to_string(StopReason r) {
  switch (r) {
    case StopReason::kNotRun:
      return "not_run";
    case StopReason::kStepTolerance:
      return "step_tolerance";
    case StopReason::kCostTolerance:
      return "cost_tolerance";
    case StopReason::kPredictedDecrease:
      return "predicted_decrease";
    case StopReason::kStandardErrorTolerance:
      return "standard_error_tolerance";
    case StopReason::kZeroCost:
      return "zero_cost";
    case StopReason::kNoDescent:
      return "no_descent";
    case StopReason::kMaxIterations:
      return "max_iterations";
    case StopReason::kSingularSystem:
      return "singular_system";
  }
  return "unknown";
}

/// Number of StopReason values (they run from 0 to kStopReasonCount - 1).
inline constexpr int kStopReasonCount = static_cast<int>(StopReason::kSingularSystem) + 1;

/// True when a result with this status carries a calibration the program may trust.
constexpr bool usable(FitStatus s) {
  return s == FitStatus::kConverged || s == FitStatus::kMaxIterations;
}

}  // namespace magcal::core
