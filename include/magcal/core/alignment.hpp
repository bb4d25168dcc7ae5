// magcal/core/alignment.hpp - the rotation between the magnetometer and accelerometer frames.
//
// For a good calibration, the angle between the calibrated field m and the direction of gravity
// is the same in every orientation: 90 degrees + dip. With u_i = m_i / |m_i| (magnetometer frame)
// and d_i = -f_i / |f_i| (down, from the specific force, accelerometer frame), a rotation R that
// maps the magnetometer frame into the accelerometer frame satisfies (R u_i) . d_i = sin(dip) for
// every sample. fit_alignment() minimises the spread of that angle,
//     sum_i (acos((R u_i) . up_i) - phi)^2      over R in SO(3) and phi = 90 deg + dip,
// (up_i = f_i / |f_i|) by Gauss-Newton on the rotation's tangent space, R <- exp([delta]x) R, with
// the Jacobian row [-((R u_i) x up_i)^T / sin(phi_i), -1]. Angles, not dot products: the variance
// of sin(dip) can be lowered by turning every dip towards 90 degrees, where the sine is flat. The
// constraint cannot see a rotation that changes no dot product, so the data must contain varied
// attitudes (a tumble, not a flat turn). The start is the best of the 24 axis-aligned rotations
// (boards mount chips at multiples of 90 degrees), so any mounting is found. Full 3-D rotation;
// double precision; no allocation.
#pragma once

#include <cstddef>
#include <span>

#include "magcal/core/types.hpp"

namespace magcal::core {

struct AlignmentOptions {
  int max_iterations = 50;        ///< Gauss-Newton iterations at most.
  double step_tolerance = 1e-12;  ///< Stop when |delta| (radians, with the step of phi) is below.
};

/// The result of fit_alignment. Like the calibration fitters' summaries: the estimate first, then
/// status, stop_reason, iterations and samples.
struct AlignmentResult {
  Matrix3<double> r_accel_mag = Matrix3<double>::Identity();  ///< v_accel = R v_mag
  /// The axis-aligned rotation (a signed permutation) the search started from: not the identity
  /// when the board mounts its magnetometer with axes flipped or swapped against the accelerometer.
  Matrix3<double> r_axis_aligned = Matrix3<double>::Identity();
  double dip_deg = 0;               ///< mean inclination of the field below the horizontal
  double dip_std_deg = 0;           ///< its spread over the samples, with R applied
  double dip_std_identity_deg = 0;  ///< the spread with R = I, for comparison
  /// kConverged (step below step_tolerance) or kMaxIterations: r_accel_mag may be used;
  /// kTooFewSamples below 10 samples; kDegenerate for spans of different lengths or a singular
  /// step (too little variety of attitude); kNonFinite for a NaN or infinite sample.
  FitStatus status = FitStatus::kTooFewSamples;
  /// The rule that ended the Gauss-Newton loop: kStepTolerance, kMaxIterations or kSingularSystem;
  /// kNotRun when the fit stopped before it.
  StopReason stop_reason = StopReason::kNotRun;
  int iterations = 0;       ///< Gauss-Newton steps taken
  std::size_t samples = 0;  ///< sample pairs given
};

/// `m_cal` calibrated magnetometer samples and `f_accel` specific force, row for row (same length).
AlignmentResult fit_alignment(std::span<const Vector3<double>> m_cal,
                              std::span<const Vector3<double>> f_accel,
                              const AlignmentOptions& options = {});

}  // namespace magcal::core
