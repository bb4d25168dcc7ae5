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
  Eigen::Matrix<A, 4, 4> h = Eigen::Matrix<A, 4, 4>::Zero();
  Eigen::Matrix<A, 4, 1> g = Eigen::Matrix<A, 4, 1>::Zero();
  for (const auto& x : samples) {
    const Eigen::Matrix<A, 3, 1> xn = n.to_normalized(x).template cast<A>();
    Eigen::Matrix<A, 4, 1> row;
    row << 2 * xn, A(1);
    h.noalias() += row * row.transpose();
    g += row * xn.squaredNorm();
  }
  Eigen::Matrix<A, 4, 1> lin;
  if (!detail::solve_spd<A, 4>(h, g, &lin)) {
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
    Eigen::Matrix<A, 4, 1> delta = Eigen::Matrix<A, 4, 1>::Zero();
    if (options.fix_radius) {
      Eigen::Matrix<A, 3, 1> d3;
      if (!detail::solve_spd<A, 3>(h.template topLeftCorner<3, 3>(), -g.template head<3>(), &d3)) {
        s.status = FitStatus::kDegenerate;
        s.stop_reason = StopReason::kSingularSystem;
        break;
      }
      delta.template head<3>() = d3;
    } else if (!detail::solve_spd<A, 4>(h, -g, &delta)) {
      s.status = FitStatus::kDegenerate;
      s.stop_reason = StopReason::kSingularSystem;
      break;
    }
    s.iterations = it + 1;
    // Halve a step that does not lower the cost (Gauss-Newton can overshoot far from the answer).
    A step = 1;
    bool improved = false;
    Vector3<Scalar> c_try;
    Scalar r_try = r;
    A cost_try = cost;
    for (int halving = 0; halving < 30; ++halving) {
      c_try = c + (step * delta.template head<3>()).template cast<Scalar>();
      r_try = r + static_cast<Scalar>(step * delta(3));
      cost_try = sphere_cost(samples, n, c_try, r_try);
      if (cost_try <= cost) {
        improved = true;
        break;
      }
      step /= 2;
    }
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
