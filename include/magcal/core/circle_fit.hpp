// magcal/core/circle_fit.hpp - the 2-D hard-iron estimate of planar data (model offset-2d).
//
// A device that only turns about one axis (a level ground vehicle, a boat) moves its field vector
// on a circle: the seed's planar calibration (3.2.2). Its min/max version assumes the rotation
// plane is the sensor's XY plane and that the samples reach the extremes; this fit assumes
// neither. The rotation plane is the plane of the two largest principal axes of the samples
// (geometry.hpp), through their mean; the samples' coordinates p_i in it are fitted by a circle,
//
//     minimise sum_i (|p_i - c| - R)^2     over the centre c (2-D) and the radius R,
//
// by Gauss-Newton started from the algebraic (Kasa) circle, halving a step that does not lower
// the cost (at most 30 times). The loop stops when the step is at most step_tolerance of the
// radius (stop_reason kStepTolerance), when no halving lowers the cost (kNoDescent: a minimum to
// rounding; both kConverged), after max_iterations (kMaxIterations), or when the normal
// equations are singular (kSingularSystem, status kDegenerate). The result, in input units:
//   centre  = mean + c_1 a_1 + c_2 a_2, the point to subtract (the hard iron within the plane;
//             along the plane's normal a_3 it also holds the vertical field, which data confined to
//             one plane cannot separate from the hard iron);
//   radius  = R, the horizontal field strength seen in the plane;
//   normal  = a_3, the rotation axis (sign: a_1 x a_2).
// `calibration` is the Calibration of model kOffset2d: b = centre, W = I, F = R. It is valid for
// heading only while the device turns in the fitted plane (tilt breaks it).
//
// Status: kTooFewSamples below 4 samples; kDegenerate when the samples do not span the plane
// (collinear) or the normal equations are singular; kNonFinite for a NaN or infinite sample;
// kMaxIterations / kConverged as the other fitters. Two passes per iteration, no heap.
#pragma once

#include <cstddef>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
struct CircleFitOptions {
  int max_iterations = 50;                ///< Gauss-Newton iterations at most.
  Scalar step_tolerance = Scalar(1e-10);  ///< relative to the radius
};

template <typename Scalar>
struct CircleFitSummary {
  /// kOffset2d: b = centre, W = I, F = radius. Filled when status is usable (kConverged or
  /// kMaxIterations); otherwise the default calibration.
  Calibration<Scalar> calibration;
  FitStatus status = FitStatus::kTooFewSamples;
  /// The rule that ended the Gauss-Newton loop (see above); kNotRun when the fit stopped before it.
  StopReason stop_reason = StopReason::kNotRun;
  Vector3<Scalar> centre = Vector3<Scalar>::Zero();   ///< input units
  Vector3<Scalar> normal = Vector3<Scalar>::UnitZ();  ///< unit normal of the plane, a_1 x a_2
  Scalar radius = Scalar(0);                          ///< input units
  Scalar residual_rms = Scalar(0);                    ///< RMS of |p - c| - R, input units
  /// RMS distance of the samples from the plane, input units (the data's thickness).
  Scalar out_of_plane_rms = Scalar(0);
  /// Share of 36 sectors of 10 degrees around the centre that hold a sample, in percent.
  Scalar angle_coverage_percent = Scalar(0);
  int iterations = 0;       ///< Gauss-Newton iterations begun (a singular one included).
  std::size_t samples = 0;  ///< samples given
};

template <typename Scalar>
CircleFitSummary<Scalar> fit_circle(std::span<const Vector3<Scalar>> samples,
                                    const CircleFitOptions<Scalar>& options = {});

extern template CircleFitSummary<float> fit_circle(std::span<const Vector3<float>>,
                                                   const CircleFitOptions<float>&);
extern template CircleFitSummary<double> fit_circle(std::span<const Vector3<double>>,
                                                    const CircleFitOptions<double>&);

}  // namespace magcal::core
