#include "magcal/core/ml_fit.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "linear_solve.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/normalization.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace magcal::core {
namespace {

// Shape parameters: kOffset [s]; kDiagonal [w00 w11 w22]; kFull [w00 w11 w22 w12 w02 w01].
template <int K>
Eigen::Matrix3d shape_matrix(const Eigen::Matrix<double, K, 1>& w) {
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

template <int K>
Eigen::Matrix<double, K, 1> shape_params(const Eigen::Matrix3d& m) {
  Eigen::Matrix<double, K, 1> w;
  if constexpr (K == 1) {
    w(0) = std::cbrt(m.determinant());
  } else {
    w.template head<3>() = m.diagonal();
    if constexpr (K == 6) w.template tail<3>() << m(1, 2), m(0, 2), m(0, 1);
  }
  return w;
}

template <int K>
struct Evaluation {
  static constexpr int N = 3 + K;
  Eigen::Matrix<double, N, N> jtj;
  Eigen::Matrix<double, N, 1> jtr;
  double cost;  // 0.5 sum r^2
};

// The derivative pattern of a scalar a^T E c over the symmetric basis matrices E of the shape
// parameters: a_j c_j for a diagonal entry, a_j c_k + a_k c_j for an off-diagonal one; for the
// offset model (W_u = k I) it is a . c.
template <int K>
Eigen::Matrix<double, K, 1> sym_pattern(const Eigen::Vector3d& a, const Eigen::Vector3d& c) {
  Eigen::Matrix<double, K, 1> out;
  if constexpr (K == 1) {
    out(0) = a.dot(c);
  } else {
    out.template head<3>() = a.cwiseProduct(c);
    if constexpr (K == 6) {
      out(3) = a(1) * c(2) + a(2) * c(1);
      out(4) = a(0) * c(2) + a(2) * c(0);
      out(5) = a(0) * c(1) + a(1) * c(0);
    }
  }
  return out;
}

// One pass: cost, J^T J and J^T r at theta = [b, w], normalised units.
//
// The unknowns are b and an unnormalised symmetric W_u with |W_u (x - b)| = 1 on the fitted
// ellipsoid (W = W_u / det(W_u)^(1/3), F = 1 / det(W_u)^(1/3) afterwards). The residual is the
// first-order Euclidean distance of the sample from that ellipsoid, in the input's space:
//     r = (|y| - 1) / g,   y = W_u v,  v = x - b,  u = y / |y|,  g = |W_u u|
// (|W (x - b)| - F divided by the norm of its gradient in x). Dividing by g is what makes this the
// maximum-likelihood cost for isotropic sensor noise: without it the noise term of the expected
// cost, sigma^2 |W u|^2, depends on W and biases the shape (and through it b) whenever the
// coverage is partial; see docs/model.md. Jacobian (z = W_u u, p = (I - u u^T) W_u z):
//     d|y|/db = -z,              d|y|/dw = sym(u, v),
//     dg/db = -W_u p / (|y| g),  dg/dw = (sym(z, u) + sym(p, v) / |y|) / g,
//     dr = (d|y| - r dg) / g.
template <typename Scalar, int K>
void accumulate(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                const Eigen::Matrix<double, 3 + K, 1>& theta, Evaluation<K>* e) {
  constexpr int N = 3 + K;
  const Eigen::Vector3d b = theta.template head<3>();
  const Eigen::Matrix3d w = shape_matrix<K>(Eigen::Matrix<double, K, 1>(theta.template tail<K>()));
  e->jtj.setZero();
  e->jtr.setZero();
  e->cost = std::numeric_limits<double>::infinity();
  if (!(w.determinant() > 0)) return;  // outside the positive-definite cone: reject the step
  const Eigen::Vector3d center = n.center.template cast<double>();
  const double inv_scale = 1.0 / static_cast<double>(n.scale);
  // Jacobian rows are gathered in blocks of kBlock columns and added as one small matrix product:
  // several times faster than a rank-one update per sample at these sizes. Unused columns of the
  // last block are zero and add nothing.
  constexpr int kBlock = 16;
  Eigen::Matrix<double, N, kBlock> jb;
  Eigen::Matrix<double, kBlock, 1> rb;
  int filled = 0;
  double cost = 0;
  for (const auto& x : samples) {
    const Eigen::Vector3d v = (x.template cast<double>() - center) * inv_scale - b;
    const Eigen::Vector3d y = w * v;
    const double ny = y.norm();
    if (!(ny > 0)) continue;  // direction undefined; such a sample carries no information
    // Two reciprocals instead of a dozen divisions: the loop is bound by their latency.
    const double inv_ny = 1.0 / ny;
    const Eigen::Vector3d u = y * inv_ny;
    const Eigen::Vector3d z = w * u;
    const double g = z.norm();
    const double inv_g = 1.0 / g;
    const double r = (ny - 1.0) * inv_g;
    const Eigen::Vector3d wz = w * z;
    const Eigen::Vector3d p = wz - u * u.dot(wz);
    const double r_g = r * inv_g;
    auto j = jb.col(filled);
    j.template head<3>() = (r_g * inv_ny * (w * p) - z) * inv_g;
    j.template tail<K>() =
        (sym_pattern<K>(u, v) - r_g * (sym_pattern<K>(z, u) + inv_ny * sym_pattern<K>(p, v))) *
        inv_g;
    rb(filled) = r;
    cost += r * r;
    if (++filled == kBlock) {
      e->jtj.noalias() += jb * jb.transpose();
      e->jtr.noalias() += jb * rb;
      filled = 0;
    }
  }
  if (filled > 0) {
    jb.rightCols(kBlock - filled).setZero();
    rb.tail(kBlock - filled).setZero();
    e->jtj.noalias() += jb * jb.transpose();
    e->jtr.noalias() += jb * rb;
  }
  e->cost = 0.5 * cost;
}

// One pass over all samples: in the calling thread, or split over the runner's tasks.
template <typename Scalar, int K>
void evaluate(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
              const Eigen::Matrix<double, 3 + K, 1>& theta, const TaskRunner* runner,
              Evaluation<K>* e) {
  // Below this many samples per chunk, starting tasks costs more than it saves.
  constexpr std::size_t kMinChunk = 16384;
  int tasks = runner && runner->run ? std::min(runner->max_tasks, TaskRunner::kMaxTasks) : 1;
  tasks =
      static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(tasks, 1)),
                                             std::max<std::size_t>(samples.size() / kMinChunk, 1)));
  if (tasks <= 1) {
    accumulate<Scalar, K>(samples, n, theta, e);
    return;
  }
  struct Job {
    std::span<const Vector3<Scalar>> samples;
    const Normalization<Scalar>* n;
    const Eigen::Matrix<double, 3 + K, 1>* theta;
    int tasks;
    std::array<Evaluation<K>, TaskRunner::kMaxTasks> partial;
  } job{samples, &n, &theta, tasks, {}};
  runner->run(
      runner->self, tasks,
      [](void* context, int i) {
        Job& j = *static_cast<Job*>(context);
        const std::size_t size = j.samples.size(), t = static_cast<std::size_t>(j.tasks);
        const std::size_t begin = size * static_cast<std::size_t>(i) / t;
        const std::size_t end = size * static_cast<std::size_t>(i + 1) / t;
        accumulate<Scalar, K>(j.samples.subspan(begin, end - begin), *j.n, *j.theta, &j.partial[i]);
      },
      &job);
  *e = job.partial[0];
  for (int i = 1; i < tasks; ++i) {
    e->jtj += job.partial[i].jtj;
    e->jtr += job.partial[i].jtr;
    e->cost += job.partial[i].cost;
  }
}

template <typename Scalar, int K>
MlFitSummary<Scalar> levenberg_marquardt(std::span<const Vector3<Scalar>> samples,
                                         const Normalization<Scalar>& n,
                                         const Calibration<Scalar>& initial_n,
                                         const MlFitOptions<Scalar>& options, ModelKind model) {
  constexpr int N = 3 + K;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  MlFitSummary<Scalar> s;
  s.samples = samples.size();

  VecN theta;
  theta.template head<3>() = initial_n.hard_iron.template cast<double>();
  // W_u = W / F maps the initial ellipsoid onto the unit sphere.
  const Eigen::Matrix3d w0 =
      initial_n.soft_iron.template cast<double>() / static_cast<double>(initial_n.field_strength);
  theta.template tail<K>() = shape_params<K>(w0);

  Evaluation<K> cur;
  evaluate<Scalar, K>(samples, n, theta, options.runner, &cur);
  const double scale2 = static_cast<double>(n.scale) * static_cast<double>(n.scale);
  s.initial_cost = static_cast<Scalar>(cur.cost * scale2);
  if (!std::isfinite(cur.cost)) {
    s.status = FitStatus::kNotAnEllipsoid;  // the start is not positive definite
    return s;
  }
  {
    VecN probe;
    if (!detail::solve_spd<double, N>(cur.jtj, VecN::Ones(), &probe)) {
      s.status = FitStatus::kDegenerate;
      return s;
    }
  }
  const double step_tol = static_cast<double>(options.step_tolerance);
  const double cost_tol = static_cast<double>(options.cost_tolerance);
  double lambda = static_cast<double>(options.initial_lambda);
  s.status = FitStatus::kMaxIterations;
  Evaluation<K> trial;
  for (int it = 0; it < options.max_iterations; ++it) {
    if (cur.cost <= 1e-30 * static_cast<double>(samples.size())) {
      s.status = FitStatus::kConverged;  // noise-free data: nothing left to reduce
      break;
    }
    MatN a = cur.jtj;
    a.diagonal() += lambda * cur.jtj.diagonal();
    VecN delta;
    if (!detail::solve_spd<double, N>(a, VecN(-cur.jtr), &delta)) {
      lambda *= 10;
      s.iterations = it + 1;
      if (lambda > 1e16) {
        s.status = FitStatus::kDegenerate;
        break;
      }
      continue;
    }
    const VecN theta_try = theta + delta;
    evaluate<Scalar, K>(samples, n, theta_try, options.runner, &trial);
    s.iterations = it + 1;
    const bool small_step = delta.norm() <= step_tol * (theta.norm() + step_tol);
    if (trial.cost < cur.cost) {
      const double decrease = (cur.cost - trial.cost) / cur.cost;
      theta = theta_try;
      std::swap(cur, trial);
      lambda = std::max(lambda / 10, 1e-15);
      if (small_step || decrease < cost_tol) {
        s.status = FitStatus::kConverged;
        break;
      }
    } else {
      if (small_step) {
        s.status = FitStatus::kConverged;  // at the minimum to rounding
        break;
      }
      lambda *= 10;
      if (lambda > 1e16) {
        s.status = FitStatus::kConverged;  // no direction lowers the cost: a minimum
        break;
      }
    }
  }

  Eigen::Matrix3d w = shape_matrix<K>(VecN(theta).template tail<K>().eval());
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(w);
  if (!(eig.eigenvalues().minCoeff() > 0)) {
    s.status = FitStatus::kNotAnEllipsoid;
    return s;
  }
  if (!theta.allFinite()) {
    s.status = FitStatus::kNonFinite;
    return s;
  }
  const Calibration<Scalar> cal_n =
      make_calibration<Scalar>(theta.template head<3>().template cast<Scalar>(),
                               w.template cast<Scalar>(), Scalar(1), model);
  s.calibration = n.to_input_units(cal_n);
  s.final_cost = static_cast<Scalar>(cur.cost * scale2);
  return s;
}

}  // namespace

template <typename Scalar>
MlFitSummary<Scalar> refine_ml(std::span<const Vector3<Scalar>> samples,
                               const Calibration<Scalar>& initial,
                               const MlFitOptions<Scalar>& options) {
  MlFitSummary<Scalar> s;
  s.samples = samples.size();
  if (samples.size() < static_cast<std::size_t>(parameter_count(options.model) + 1)) return s;
  Normalization<Scalar> n;
  if (!compute_normalization(samples, &n)) {
    s.status = all_finite(samples) ? FitStatus::kDegenerate : FitStatus::kNonFinite;
    return s;
  }
  if (!(initial.field_strength > 0) || !initial.soft_iron.allFinite() ||
      !initial.hard_iron.allFinite()) {
    s.status = FitStatus::kNonFinite;
    return s;
  }
  const Calibration<Scalar> initial_n = n.to_normalized(initial);
  switch (options.model) {
    case ModelKind::kOffset:
      return levenberg_marquardt<Scalar, 1>(samples, n, initial_n, options, options.model);
    case ModelKind::kDiagonal:
      return levenberg_marquardt<Scalar, 3>(samples, n, initial_n, options, options.model);
    case ModelKind::kFull:
      return levenberg_marquardt<Scalar, 6>(samples, n, initial_n, options, options.model);
  }
  return s;
}

template <typename Scalar>
MlFitSummary<Scalar> fit_ml(std::span<const Vector3<Scalar>> samples,
                            const MlFitOptions<Scalar>& options) {
  if (samples.size() < static_cast<std::size_t>(parameter_count(options.model) + 1)) {
    MlFitSummary<Scalar> s;
    s.samples = samples.size();
    return s;  // kTooFewSamples
  }
  if (options.model != ModelKind::kOffset) {
    const EllipsoidFitSummary<Scalar> e = fit_ellipsoid(samples);
    if (usable(e.status)) return refine_ml(samples, e.calibration, options);
  }
  const SphereFitSummary<Scalar> sphere = fit_sphere_newton(samples);
  if (!usable(sphere.status)) {
    MlFitSummary<Scalar> s;
    s.samples = samples.size();
    s.status = sphere.status;
    return s;
  }
  return refine_ml(samples, sphere.calibration, options);
}

template MlFitSummary<float> refine_ml(std::span<const Vector3<float>>, const Calibration<float>&,
                                       const MlFitOptions<float>&);
template MlFitSummary<double> refine_ml(std::span<const Vector3<double>>,
                                        const Calibration<double>&, const MlFitOptions<double>&);
template MlFitSummary<float> fit_ml(std::span<const Vector3<float>>, const MlFitOptions<float>&);
template MlFitSummary<double> fit_ml(std::span<const Vector3<double>>, const MlFitOptions<double>&);

}  // namespace magcal::core
