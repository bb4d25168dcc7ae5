// Private to the core: the parametrisation of the ML calibration, in one place for the fit
// (ml_fit.cpp) and its Cramer-Rao bound (crb.cpp), so that the covariance the fit reports
// (MlUncertainty) and the bound it is compared with (CramerRaoBound) are over the same parameters,
// in the same order and the same units. Fixed-size Eigen, no heap, no exceptions.
//
// Derivation (docs/model.md, sections 7 and 11).
//
// Parameters. The calibration m_cal = W (x - b) with |m_cal| = F on the ellipsoid only fixes W up
// to a scale that trades against F. Dividing it out, the ellipsoid is the zero set of
//     g(x, theta) = |W_u (x - b)| - 1,    W_u = W / F   (symmetric positive definite),
// and theta = [b, w]: the hard iron b (3 entries) and the K shape parameters w of W_u,
//     kOffset   K = 1:  W_u = k I                    w = (k)
//     kDiagonal K = 3:  W_u = diag(w00, w11, w22)    w = (w00 w11 w22)
//     kFull     K = 6:  W_u symmetric                w = (w00 w11 w22 w12 w02 w01)
// so 3 + K = ml_parameter_count(model) (crb.hpp) and W_u = sum_j w_j E_j, with E_j = I (kOffset),
// e_j e_j^T (a diagonal entry), e_j e_k^T + e_k e_j^T (the off-diagonal entry jk). shape_matrix()
// is that sum; shape_params() its inverse for a symmetric M, projected onto the model: the entries
// of M that the model has (kDiagonal drops the off-diagonal ones) and, for kOffset, the k of the
// k I with the same determinant, k = det(M)^(1/3).
//
// Derivatives. W_u is linear in w, so for any vectors a, c
//     d(a^T W_u c) / dw_j = a^T E_j c = sym_j(a, c)
//        = a . c (kOffset),  a_j c_j (diagonal entry j),  a_j c_k + a_k c_j (entry jk);
// and with v = x - b (dv / db = -I), for a held fixed,
//     d(a^T W_u v) / d theta = [-W_u a, sym(a, v)]                        (linear_form_gradient)
// (W_u symmetric). With y = W_u v and u = y / |y|, d|y| = u^T dy, so the gradient of g is that
// of a = u: d|y| / db = -W_u u, d|y| / dw = sym(u, v). ml_fit differentiates its residual
// (|y| - 1) / |W_u u| from it (accumulate(), over blocks of samples: sym_entry on arrays); the
// Fisher information of crb is built from it at the truth (there u = d, the true direction, and
// v = W_u^-1 d), and so is the heading's gradient (a = the heading's gradient in m_cal).
//
// Units. Measured in a length unit L (normalised units in the fit, L = the normalisation scale;
// units of F in the bound, L = F), a length x is x_input = L x, so b_input = L b and, since
// |W_u (x - b)| is a pure number, W_u,input = W_u / L:
//     theta_input = D(L) theta,    D(L) = diag(L I_3, (1 / L) I_K)                  (unit_scale)
// A covariance maps as D cov D; a gradient c (delta psi = c^T delta theta) as D^-1 c
// (inverse_unit_scale).
//
// Reported shape. W = W_u / det(W_u)^(1/3) (det W = 1) and F = 1 / det(W_u)^(1/3). Along E_j, with
// d det(W_u) = det(W_u) tr(W_u^-1 E_j) dw_j,
//     dW / dw_j = (E_j - W_u tr(W_u^-1 E_j) / 3) / det(W_u)^(1/3)     (unit_determinant_jacobian)
// (the scale of W_u drops out, so L does not matter there).
#pragma once

#include <Eigen/Core>
#include <Eigen/LU>  // determinant(), inverse()
#include <cmath>

#include "magcal/core/crb.hpp"  // ml_parameter_count

namespace magcal::core::detail {

using Vector9d = Eigen::Matrix<double, 9, 1>;

/// K, the number of shape parameters w of the model: 1, 3, 6; 0 for kOffset2d (not an ML model).
constexpr int shape_count(ModelKind m) {
  return ml_parameter_count(m) > 3 ? ml_parameter_count(m) - 3 : 0;
}

/// W_u = sum_j w_j E_j.
template <int K>
Eigen::Matrix3d shape_matrix(const Eigen::Matrix<double, K, 1>& w) {
  static_assert(K == 1 || K == 3 || K == 6);
  Eigen::Matrix3d m = Eigen::Matrix3d::Zero();
  if constexpr (K == 1) {
    m.diagonal().setConstant(w(0));
  } else {
    m.diagonal() = w.template head<3>();
    if constexpr (K == 6) {
      m(1, 2) = m(2, 1) = w(3);
      m(0, 2) = m(2, 0) = w(4);
      m(0, 1) = m(1, 0) = w(5);
    }
  }
  return m;
}

/// w of a symmetric M, projected onto the model: its entries; for K = 1, cbrt(det M).
template <int K>
Eigen::Matrix<double, K, 1> shape_params(const Eigen::Matrix3d& m) {
  static_assert(K == 1 || K == 3 || K == 6);
  Eigen::Matrix<double, K, 1> w;
  if constexpr (K == 1) {
    w(0) = std::cbrt(m.determinant());
  } else {
    w.template head<3>() = m.diagonal();
    if constexpr (K == 6) w.template tail<3>() << m(1, 2), m(0, 2), m(0, 1);
  }
  return w;
}

/// sym_j(a, c) = a^T E_j c, for T = double (a, c: three values) or T an Eigen array holding one
/// value per sample (a[i], c[i]: the i-th component over a block of samples).
template <int K, typename T>
T sym_entry(const T* a, const T* c, [[maybe_unused]] int j) {
  static_assert(K == 1 || K == 3 || K == 6);
  if constexpr (K == 1) {
    return a[0] * c[0] + a[1] * c[1] + a[2] * c[2];
  } else {
    switch (j) {
      case 0:
      case 1:
      case 2:
        return a[j] * c[j];
      case 3:
        return a[1] * c[2] + a[2] * c[1];  // w12
      case 4:
        return a[0] * c[2] + a[2] * c[0];  // w02
      default:
        return a[0] * c[1] + a[1] * c[0];  // w01
    }
  }
}

/// The K values sym_j(a, c): the derivative of a^T W_u c over w.
template <int K>
Eigen::Matrix<double, K, 1> sym_pattern(const Eigen::Vector3d& a, const Eigen::Vector3d& c) {
  Eigen::Matrix<double, K, 1> out;
  for (int j = 0; j < K; ++j) out(j) = sym_entry<K, double>(a.data(), c.data(), j);
  return out;
}

/// d(a^T W_u v) / d theta = [-W_u a, sym(a, v)] for a held fixed, v = x - b, W_u symmetric; in
/// the 9-slot layout of CramerRaoBound and MlUncertainty: slots from 3 + shape_count(model) on are
/// zero (for kOffset2d only the b part is filled).
inline Vector9d linear_form_gradient(ModelKind model, const Eigen::Matrix3d& w_u,
                                     const Eigen::Vector3d& a, const Eigen::Vector3d& v) {
  constexpr int k_offset = shape_count(ModelKind::kOffset);
  constexpr int k_diagonal = shape_count(ModelKind::kDiagonal);
  constexpr int k_full = shape_count(ModelKind::kFull);
  Vector9d out = Vector9d::Zero();
  out.head<3>() = -(w_u * a);
  switch (model) {
    case ModelKind::kOffset:
      out.segment<k_offset>(3) = sym_pattern<k_offset>(a, v);
      break;
    case ModelKind::kDiagonal:
      out.segment<k_diagonal>(3) = sym_pattern<k_diagonal>(a, v);
      break;
    case ModelKind::kFull:
      out.segment<k_full>(3) = sym_pattern<k_full>(a, v);
      break;
    case ModelKind::kOffset2d:  // not an ML model (circle_fit.hpp): no shape parameters
      break;
  }
  return out;
}

/// The diagonal of D(L) over the leading `parameters` slots (L for b, 1 / L for w); zero beyond.
inline Vector9d unit_scale(int parameters, double length) {
  Vector9d d = Vector9d::Zero();
  for (int k = 0; k < parameters; ++k) d(k) = k < 3 ? length : 1.0 / length;
  return d;
}

/// The diagonal of D(L)^-1 over the leading `parameters` slots (1 / L for b, L for w); zero beyond.
inline Vector9d inverse_unit_scale(int parameters, double length) {
  Vector9d d = Vector9d::Zero();
  for (int k = 0; k < parameters; ++k) d(k) = k < 3 ? 1.0 / length : length;
  return d;
}

/// d vec(W) / dw (column-major vec, 9 x K) for W = W_u / det(W_u)^(1/3); W_u positive definite.
template <int K>
Eigen::Matrix<double, 9, K> unit_determinant_jacobian(const Eigen::Matrix3d& w_u) {
  const double cbrt_det = std::cbrt(w_u.determinant());
  const Eigen::Matrix3d w_inv = w_u.inverse();
  Eigen::Matrix<double, 9, K> g;
  for (int j = 0; j < K; ++j) {
    Eigen::Matrix<double, K, 1> e = Eigen::Matrix<double, K, 1>::Zero();
    e(j) = 1;
    const Eigen::Matrix3d ej = shape_matrix<K>(e);
    const Eigen::Matrix3d dw = (ej - w_u * ((w_inv * ej).trace() / 3.0)) / cbrt_det;
    g.col(j) = Eigen::Map<const Eigen::Matrix<double, 9, 1>>(dw.data());
  }
  return g;
}

}  // namespace magcal::core::detail
