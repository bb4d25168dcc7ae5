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

/// True when a result with this status carries a calibration the program may trust.
constexpr bool usable(FitStatus s) {
  return s == FitStatus::kConverged || s == FitStatus::kMaxIterations;
}

}  // namespace magcal::core
