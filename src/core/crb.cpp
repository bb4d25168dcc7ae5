// The Cramer-Rao bound of the ML calibration (include/magcal/core/crb.hpp; derivation in
// docs/model.md, section 11).
#include "magcal/core/crb.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "ml_parametrization.hpp"

namespace magcal::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

using detail::Vector9d;
using Matrix9d = Eigen::Matrix<double, 9, 9>;

}  // namespace

template <typename Scalar>
FisherAccumulator<Scalar>::FisherAccumulator(const Calibration<Scalar>& truth, ModelKind model,
                                             Scalar sigma_raw)
    : model_(model) {
  const Eigen::Matrix3d w = truth.soft_iron.template cast<double>();
  const double det = w.determinant();
  const double f = static_cast<double>(truth.field_strength);
  const double s = static_cast<double>(sigma_raw);
  w_raw_ = w;
  b_ = truth.hard_iron.template cast<double>();
  if (!(det > 0) || !std::isfinite(det) || !(f > 0) || !std::isfinite(f) || !(s > 0) ||
      !std::isfinite(s) || !b_.allFinite()) {
    non_finite_ = true;
    w_.setIdentity();
    return;
  }
  const double cbrt_det = std::cbrt(det);
  w_ = w / cbrt_det;
  field_ = f / cbrt_det;  // the det(W) = 1 gauge: F in input units
  sigma_ = s / field_;
}

template <typename Scalar>
void FisherAccumulator<Scalar>::reset() {
  info_.setZero();
  n_ = 0;
}

template <typename Scalar>
void FisherAccumulator<Scalar>::add(const Eigen::Vector3d& d) {
  // In units of F: x - b = W^-1 d, W_u = W, u = d, grad_x g = W d; grad_theta g is the gradient
  // of u^T W_u (x - b) with u = d held (ml_parametrization.hpp).
  const Eigen::Vector3d v = w_.llt().solve(d);
  const Eigen::Vector3d grad_x = w_ * d;
  const Vector9d grad = detail::linear_form_gradient(model_, w_, d, v);
  const double weight = 1.0 / (sigma_ * sigma_ * grad_x.squaredNorm());
  info_.noalias() += weight * grad * grad.transpose();
  ++n_;
}

template <typename Scalar>
void FisherAccumulator<Scalar>::update(const Vector3<Scalar>& d_body) {
  add_direction(d_body.template cast<double>());
}

template <typename Scalar>
void FisherAccumulator<Scalar>::update_raw(const Vector3<Scalar>& x_raw) {
  add_direction(w_raw_ * (x_raw.template cast<double>() - b_));
}

template <typename Scalar>
void FisherAccumulator<Scalar>::add_direction(const Eigen::Vector3d& d) {
  const double n = d.norm();
  if (!(n > 0) || !std::isfinite(n)) {
    non_finite_ = true;
    return;
  }
  add(d / n);
}

template <typename Scalar>
CramerRaoBound<Scalar> FisherAccumulator<Scalar>::result() const {
  CramerRaoBound<Scalar> r;
  r.model = model_;
  r.parameters = ml_parameter_count(model_);
  r.samples = n_;
  if (non_finite_ || !info_.allFinite()) {
    r.status = FitStatus::kNonFinite;
    return r;
  }
  const int p = r.parameters;
  if (p == 0) {
    r.status = FitStatus::kDegenerate;
    return r;
  }
  if (n_ < static_cast<std::size_t>(p)) {
    r.status = FitStatus::kTooFewSamples;
    return r;
  }
  // Jacobi scaling, then an eigen-decomposition: a relative eigenvalue below 1e-12 means some
  // combination of parameters is not seen by the data (planar motion, too few directions).
  // Slots from p on are set to the identity so that the fixed 9 x 9 solve leaves them apart.
  Matrix9d a = info_;
  Vector9d scale = Vector9d::Ones();
  for (int k = 0; k < 9; ++k) {
    if (k >= p) {
      a.row(k).setZero();
      a.col(k).setZero();
      a(k, k) = 1.0;
    } else {
      if (!(a(k, k) > 0)) {
        r.status = FitStatus::kDegenerate;
        return r;
      }
      scale(k) = 1.0 / std::sqrt(a(k, k));
    }
  }
  a = scale.asDiagonal() * a * scale.asDiagonal();
  const Eigen::SelfAdjointEigenSolver<Matrix9d> eig(a);
  if (eig.info() != Eigen::Success) {
    r.status = FitStatus::kDegenerate;
    return r;
  }
  const Vector9d ev = eig.eigenvalues();
  if (!(ev.minCoeff() > 1e-12 * ev.maxCoeff())) {
    r.status = FitStatus::kDegenerate;
    return r;
  }
  Matrix9d cov = scale.asDiagonal() * eig.eigenvectors() * ev.cwiseInverse().asDiagonal() *
                 eig.eigenvectors().transpose() * scale.asDiagonal();
  // Back to input units: cov = D(F) cov' D(F), D(F) = diag(F for b, 1 / F for w)
  // (ml_parametrization.hpp). The padding slots (p on) become zero rows and columns.
  const Vector9d d = detail::unit_scale(p, field_);
  cov = d.asDiagonal() * cov * d.asDiagonal();
  r.covariance = cov.cast<Scalar>();
  r.hard_iron_covariance = cov.topLeftCorner<3, 3>().cast<Scalar>();
  r.hard_iron_rms = static_cast<Scalar>(std::sqrt(cov.topLeftCorner<3, 3>().trace()));
  r.status = FitStatus::kConverged;
  return r;
}

template <typename Scalar>
CramerRaoBound<Scalar> cramer_rao_bound(const Calibration<Scalar>& truth,
                                        std::span<const Vector3<Scalar>> d_body, Scalar sigma_raw,
                                        ModelKind model) {
  FisherAccumulator<Scalar> acc(truth, model, sigma_raw);
  for (const auto& d : d_body) acc.update(d);
  return acc.result();
}

template <typename Scalar>
Eigen::Matrix<Scalar, 9, 1> heading_gradient(const Calibration<Scalar>& truth, ModelKind model,
                                             Scalar heading_deg, Scalar dip_deg) {
  // In units of F: m_body = Rz(psi)^T (cos I, 0, sin I), x - b = W^-1 m_body;
  // delta m = delta W_u (x - b) - W_u delta b; delta psi = a^T delta m with
  // a = -(sin psi, cos psi, 0) / cos I (docs/model.md, section 11).
  const Eigen::Matrix3d w_in = truth.soft_iron.template cast<double>();
  const double cbrt_det = std::cbrt(w_in.determinant());
  const Eigen::Matrix3d w = w_in / cbrt_det;
  const double field = static_cast<double>(truth.field_strength) / cbrt_det;
  const double psi = static_cast<double>(heading_deg) * kPi / 180.0;
  const double dip = static_cast<double>(dip_deg) * kPi / 180.0;
  const Eigen::Vector3d m(std::cos(dip) * std::cos(psi), -std::cos(dip) * std::sin(psi),
                          std::sin(dip));
  const Eigen::Vector3d a = -Eigen::Vector3d(std::sin(psi), std::cos(psi), 0.0) / std::cos(dip);
  const Eigen::Vector3d v = w.llt().solve(m);
  // The gradient of a^T W_u (x - b) (ml_parametrization.hpp), in units of F; in input units
  // (theta = D(F) theta') it is D(F)^-1 c.
  Vector9d c = detail::linear_form_gradient(model, w, a, v);
  c = detail::inverse_unit_scale(ml_parameter_count(model), field).cwiseProduct(c);
  return c.cast<Scalar>();
}

template <typename Scalar>
Scalar heading_rms_bound_deg(const CramerRaoBound<Scalar>& bound, const Calibration<Scalar>& truth,
                             Scalar dip_deg, int headings) {
  if (bound.status != FitStatus::kConverged || headings < 1) return Scalar(0);
  const Matrix9d cov = bound.covariance.template cast<double>();
  double sum = 0;
  for (int k = 0; k < headings; ++k) {
    const double psi_deg = 360.0 * k / headings;
    const Vector9d c =
        heading_gradient<Scalar>(truth, bound.model, static_cast<Scalar>(psi_deg), dip_deg)
            .template cast<double>();
    sum += c.dot(cov * c);
  }
  return static_cast<Scalar>(std::sqrt(sum / headings) * 180.0 / kPi);
}

template class FisherAccumulator<float>;
template class FisherAccumulator<double>;
template CramerRaoBound<float> cramer_rao_bound(const Calibration<float>&,
                                                std::span<const Vector3<float>>, float, ModelKind);
template CramerRaoBound<double> cramer_rao_bound(const Calibration<double>&,
                                                 std::span<const Vector3<double>>, double,
                                                 ModelKind);
template Eigen::Matrix<float, 9, 1> heading_gradient(const Calibration<float>&, ModelKind, float,
                                                     float);
template Eigen::Matrix<double, 9, 1> heading_gradient(const Calibration<double>&, ModelKind, double,
                                                      double);
template float heading_rms_bound_deg(const CramerRaoBound<float>&, const Calibration<float>&, float,
                                     int);
template double heading_rms_bound_deg(const CramerRaoBound<double>&, const Calibration<double>&,
                                      double, int);

}  // namespace magcal::core
