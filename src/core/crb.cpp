// The Cramer-Rao bound of the ML calibration (include/magcal/core/crb.hpp; derivation in
// docs/model.md, section 11).
#include "magcal/core/crb.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

namespace magcal::core {
namespace {

constexpr double kPi = 3.14159265358979323846;

using Vector9d = Eigen::Matrix<double, 9, 1>;
using Matrix9d = Eigen::Matrix<double, 9, 9>;

// The derivative of a^T W_u c over w, in ml_fit's order of the symmetric basis (the sym(a, c)
// pattern of docs/model.md, section 7), written into slots 3.. of `out`.
void sym_pattern(ModelKind model, const Eigen::Vector3d& a, const Eigen::Vector3d& c,
                 Vector9d* out) {
  switch (model) {
    case ModelKind::kOffset:
      (*out)(3) = a.dot(c);
      return;
    case ModelKind::kDiagonal:
      for (int j = 0; j < 3; ++j) (*out)(3 + j) = a(j) * c(j);
      return;
    case ModelKind::kFull:
      for (int j = 0; j < 3; ++j) (*out)(3 + j) = a(j) * c(j);
      (*out)(6) = a(1) * c(2) + a(2) * c(1);  // w12
      (*out)(7) = a(0) * c(2) + a(2) * c(0);  // w02
      (*out)(8) = a(0) * c(1) + a(1) * c(0);  // w01
      return;
    case ModelKind::kOffset2d:  // not an ML model (circle_fit.hpp); no shape parameters
      return;
  }
}

// theta in units of F (b / F, w F) to theta in input units: delta theta' = D delta theta with
// D = diag(1 / F for b, F for w).
Vector9d unit_scale(int parameters, double field) {
  Vector9d d = Vector9d::Zero();
  for (int k = 0; k < parameters; ++k) d(k) = k < 3 ? 1.0 / field : field;
  return d;
}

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
  // In units of F: x - b = W^-1 d, W_u = W, u = d, grad_x g = W d.
  const Eigen::Vector3d v = w_.llt().solve(d);
  const Eigen::Vector3d grad_x = w_ * d;
  Vector9d grad = Vector9d::Zero();
  grad.head<3>() = -grad_x;
  sym_pattern(model_, d, v, &grad);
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
  // Back to input units: cov = D^-1 cov' D^-1 with D = diag(1/F, F).
  // The padding slots (p on) become zero rows and columns.
  Vector9d d_inv = Vector9d::Zero();
  for (int k = 0; k < p; ++k) d_inv(k) = k < 3 ? field_ : 1.0 / field_;
  cov = d_inv.asDiagonal() * cov * d_inv.asDiagonal();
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
  Vector9d c = Vector9d::Zero();
  c.head<3>() = -(w * a);
  sym_pattern(model, a, v, &c);
  // c^T delta theta' = c^T D delta theta: the gradient in input units is D c.
  c = unit_scale(ml_parameter_count(model), field).cwiseProduct(c);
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
