// Private to the core: small dense solves shared by the fitters.
#pragma once

#include <Eigen/Cholesky>
#include <type_traits>

namespace magcal::core::detail {

/// Reciprocal condition number below which normal equations are treated as singular: the data
/// cannot determine the parameters (degenerate geometry), whatever the solver returns.
template <typename Scalar>
constexpr Scalar min_rcond() {
  return std::is_same_v<Scalar, float> ? Scalar(1e-6) : Scalar(1e-13);
}

/// Whether an LDL^T factorisation of a symmetric positive (semi-)definite H is usable for solves:
/// H positive definite and its estimated reciprocal condition number at least min_rcond().
template <typename Scalar, int N>
bool spd_usable(const Eigen::LDLT<Eigen::Matrix<Scalar, N, N>>& ldlt) {
  if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) return false;
  // Both the pivot ratio and the estimated condition number: rcond() alone misses an exactly zero
  // pivot (planar data give one).
  const auto d = ldlt.vectorD().cwiseAbs();
  if (!(d.minCoeff() > min_rcond<Scalar>() * d.maxCoeff())) return false;
  return ldlt.rcond() > min_rcond<Scalar>();
}

/// Solves H x = rhs for symmetric positive (semi-)definite H by LDL^T. Returns false when H is not
/// positive definite or its estimated reciprocal condition number is below min_rcond().
template <typename Scalar, int N>
bool solve_spd(const Eigen::Matrix<Scalar, N, N>& h, const Eigen::Matrix<Scalar, N, 1>& rhs,
               Eigen::Matrix<Scalar, N, 1>* x) {
  Eigen::LDLT<Eigen::Matrix<Scalar, N, N>> ldlt(h);
  if (!spd_usable<Scalar, N>(ldlt)) return false;
  *x = ldlt.solve(rhs);
  return x->allFinite();
}

}  // namespace magcal::core::detail
