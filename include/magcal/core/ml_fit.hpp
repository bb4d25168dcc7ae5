// magcal/core/ml_fit.hpp - maximum-likelihood (geometric) calibration by Levenberg-Marquardt.
//
// Minimises  sum_i r_i^2,  r_i = |W (x_i - b)| - F  over the hard-iron offset b and the symmetric
// soft iron W (model kOffset: W = s I; kDiagonal; kFull: 6 entries), with the scale fixed. For
// isotropic Gaussian noise on |m_cal| this is the maximum-likelihood estimate; unlike the algebraic
// fits it is not biased by noise or by partial coverage to first order.
//
// The scale is fixed by det(W) = 1 (the pair (W, F) is otherwise only defined up to a common
// factor, and the cost is not invariant under it: the gauge must be the documented one). Internally
// the samples are normalised (normalization.hpp) and the unknowns are b and an unnormalised
// symmetric W_u, mapped to W = s W_u, F = s with s = det(W_u)^(-1/3): every parameter vector is
// then a valid det(W) = 1 calibration and none is redundant. With v = x - b, y = W_u v, u = y / |y|
// and r = s (|y| - 1), the analytic Jacobian is
//     dr/db = -s (W_u u)^T,
//     dr/dw = s d|y|/dw + (|y| - 1) ds/dw,   d|y|/dW_jj = u_j v_j,  d|y|/dW_jk = u_j v_k + u_k v_j,
//     ds/dw = -(s / 3) tr(W_u^-1 dW_u/dw)     (for W_u = k I: d|y|/dk = u . v).
// Each iteration is one pass over the samples accumulating J^T J (at most 9x9), J^T r and the cost:
// O(N) time, O(1) memory; no N x 9 Jacobian is ever stored. The damped step solves
// (J^T J + lambda diag(J^T J)) delta = -J^T r; lambda is divided by 10 after an accepted step and
// multiplied by 10 after a rejected one.
//
// Stopping rules (Status): kConverged when |delta| <= step_tolerance (|theta| + step_tolerance), or
// the relative cost decrease of an accepted step is below cost_tolerance, or the cost is zero to
// rounding; kMaxIterations after max_iterations passes; kDegenerate when J^T J is singular at the
// start (the data cannot fix the model); kNotAnEllipsoid when the solution's W is indefinite.
#pragma once

#include <cstddef>
#include <limits>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
struct MlFitOptions {
  ModelKind model = ModelKind::kFull;
  int max_iterations = 100;  ///< Passes over the data (each is one LM iteration).
  Scalar step_tolerance = Scalar(100) * std::numeric_limits<Scalar>::epsilon();
  Scalar cost_tolerance = Scalar(10) * std::numeric_limits<Scalar>::epsilon();
  Scalar initial_lambda = Scalar(1e-4);
};

template <typename Scalar>
struct MlFitSummary {
  Calibration<Scalar> calibration;  ///< det(W) = 1, model as requested.
  FitStatus status = FitStatus::kTooFewSamples;
  int iterations = 0;
  Scalar initial_cost = Scalar(0);  ///< 0.5 sum r_i^2 at the start, input units squared
  Scalar final_cost = Scalar(0);    ///< 0.5 sum r_i^2 at the result, input units squared
  std::size_t samples = 0;
};

/// Levenberg-Marquardt from `initial` (any model; it is projected onto options.model).
template <typename Scalar>
MlFitSummary<Scalar> refine_ml(std::span<const Vector3<Scalar>> samples,
                               const Calibration<Scalar>& initial,
                               const MlFitOptions<Scalar>& options = {});

/// The `ml` method: start from the algebraic ellipsoid fit (or, when it fails or the model is
/// kOffset, from the Gauss-Newton sphere fit) and refine by refine_ml.
template <typename Scalar>
MlFitSummary<Scalar> fit_ml(std::span<const Vector3<Scalar>> samples,
                            const MlFitOptions<Scalar>& options = {});

extern template MlFitSummary<float> refine_ml(std::span<const Vector3<float>>,
                                              const Calibration<float>&,
                                              const MlFitOptions<float>&);
extern template MlFitSummary<double> refine_ml(std::span<const Vector3<double>>,
                                               const Calibration<double>&,
                                               const MlFitOptions<double>&);
extern template MlFitSummary<float> fit_ml(std::span<const Vector3<float>>,
                                           const MlFitOptions<float>&);
extern template MlFitSummary<double> fit_ml(std::span<const Vector3<double>>,
                                            const MlFitOptions<double>&);

}  // namespace magcal::core
