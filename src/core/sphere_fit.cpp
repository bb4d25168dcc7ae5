#include "magcal/core/sphere_fit.hpp"

#include <cmath>

#include "linear_solve.hpp"
#include "magcal/core/normalization.hpp"

namespace magcal::core {
namespace {

// Accumulators are double even for float samples (cheap, and keeps 1e6-sample sums exact enough).
template <typename Scalar>
using Acc = decltype(Scalar() + 0.0);

// 0.5 sum r_i^2 in normalised units.
template <typename Scalar>
Acc<Scalar> sphere_cost(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                        const Vector3<Scalar>& c, Scalar r) {
  Acc<Scalar> cost = 0;
  for (const auto& x : samples) {
    const Acc<Scalar> ri = (n.to_normalized(x) - c).norm() - r;
    cost += ri * ri;
  }
  return cost / 2;
}

// Linear sphere fit |x|^2 = 2 c.x + k, k = R^2 - |c|^2, normalised units: lin = [c, k].
template <typename Scalar>
bool linear_sphere(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                   Eigen::Matrix<Acc<Scalar>, 4, 1>* lin) {
  using A = Acc<Scalar>;
  Eigen::Matrix<A, 4, 4> h = Eigen::Matrix<A, 4, 4>::Zero();
  Eigen::Matrix<A, 4, 1> g = Eigen::Matrix<A, 4, 1>::Zero();
  for (const auto& x : samples) {
    const Eigen::Matrix<A, 3, 1> xn = n.to_normalized(x).template cast<A>();
    Eigen::Matrix<A, 4, 1> row;
    row << 2 * xn, A(1);
    h.noalias() += row * row.transpose();
    g += row * xn.squaredNorm();
  }
  return detail::solve_spd<A, 4>(h, g, lin);
}

// J^T J and J^T r of the geometric residuals |x - c| - r over [c, r], normalised units.
template <typename Scalar>
void sphere_normal_equations(std::span<const Vector3<Scalar>> samples,
                             const Normalization<Scalar>& n, const Vector3<Scalar>& c, Scalar r,
                             Eigen::Matrix<Acc<Scalar>, 4, 4>* h_out,
                             Eigen::Matrix<Acc<Scalar>, 4, 1>* g_out) {
  using A = Acc<Scalar>;
  Eigen::Matrix<A, 4, 4>& h = *h_out;
  Eigen::Matrix<A, 4, 1>& g = *g_out;
  h.setZero();
  g.setZero();
  for (const auto& x : samples) {
    const Eigen::Matrix<A, 3, 1> d = (n.to_normalized(x) - c).template cast<A>();
    const A dist = d.norm();
    if (!(dist > 0)) continue;  // a sample exactly at the centre has no defined direction
    Eigen::Matrix<A, 4, 1> jrow;
    jrow << -d / dist, A(-1);
    const A ri = dist - static_cast<A>(r);
    h.noalias() += jrow * jrow.transpose();
    g += jrow * ri;
  }
}

// The Gauss-Newton step solving h delta = -g (the centre only, delta(3) = 0, with a fixed
// radius); false when the system is singular.
template <typename A>
bool gauss_newton_step(const Eigen::Matrix<A, 4, 4>& h, const Eigen::Matrix<A, 4, 1>& g,
                       bool fix_radius, Eigen::Matrix<A, 4, 1>* delta) {
  if (fix_radius) {
    Eigen::Matrix<A, 3, 1> d3;
    if (!detail::solve_spd<A, 3>(h.template topLeftCorner<3, 3>(), -g.template head<3>(), &d3))
      return false;
    delta->template head<3>() = d3;
    return true;
  }
  return detail::solve_spd<A, 4>(h, -g, delta);
}

// Halves *step (from 1) until [c, r] + step delta lowers cost, at most 30 times; true when one
// did, with the trial point and its cost in c_try, r_try, cost_try.
template <typename Scalar>
bool halve_until_lower(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                       const Vector3<Scalar>& c, Scalar r, Acc<Scalar> cost,
                       const Eigen::Matrix<Acc<Scalar>, 4, 1>& delta, Acc<Scalar>* step_io,
                       Vector3<Scalar>* c_try, Scalar* r_try, Acc<Scalar>* cost_try) {
  Acc<Scalar>& step = *step_io;
  for (int halving = 0; halving < 30; ++halving) {
    *c_try = c + (step * delta.template head<3>()).template cast<Scalar>();
    *r_try = r + static_cast<Scalar>(step * delta(3));
    *cost_try = sphere_cost(samples, n, *c_try, *r_try);
    if (*cost_try <= cost) return true;
    step /= 2;
  }
  return false;
}

}  // namespace

template <typename Scalar>
SphereFitSummary<Scalar> fit_sphere_newton(std::span<const Vector3<Scalar>> samples,
                                           const SphereFitOptions<Scalar>& options) {
  using A = Acc<Scalar>;
  SphereFitSummary<Scalar> s;
  s.samples = samples.size();
  const std::size_t min_samples = options.fix_radius ? 4 : 5;
  if (samples.size() < min_samples) return s;
  if (options.fix_radius && !(options.radius > 0)) {
    s.status = FitStatus::kDegenerate;
    return s;
  }
  Normalization<Scalar> n;
  if (!compute_normalization(samples, &n)) {
    s.status = all_finite(samples) ? FitStatus::kDegenerate : FitStatus::kNonFinite;
    return s;
  }

  // Start: linear sphere fit |x|^2 = 2 c.x + k, k = R^2 - |c|^2, in normalised units.
  Eigen::Matrix<A, 4, 1> lin;
  if (!linear_sphere(samples, n, &lin)) {
    s.status = FitStatus::kDegenerate;
    return s;
  }
  Vector3<Scalar> c = lin.template head<3>().template cast<Scalar>();
  const A r2 = lin(3) + lin.template head<3>().squaredNorm();
  Scalar r = options.fix_radius ? options.radius / n.scale
                                : static_cast<Scalar>(r2 > 0 ? std::sqrt(r2) : A(1));

  A cost = sphere_cost(samples, n, c, r);
  s.initial_cost = static_cast<Scalar>(cost * A(n.scale) * A(n.scale));
  s.status = FitStatus::kMaxIterations;
  s.stop_reason = StopReason::kMaxIterations;
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix<A, 4, 4> h;
    Eigen::Matrix<A, 4, 1> g;
    sphere_normal_equations(samples, n, c, r, &h, &g);
    Eigen::Matrix<A, 4, 1> delta = Eigen::Matrix<A, 4, 1>::Zero();
    if (!gauss_newton_step<A>(h, g, options.fix_radius, &delta)) {
      s.status = FitStatus::kDegenerate;
      s.stop_reason = StopReason::kSingularSystem;
      break;
    }
    s.iterations = it + 1;
    // Halve a step that does not lower the cost (Gauss-Newton can overshoot far from the answer).
    A step = 1;
    Vector3<Scalar> c_try;
    Scalar r_try = r;
    A cost_try = cost;
    const bool improved =
        halve_until_lower(samples, n, c, r, cost, delta, &step, &c_try, &r_try, &cost_try);
    const A step_norm = step * delta.norm();
    if (improved) {
      c = c_try;
      r = r_try;
      cost = cost_try;
    }
    if (step_norm < A(options.step_tolerance) || !improved) {
      s.status = FitStatus::kConverged;
      // No halving lowered the cost: no step was taken, the point is a minimum to rounding.
      s.stop_reason = improved ? StopReason::kStepTolerance : StopReason::kNoDescent;
      break;
    }
  }
  if (s.status == FitStatus::kDegenerate) return s;
  if (!(r > 0) || !c.allFinite()) {
    s.status = FitStatus::kNonFinite;
    return s;
  }
  Calibration<Scalar> cal_n;
  cal_n.hard_iron = c;
  cal_n.soft_iron.setIdentity();
  cal_n.field_strength = r;
  cal_n.model = ModelKind::kOffset;
  s.calibration = n.to_input_units(cal_n);
  s.final_cost = static_cast<Scalar>(cost * A(n.scale) * A(n.scale));
  return s;
}

template SphereFitSummary<float> fit_sphere_newton(std::span<const Vector3<float>>,
                                                   const SphereFitOptions<float>&);
template SphereFitSummary<double> fit_sphere_newton(std::span<const Vector3<double>>,
                                                    const SphereFitOptions<double>&);

}  // namespace magcal::core
