#include "magcal/core/ellipsoid_fit.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "linear_solve.hpp"
#include "magcal/core/normalization.hpp"

namespace magcal::core {
namespace {

using Vector10d = Eigen::Matrix<double, 10, 1>;
using Matrix10d = Eigen::Matrix<double, 10, 10>;

// Quadric coefficients -> (centre, W1 with |W1 (x - b)| = 1). False unless an ellipsoid.
bool quadric_to_ellipsoid(const Vector10d& v, Eigen::Vector3d* centre, Eigen::Matrix3d* w1) {
  Eigen::Matrix3d m;
  m << v(0), v(5), v(4),  //
      v(5), v(1), v(3),   //
      v(4), v(3), v(2);
  const Eigen::Vector3d p(v(6), v(7), v(8));
  const double d = v(9);
  // The quadric is defined up to sign: make the quadratic part's trace positive.
  double sign = m.trace() >= 0 ? 1.0 : -1.0;
  m *= sign;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(m);
  if (eig.info() != Eigen::Success) return false;
  const Eigen::Vector3d ev = eig.eigenvalues();
  if (!(ev.minCoeff() > 1e-12 * ev.maxCoeff()) || !(ev.maxCoeff() > 0)) return false;
  const Eigen::Vector3d c = -eig.eigenvectors() * (ev.cwiseInverse().asDiagonal() *
                                                   (eig.eigenvectors().transpose() * (sign * p)));
  const double g = c.dot(m * c) - sign * d;
  if (!(g > 0) || !std::isfinite(g)) return false;
  const Eigen::Vector3d sqrt_ev = (ev / g).cwiseSqrt();
  *centre = c;
  *w1 = eig.eigenvectors() * sqrt_ev.asDiagonal() * eig.eigenvectors().transpose();
  return w1->allFinite();
}

// The scatter matrix sum q q^T of the quadric rows q(x) of the samples (normalised units) whose
// |geometric residual| under *reference is at most max_residual (all when null); returns their
// number.
template <typename Scalar>
std::size_t quadric_scatter(std::span<const Vector3<Scalar>> samples,
                            const Normalization<Scalar>& n, const Calibration<Scalar>* reference,
                            Scalar max_residual, Matrix10d* scatter_out) {
  Matrix10d& scatter = *scatter_out;
  scatter.setZero();
  std::size_t used = 0;
  for (const auto& x : samples) {
    if (reference && !(std::fabs(geometric_residual(*reference, x)) <= max_residual)) continue;
    ++used;
    const Eigen::Vector3d xn = n.to_normalized(x).template cast<double>();
    Vector10d row;
    row << xn.x() * xn.x(), xn.y() * xn.y(), xn.z() * xn.z(), 2 * xn.y() * xn.z(),
        2 * xn.x() * xn.z(), 2 * xn.x() * xn.y(), 2 * xn.x(), 2 * xn.y(), 2 * xn.z(), 1.0;
    scatter.template selfadjointView<Eigen::Lower>().rankUpdate(row);
  }
  scatter = scatter.template selfadjointView<Eigen::Lower>();
  return used;
}

// Li & Griffiths' ellipsoid-specific fit (k = 4) from the scatter: kConverged with centre and w1,
// else why not.
FitStatus li_griffiths(const Matrix10d& scatter, Eigen::Vector3d* centre, Eigen::Matrix3d* w1) {
  const Eigen::Matrix<double, 6, 6> s11 = scatter.template topLeftCorner<6, 6>();
  const Eigen::Matrix<double, 6, 4> s12 = scatter.template topRightCorner<6, 4>();
  const Eigen::Matrix<double, 4, 4> s22 = scatter.template bottomRightCorner<4, 4>();
  Eigen::LDLT<Eigen::Matrix<double, 4, 4>> s22_ldlt(s22);
  if (s22_ldlt.info() != Eigen::Success || !(s22_ldlt.rcond() > 1e-14)) {
    return FitStatus::kDegenerate;
  }
  const Eigen::Matrix<double, 4, 6> s22_inv_s21 = s22_ldlt.solve(s12.transpose());
  const Eigen::Matrix<double, 6, 6> reduced = s11 - s12 * s22_inv_s21;
  Eigen::Matrix<double, 6, 6> c1 = Eigen::Matrix<double, 6, 6>::Zero();
  c1.template topLeftCorner<3, 3>() << -1, 1, 1, 1, -1, 1, 1, 1, -1;
  c1(3, 3) = c1(4, 4) = c1(5, 5) = -4;  // -k, with k = 4
  const Eigen::Matrix<double, 6, 6> c1_inv = c1.inverse();
  Eigen::EigenSolver<Eigen::Matrix<double, 6, 6>> geig(c1_inv * reduced);
  if (geig.info() != Eigen::Success) {
    return FitStatus::kDegenerate;
  }
  int best = -1;
  double best_mu = -1e300;
  for (int i = 0; i < 6; ++i) {
    const std::complex<double> mu = geig.eigenvalues()(i);
    if (std::abs(mu.imag()) > 1e-9 * (1 + std::abs(mu.real()))) continue;
    if (mu.real() > best_mu) {
      best_mu = mu.real();
      best = i;
    }
  }
  if (best < 0) {
    return FitStatus::kNotAnEllipsoid;
  }
  const Eigen::Matrix<double, 6, 1> v1 = geig.eigenvectors().col(best).real();
  Vector10d v;
  v << v1, -s22_inv_s21 * v1;
  if (!quadric_to_ellipsoid(v, centre, w1)) {
    return FitStatus::kNotAnEllipsoid;
  }
  return FitStatus::kConverged;
}

}  // namespace

// The fit over the samples whose |geometric residual| under *reference is at most max_residual
// (all samples when reference is null).
template <typename Scalar>
EllipsoidFitSummary<Scalar> fit(std::span<const Vector3<Scalar>> samples,
                                const Calibration<Scalar>* reference, Scalar max_residual) {
  EllipsoidFitSummary<Scalar> s;
  s.samples = samples.size();
  if (samples.size() < 10) return s;
  Normalization<Scalar> n;
  if (!compute_normalization(samples, &n)) {
    s.status = all_finite(samples) ? FitStatus::kDegenerate : FitStatus::kNonFinite;
    return s;
  }
  // Always double: the 10x10 scatter holds fourth powers of the data.
  Matrix10d scatter;
  const std::size_t used = quadric_scatter(samples, n, reference, max_residual, &scatter);
  s.samples = used;
  if (used < 10) return s;

  Eigen::SelfAdjointEigenSolver<Matrix10d> eig(scatter);
  if (eig.info() != Eigen::Success) {
    s.status = FitStatus::kDegenerate;
    return s;
  }
  // Rank test: a second (near-)null direction means the samples lie on a whole family of quadrics
  // (planar, collinear or too few distinct directions).
  const Vector10d ev = eig.eigenvalues();
  if (!(ev(1) > 1e-10 * ev(9))) {
    s.status = FitStatus::kDegenerate;
    return s;
  }
  Eigen::Vector3d centre;
  Eigen::Matrix3d w1;
  if (quadric_to_ellipsoid(eig.eigenvectors().col(0), &centre, &w1)) {
    s.solution = EllipsoidSolution::kUnitNorm;
  } else {
    // Li & Griffiths, k = 4.
    const FitStatus status = li_griffiths(scatter, &centre, &w1);
    if (status != FitStatus::kConverged) {
      s.status = status;
      return s;
    }
    s.solution = EllipsoidSolution::kLiGriffiths;
  }
  const Calibration<Scalar> cal_n = make_calibration<Scalar>(
      centre.template cast<Scalar>(), w1.template cast<Scalar>(), Scalar(1), ModelKind::kFull);
  s.calibration = n.to_input_units(cal_n);
  s.status = FitStatus::kConverged;
  return s;
}

template <typename Scalar>
EllipsoidFitSummary<Scalar> fit_ellipsoid(std::span<const Vector3<Scalar>> samples) {
  return fit<Scalar>(samples, nullptr, Scalar(0));
}

template <typename Scalar>
EllipsoidFitSummary<Scalar> fit_ellipsoid_trimmed(std::span<const Vector3<Scalar>> samples,
                                                  const Calibration<Scalar>& reference,
                                                  Scalar max_residual) {
  return fit<Scalar>(samples, &reference, max_residual);
}

template EllipsoidFitSummary<float> fit_ellipsoid_trimmed(std::span<const Vector3<float>>,
                                                          const Calibration<float>&, float);
template EllipsoidFitSummary<double> fit_ellipsoid_trimmed(std::span<const Vector3<double>>,
                                                           const Calibration<double>&, double);
template EllipsoidFitSummary<float> fit_ellipsoid(std::span<const Vector3<float>>);
template EllipsoidFitSummary<double> fit_ellipsoid(std::span<const Vector3<double>>);

}  // namespace magcal::core
