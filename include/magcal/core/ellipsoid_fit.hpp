// magcal/core/ellipsoid_fit.hpp - algebraic fit of a general ellipsoid (hard iron + full soft
// iron).
//
// The quadric  a x^2 + b y^2 + c z^2 + 2f yz + 2g xz + 2h xy + 2p x + 2q y + 2r z + d = 0  is
// linear in v = [a b c f g h p q r d]. With D_i = [x^2, y^2, z^2, 2yz, 2xz, 2xy, 2x, 2y, 2z, 1]
// (normalised units, see normalization.hpp) and the scatter S = sum_i D_i D_i^T (10x10, accumulated
// in one pass: O(1) memory), two solutions are tried in turn:
//  1. Unit-norm algebraic least squares: v = the eigenvector of S with the smallest eigenvalue.
//     Exact on noise-free data; accepted when the quadric it gives is an ellipsoid.
//  2. Otherwise Li & Griffiths (2004), "Least squares ellipsoid specific fitting": minimise v^T S v
//     subject to k J - I^2 = 1 with k = 4, I = a + b + c, J = ab + bc + ca - f^2 - g^2 - h^2. This
//     constraint admits only ellipsoids, so the fit cannot return a hyperboloid; it solves
//     (S11 - S12 S22^-1 S21) v1 = mu C1 v1 for the largest mu.
// The centre is b = -M^-1 [p q r], M the symmetric quadratic part; with G = b^T M b - d > 0 the
// samples satisfy (x - b)^T (M / G) (x - b) = 1, and W is the symmetric square root of M / G,
// scaled to det(W) = 1. Model kind: kFull. Needs at least 10 samples.
#pragma once

#include <cstddef>
#include <span>

#include "magcal/core/calibration.hpp"
#include "magcal/core/robust_scale.hpp"

namespace magcal::core {

enum class EllipsoidSolution {
  kNone,         ///< No solution (see status).
  kUnitNorm,     ///< The unit-norm algebraic least-squares solution was an ellipsoid.
  kLiGriffiths,  ///< The ellipsoid-specific (k = 4) constrained solution was used.
};

template <typename Scalar>
struct EllipsoidFitSummary {
  Calibration<Scalar> calibration;  ///< kFull, det(W) = 1.
  FitStatus status = FitStatus::kTooFewSamples;
  EllipsoidSolution solution = EllipsoidSolution::kNone;
  std::size_t samples = 0;
};

/// Batch algebraic ellipsoid fit over raw samples (input units). Two passes, no allocation.
template <typename Scalar>
EllipsoidFitSummary<Scalar> fit_ellipsoid(std::span<const Vector3<Scalar>> samples);

/// The same fit over only the samples whose |geometric_residual(reference, x)| (robust_scale.hpp)
/// is at most max_residual, input units: one step of a trimmed (robust) start. `samples` in the
/// summary counts those used; fewer than 10: kTooFewSamples.
template <typename Scalar>
EllipsoidFitSummary<Scalar> fit_ellipsoid_trimmed(std::span<const Vector3<Scalar>> samples,
                                                  const Calibration<Scalar>& reference,
                                                  Scalar max_residual);

extern template EllipsoidFitSummary<float> fit_ellipsoid_trimmed(std::span<const Vector3<float>>,
                                                                 const Calibration<float>&, float);
extern template EllipsoidFitSummary<double> fit_ellipsoid_trimmed(std::span<const Vector3<double>>,
                                                                  const Calibration<double>&,
                                                                  double);
extern template EllipsoidFitSummary<float> fit_ellipsoid(std::span<const Vector3<float>>);
extern template EllipsoidFitSummary<double> fit_ellipsoid(std::span<const Vector3<double>>);

}  // namespace magcal::core
