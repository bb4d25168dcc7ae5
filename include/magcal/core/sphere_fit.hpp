// magcal/core/sphere_fit.hpp - hard-iron offset by a geometric sphere fit (seed 3.2.3-3.2.4,
// corrected).
//
// Minimises  sum_i r_i^2,  r_i = |x_i - c| - R  over the centre c (the hard-iron offset b) and the
// radius R (the field strength), summed over ALL samples, by Gauss-Newton: the Jacobian row of r_i
// is [-u_i^T, -1] with u_i = (x_i - c) / |x_i - c|, the step is delta = -(J^T J)^-1 J^T r (a 4x4
// solve; the seed prints a scalar division with the wrong sign). With fix_radius, R is held at the
// given value and the step is 3x3. A step that does not lower the cost is halved (at most 30
// times; when no halving lowers it the current point is a minimum to rounding and the fit stops as
// converged, stop_reason kNoDescent). The iteration stops when the NORM of the step is below
// step_tolerance (in normalised units, see normalization.hpp; kStepTolerance) or after
// max_iterations (kMaxIterations); a singular step system ends it as kDegenerate
// (kSingularSystem). Start: the linear (Kasa) sphere fit
// |x|^2 = 2 c.x + (R^2 - |c|^2), which is exact on noise-free data.
//
// Model kind kOffset: W = I and F = R (with fix_radius, F = the given radius).
#pragma once

#include <algorithm>
#include <cstddef>
#include <limits>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
struct SphereFitOptions {
  int max_iterations = 50;  ///< Gauss-Newton iterations at most.
  /// Stop when |delta| < step_tolerance, delta in normalised units (about 1 = the field radius).
  Scalar step_tolerance =
      std::max(Scalar(1e-10), Scalar(100) * std::numeric_limits<Scalar>::epsilon());
  bool fix_radius = false;    ///< Hold R at `radius` instead of estimating it.
  Scalar radius = Scalar(0);  ///< Input units; used only with fix_radius (must be > 0).
};

template <typename Scalar>
struct SphereFitSummary {
  Calibration<Scalar> calibration;  ///< kOffset, W = I, F = R.
  FitStatus status = FitStatus::kTooFewSamples;
  /// The rule that ended the Gauss-Newton loop: kStepTolerance, kNoDescent (both with kConverged),
  /// kMaxIterations, kSingularSystem (kDegenerate); kNotRun when the fit stopped before the loop.
  StopReason stop_reason = StopReason::kNotRun;
  int iterations = 0;  ///< Gauss-Newton steps solved (a singular system is not counted).
  Scalar initial_cost = Scalar(0);  ///< 0.5 sum r_i^2 at the start, input units squared.
  Scalar final_cost = Scalar(0);    ///< 0.5 sum r_i^2 at the result, input units squared.
  std::size_t samples = 0;
};

/// Batch fit over `samples` (raw, input units). Needs at least 5 samples (4 with fix_radius).
/// Allocates nothing.
template <typename Scalar>
SphereFitSummary<Scalar> fit_sphere_newton(std::span<const Vector3<Scalar>> samples,
                                           const SphereFitOptions<Scalar>& options = {});

extern template SphereFitSummary<float> fit_sphere_newton(std::span<const Vector3<float>>,
                                                          const SphereFitOptions<float>&);
extern template SphereFitSummary<double> fit_sphere_newton(std::span<const Vector3<double>>,
                                                           const SphereFitOptions<double>&);

}  // namespace magcal::core
