// magcal/core/crb.hpp - the Cramer-Rao lower bound of the ML calibration: hard iron and heading.
//
// The measurement model is the one ml_fit.hpp estimates (docs/model.md, section 11):
//
//     x_i = b + W^-1 (F d_i) + n_i,    n_i ~ N(0, sigma^2 I)  (isotropic, per axis, input units)
//
// with d_i the unknown unit direction of the field in the body frame of sample i (a nuisance
// parameter, two degrees of freedom per sample). The parameters are those of ml_fit: theta = [b,
// w] with W_u = W / F symmetric and |W_u (x - b)| = 1 on the ellipsoid; w is (k) for kOffset
// (W_u = k I), (w00 w11 w22) for kDiagonal and (w00 w11 w22 w12 w02 w01) for kFull (one definition
// for both: src/core/ml_parametrization.hpp). Eliminating each sample's direction from its Fisher
// information (a Schur complement: only the part of the parameters' effect normal to the ellipsoid
// is seen) leaves
//
//     I(theta) = sum_i grad_theta g_i grad_theta g_i^T / (sigma^2 |grad_x g_i|^2),
//     g(x, theta) = |W_u (x - b)| - 1,   grad_x g = W_u u,   u = W_u (x - b) / |W_u (x - b)|
//
// evaluated at the truth, and the bound cov(theta_hat) >= I^-1 for any unbiased estimator. The
// hard-iron block of I^-1 is the bound on cov(b_hat). The heading bound propagates I^-1 through
// the level-frame heading psi = atan2(-Y_h, X_h) of the calibrated field at level orientations of
// heading psi_k = 360 k / K, k = 0 .. K-1, in a field of the given dip:
//
//     delta psi_k = c_k^T delta theta,   bound_rms = sqrt(mean_k c_k^T I^-1 c_k)   (radians -> deg)
//
// c_k is derived in docs/model.md, section 11. The bound assumes the accelerometer's tilt is exact
// and the truth lies in the model (entries of W outside the model are treated as known).
//
// Firmware tier: fixed-size Eigen (9 x 9 at most), no heap, no exceptions. The information is
// accumulated in double, for float inputs too. FisherAccumulator is a streaming estimator
// (reset / update / result); cramer_rao_bound() runs it over a span of directions.
#pragma once

#include <cstddef>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

/// Number of estimated parameters of the ML model in the W_u parametrisation: b (3) + w; 0 for a
/// model that is not a 3-D ellipsoid (kOffset2d), which the bound does not cover.
constexpr int ml_parameter_count(ModelKind m) {
  return m == ModelKind::kOffset     ? 4
         : m == ModelKind::kDiagonal ? 6
         : m == ModelKind::kFull     ? 9
                                     : 0;
}

template <typename Scalar>
struct CramerRaoBound {
  /// kConverged: bound computed; kTooFewSamples: fewer directions than parameters; kDegenerate:
  /// the information matrix is singular (the directions cannot fix the model, e.g. one plane),
  /// or the model is not a 3-D ellipsoid (kOffset2d);
  /// kNonFinite: an input is not finite or sigma <= 0.
  FitStatus status = FitStatus::kTooFewSamples;
  ModelKind model = ModelKind::kFull;
  int parameters = 0;  ///< ml_parameter_count(model); the leading block of `covariance` is used
  std::size_t samples = 0;
  /// I^-1 over theta = [b (input units), w (1 / input units)]; rows and columns from `parameters`
  /// on are zero.
  Eigen::Matrix<Scalar, 9, 9> covariance = Eigen::Matrix<Scalar, 9, 9>::Zero();
  Matrix3<Scalar> hard_iron_covariance = Matrix3<Scalar>::Zero();  ///< input units squared
  Scalar hard_iron_rms = Scalar(0);  ///< sqrt(trace(hard_iron_covariance)), input units
};

/// Accumulates the Fisher information of the ML model at the truth, one true field direction at a
/// time. `truth`: b, W (symmetric positive definite), F; sigma_raw: the noise standard deviation
/// per axis of the raw samples, input units (> 0).
template <typename Scalar>
class FisherAccumulator {
 public:
  FisherAccumulator(const Calibration<Scalar>& truth, ModelKind model, Scalar sigma_raw);
  void reset();
  /// One sample whose true calibrated field direction is d_body (any non-zero vector; only its
  /// direction counts: the true raw sample is b + W^-1 F d / |d|). A zero or non-finite d counts
  /// as non-finite.
  void update(const Vector3<Scalar>& d_body);
  /// The same for a noise-free raw sample x on the truth's ellipsoid (d = W (x - b) / F).
  void update_raw(const Vector3<Scalar>& x_raw);
  CramerRaoBound<Scalar> result() const;

 private:
  void add(const Eigen::Vector3d& d_unit);
  void add_direction(const Eigen::Vector3d& d);  // any length; zero or non-finite: non_finite_
  Eigen::Matrix3d w_;                            // W / det(W)^(1/3), dimensionless
  Eigen::Matrix3d w_raw_;                        // the truth's W, for update_raw
  Eigen::Vector3d b_;                            // b, input units
  double field_ = 1;                             // F with det(W) = 1, input units
  double sigma_ = 1;  // sigma / F (the information is accumulated in units of F)
  ModelKind model_;
  Eigen::Matrix<double, 9, 9> info_ = Eigen::Matrix<double, 9, 9>::Zero();
  std::size_t n_ = 0;
  bool non_finite_ = false;
};

/// The bound for the directions d_body[i] (true calibrated field directions in the body frame).
template <typename Scalar>
CramerRaoBound<Scalar> cramer_rao_bound(const Calibration<Scalar>& truth,
                                        std::span<const Vector3<Scalar>> d_body, Scalar sigma_raw,
                                        ModelKind model = ModelKind::kFull);

/// The derivative c (radians per unit of theta) of the level heading psi = atan2(-Y_h, X_h) of
/// W_u (x - b) at a level orientation of heading `heading_deg` in a field of dip `dip_deg`, with
/// respect to theta of the given model, at the truth: delta psi = c^T delta theta.
template <typename Scalar>
Eigen::Matrix<Scalar, 9, 1> heading_gradient(const Calibration<Scalar>& truth, ModelKind model,
                                             Scalar heading_deg, Scalar dip_deg);

/// RMS over K = `headings` level orientations (headings 360 k / K deg) of the heading standard
/// deviation the bound allows, in degrees: sqrt(mean_k c_k^T I^-1 c_k) * 180 / pi. Requires a
/// usable bound (status kConverged), headings >= 1 and |dip_deg| < 90.
template <typename Scalar>
Scalar heading_rms_bound_deg(const CramerRaoBound<Scalar>& bound, const Calibration<Scalar>& truth,
                             Scalar dip_deg, int headings = 360);

extern template class FisherAccumulator<float>;
extern template class FisherAccumulator<double>;
extern template CramerRaoBound<float> cramer_rao_bound(const Calibration<float>&,
                                                       std::span<const Vector3<float>>, float,
                                                       ModelKind);
extern template CramerRaoBound<double> cramer_rao_bound(const Calibration<double>&,
                                                        std::span<const Vector3<double>>, double,
                                                        ModelKind);
extern template Eigen::Matrix<float, 9, 1> heading_gradient(const Calibration<float>&, ModelKind,
                                                            float, float);
extern template Eigen::Matrix<double, 9, 1> heading_gradient(const Calibration<double>&, ModelKind,
                                                             double, double);
extern template float heading_rms_bound_deg(const CramerRaoBound<float>&, const Calibration<float>&,
                                            float, int);
extern template double heading_rms_bound_deg(const CramerRaoBound<double>&,
                                             const Calibration<double>&, double, int);

}  // namespace magcal::core
