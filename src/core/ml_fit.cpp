#include "magcal/core/ml_fit.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>

#include "linear_solve.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/normalization.hpp"
#include "magcal/core/robust_scale.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "ml_parametrization.hpp"

namespace magcal::core {
namespace {

using detail::shape_matrix;
using detail::shape_params;

template <int K>
struct Evaluation {
  static constexpr int N = 3 + K;
  Eigen::Matrix<double, N, N> jtj;  // sum w_i J_i J_i^T (w_i = 1 without a robust loss)
  Eigen::Matrix<double, N, 1> jtr;  // sum w_i J_i r_i
  double cost;                      // sum rho(r_i); rho(r) = r^2 / 2 without a robust loss
};

// The robust loss with its threshold t = tuning * scale, normalised units (ml_fit.hpp).
struct Loss {
  RobustLoss kind = RobustLoss::kNone;
  double t = 0;
  double sigma = 0;  // the residuals' robust scale (t = tuning * sigma)
  // rho(r) and the IRLS weight rho'(r) / r.
  double rho(double r, double* weight) const {
    const double a = std::fabs(r);
    switch (kind) {
      case RobustLoss::kNone:
      case RobustLoss::kAuto:  // resolved before any pass
        break;
      case RobustLoss::kHuber:
        if (a > t) {
          *weight = t / a;
          return t * a - 0.5 * t * t;
        }
        break;
      case RobustLoss::kCauchy: {
        const double q = (r / t) * (r / t);
        *weight = 1.0 / (1.0 + q);
        return 0.5 * t * t * std::log1p(q);
      }
    }
    *weight = 1.0;
    return 0.5 * r * r;
  }
};

// One pass: cost, J^T J and J^T r at theta = [b, w], normalised units.
//
// The unknowns are b and an unnormalised symmetric W_u with |W_u (x - b)| = 1 on the fitted
// ellipsoid (W = W_u / det(W_u)^(1/3), F = 1 / det(W_u)^(1/3) afterwards): the parametrisation
// of ml_parametrization.hpp, where w, sym(a, c) and d|y| / d theta are derived. The residual is the
// first-order Euclidean distance of the sample from that ellipsoid, in the input's space:
//     r = (|y| - 1) / g,   y = W_u v,  v = x - b,  u = y / |y|,  g = |W_u u|
// (|W (x - b)| - F divided by the norm of its gradient in x). Dividing by g is what makes this the
// maximum-likelihood cost for isotropic sensor noise: without it the noise term of the expected
// cost, sigma^2 |W u|^2, depends on W and biases the shape (and through it b) whenever the
// coverage is partial; see docs/model.md. Jacobian (z = W_u u, p = (I - u u^T) W_u z):
//     d|y|/db = -z,              d|y|/dw = sym(u, v),
//     dg/db = -W_u p / (|y| g),  dg/dw = (sym(z, u) + sym(p, v) / |y|) / g,
//     dr = (d|y| - r dg) / g.
constexpr int kBlock = 16;  // samples per block of accumulate (see there)
using BlockArr = Eigen::Array<double, kBlock, 1>;

// Loads the block at first into v (x - b, normalised units); a short block repeats its first
// sample.
template <typename Scalar>
void load_block(std::span<const Vector3<Scalar>> samples, std::size_t first, int count,
                const Eigen::Vector3d& center, double inv_scale, const Eigen::Vector3d& b,
                BlockArr* v) {
  for (int k = 0; k < kBlock; ++k) {
    // A short last block repeats its first sample; the copies are masked out below.
    const Eigen::Vector3d x =
        (samples[first + static_cast<std::size_t>(k < count ? k : 0)].template cast<double>() -
         center) *
            inv_scale -
        b;
    v[0](k) = x.x();
    v[1](k) = x.y();
    v[2](k) = x.z();
  }
}

// Adds the robust loss of the block's valid samples to *cost; scales jr by sqrt(weight), rb = it r.
template <int N>
void weight_block(const Loss& loss, const Eigen::Array<bool, kBlock, 1>& valid, const BlockArr& r,
                  BlockArr* jr, BlockArr* rb, double* cost) {
  BlockArr sw = BlockArr::Zero();
  for (int k = 0; k < kBlock; ++k) {
    if (!valid(k)) continue;
    double wgt = 1;
    *cost += loss.rho(r(k), &wgt);
    sw(k) = std::sqrt(wgt);
  }
  for (int i = 0; i < N; ++i) jr[i] *= sw;
  *rb = sw * r;
}

// Adds the block's J^T J (its lower triangle) and J^T r to e, as dot products over the samples.
template <int K>
void add_block(const BlockArr* jr, const BlockArr& rb, Evaluation<K>* e) {
  constexpr int N = 3 + K;
  for (int i = 0; i < N; ++i) {
    e->jtr(i) += (jr[i] * rb).sum();
    for (int j = 0; j <= i; ++j) e->jtj(i, j) += (jr[i] * jr[j]).sum();
  }
}

template <typename Scalar, int K>
void accumulate(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                const Eigen::Matrix<double, 3 + K, 1>& theta, const Loss& loss, Evaluation<K>* e) {
  constexpr int N = 3 + K;
  const Eigen::Vector3d b = theta.template head<3>();
  const Eigen::Matrix3d w = shape_matrix<K>(Eigen::Matrix<double, K, 1>(theta.template tail<K>()));
  e->jtj.setZero();
  e->jtr.setZero();
  e->cost = std::numeric_limits<double>::infinity();
  if (!(w.determinant() > 0)) return;  // outside the positive-definite cone: reject the step
  const Eigen::Vector3d center = n.center.template cast<double>();
  const double inv_scale = 1.0 / static_cast<double>(n.scale);
  // Samples are taken kBlock at a time, each quantity held as one array over the block (structure
  // of arrays): the arithmetic vectorises across samples and the square roots and divisions of
  // different samples overlap, where one sample at a time is bound by their latency. The block's
  // J^T J is added as dot products of its Jacobian rows, the lower triangle only (cheaper than a
  // general matrix product at this size). Samples whose direction is undefined (|y| = 0, or not
  // finite) carry no information and get zero Jacobian entries and residuals.
  using Arr = BlockArr;
  Arr jr[N];  // the block's Jacobian rows, times sqrt(weight)
  Arr rb;     // sqrt(weight) r
  const bool weighted = loss.kind != RobustLoss::kNone;
  // sym_j(a, c) over the block (ml_parametrization.hpp).
  const auto sym = [](const Arr* a, const Arr* c, int k) -> Arr {
    return detail::sym_entry<K, Arr>(a, c, k);
  };
  const auto times_w = [&w](const Arr* a, Arr* out) {
    for (int i = 0; i < 3; ++i) out[i] = w(i, 0) * a[0] + w(i, 1) * a[1] + w(i, 2) * a[2];
  };
  double cost = 0;
  const std::size_t size = samples.size();
  for (std::size_t first = 0; first < size; first += kBlock) {
    const int count = static_cast<int>(std::min<std::size_t>(kBlock, size - first));
    Arr v[3], y[3], u[3], z[3], wz[3], p[3], wp[3];
    load_block(samples, first, count, center, inv_scale, b, v);
    times_w(v, y);
    const Arr ny = (y[0].square() + y[1].square() + y[2].square()).sqrt();
    Eigen::Array<bool, kBlock, 1> valid = ny > 0.0;
    for (int k = count; k < kBlock; ++k) valid(k) = false;
    const Arr inv_ny = valid.select(ny.inverse(), 0.0);
    for (int i = 0; i < 3; ++i) u[i] = y[i] * inv_ny;
    times_w(u, z);
    const Arr g = (z[0].square() + z[1].square() + z[2].square()).sqrt();
    const Arr inv_g = valid.select(g.inverse(), 0.0);
    const Arr r = valid.select((ny - 1.0) * inv_g, 0.0);
    times_w(z, wz);
    const Arr uwz = u[0] * wz[0] + u[1] * wz[1] + u[2] * wz[2];
    for (int i = 0; i < 3; ++i) p[i] = wz[i] - u[i] * uwz;
    times_w(p, wp);
    const Arr r_g = r * inv_g;
    for (int i = 0; i < 3; ++i) jr[i] = valid.select(((r_g * inv_ny) * wp[i] - z[i]) * inv_g, 0.0);
    for (int k = 0; k < K; ++k)
      jr[3 + k] =
          valid.select((sym(u, v, k) - r_g * (sym(z, u, k) + inv_ny * sym(p, v, k))) * inv_g, 0.0);
    if (weighted) {
      weight_block<N>(loss, valid, r, jr, &rb, &cost);
    } else {
      rb = r;
      cost += 0.5 * r.square().sum();
    }
    add_block<K>(jr, rb, e);
  }
  const Eigen::Matrix<double, N, N> full = e->jtj.template selfadjointView<Eigen::Lower>();
  e->jtj = full;
  e->cost = cost;
}

// One pass over all samples: in the calling thread, or split over the runner's tasks.
template <typename Scalar, int K>
void evaluate(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
              const Eigen::Matrix<double, 3 + K, 1>& theta, const Loss& loss,
              const TaskRunner* runner, Evaluation<K>* e) {
  // Below this many samples per chunk, starting tasks costs more than it saves.
  constexpr std::size_t kMinChunk = 16384;
  int tasks = runner && runner->run ? std::min(runner->max_tasks, TaskRunner::kMaxTasks) : 1;
  tasks =
      static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(tasks, 1)),
                                             std::max<std::size_t>(samples.size() / kMinChunk, 1)));
  if (tasks <= 1) {
    accumulate<Scalar, K>(samples, n, theta, loss, e);
    return;
  }
  struct Job {
    std::span<const Vector3<Scalar>> samples;
    const Normalization<Scalar>* n;
    const Eigen::Matrix<double, 3 + K, 1>* theta;
    const Loss* loss;
    int tasks;
    std::array<Evaluation<K>, TaskRunner::kMaxTasks> partial;
  } job{samples, &n, &theta, &loss, tasks, {}};
  runner->run(
      runner->self, tasks,
      [](void* context, int i) {
        Job& j = *static_cast<Job*>(context);
        const std::size_t size = j.samples.size(), t = static_cast<std::size_t>(j.tasks);
        const std::size_t begin = size * static_cast<std::size_t>(i) / t;
        const std::size_t end = size * static_cast<std::size_t>(i + 1) / t;
        accumulate<Scalar, K>(j.samples.subspan(begin, end - begin), *j.n, *j.theta, *j.loss,
                              &j.partial[i]);
      },
      &job);
  *e = job.partial[0];
  for (int i = 1; i < tasks; ++i) {
    e->jtj += job.partial[i].jtj;
    e->jtr += job.partial[i].jtr;
    e->cost += job.partial[i].cost;
  }
}

// theta (normalised units) as a calibration in input units with F = 1: W = W_u / s, b = c + s b_n.
template <typename Scalar, int K>
Calibration<Scalar> theta_calibration(const Normalization<Scalar>& n,
                                      const Eigen::Matrix<double, 3 + K, 1>& theta) {
  const double s = static_cast<double>(n.scale);
  Calibration<Scalar> c;
  c.hard_iron = n.center + (s * theta.template head<3>()).template cast<Scalar>();
  c.soft_iron = (shape_matrix<K>(Eigen::Matrix<double, K, 1>(theta.template tail<K>())) / s)
                    .template cast<Scalar>();
  c.field_strength = Scalar(1);
  return c;
}

// The robust sigma of the residuals at theta, normalised units.
template <typename Scalar, int K>
double sigma_at(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                const Eigen::Matrix<double, 3 + K, 1>& theta) {
  return robust_sigma(samples, theta_calibration<Scalar, K>(n, theta)) /
         static_cast<double>(n.scale);
}

// How a Levenberg-Marquardt run ended: the status of its result and the rule that stopped it.
struct LoopEnd {
  FitStatus status;
  StopReason reason;
};

// The Newton decrement d = g^T (J^T J)^-1 g / 2: the cost decrease the undamped (Gauss-Newton)
// step predicts, near the minimum the decrease still available. True (with *end set) when it is
// below cost_tolerance of the cost, or when the step is shorter than standard_error_tolerance
// standard errors of the estimate: its covariance is sigma^2 (J^T J)^-1, so the step's length in
// standard errors is sqrt(delta^T J^T J delta) / sigma = sqrt(2 d) / sigma.
template <int K>
bool decrement_converged(const Evaluation<K>& cur, const Loss& loss, std::size_t samples,
                         double cost_tol, double se_tol, LoopEnd* end) {
  constexpr int N = 3 + K;
  using VecN = Eigen::Matrix<double, N, 1>;
  VecN gn;
  if (detail::solve_spd<double, N>(cur.jtj, VecN(-cur.jtr), &gn)) {
    const double decrement = -0.5 * cur.jtr.dot(gn);
    const double dof = static_cast<double>(samples) - N;
    const double var = loss.kind != RobustLoss::kNone ? loss.sigma * loss.sigma
                       : dof > 0                      ? 2.0 * cur.cost / dof
                                                      : 0.0;
    if (decrement <= cost_tol * cur.cost) {
      *end = {FitStatus::kConverged, StopReason::kPredictedDecrease};
      return true;
    }
    if (2.0 * decrement <= se_tol * se_tol * var) {
      *end = {FitStatus::kConverged, StopReason::kStandardErrorTolerance};
      return true;
    }
  }
  return false;
}

// Levenberg-Marquardt from theta with a fixed loss; theta and cur are updated to the best point.
template <typename Scalar, int K>
LoopEnd lm_iterate(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                   const Loss& loss, const MlFitOptions<Scalar>& options,
                   Eigen::Matrix<double, 3 + K, 1>* theta_io, Evaluation<K>* cur, int* iterations,
                   double* initial_cost = nullptr) {
  constexpr int N = 3 + K;
  using VecN = Eigen::Matrix<double, N, 1>;
  using MatN = Eigen::Matrix<double, N, N>;
  VecN theta = *theta_io;
  evaluate<Scalar, K>(samples, n, theta, loss, options.runner, cur);
  if (initial_cost) *initial_cost = cur->cost;
  if (!std::isfinite(cur->cost))  // start not positive definite
    return {FitStatus::kNotAnEllipsoid, StopReason::kNotRun};
  {
    VecN probe;
    if (!detail::solve_spd<double, N>(cur->jtj, VecN::Ones(), &probe))
      return {FitStatus::kDegenerate, StopReason::kNotRun};
  }
  const double step_tol = static_cast<double>(options.step_tolerance);
  const double cost_tol = static_cast<double>(options.cost_tolerance);
  const double se_tol = static_cast<double>(options.standard_error_tolerance);
  double lambda = static_cast<double>(options.initial_lambda);
  LoopEnd end{FitStatus::kMaxIterations, StopReason::kMaxIterations};
  Evaluation<K> trial;
  for (int it = 0; it < options.max_iterations; ++it) {
    if (cur->cost <= 1e-30 * static_cast<double>(samples.size())) {
      end = {FitStatus::kConverged, StopReason::kZeroCost};  // noise-free: nothing to reduce
      break;
    }
    // Stop on the Newton decrement, without the pass that would only confirm it.
    if (decrement_converged<K>(*cur, loss, samples.size(), cost_tol, se_tol, &end)) break;
    MatN a = cur->jtj;
    a.diagonal() += lambda * cur->jtj.diagonal();
    VecN delta;
    ++*iterations;
    if (!detail::solve_spd<double, N>(a, VecN(-cur->jtr), &delta)) {
      lambda *= 10;
      if (lambda > 1e16) {
        end = {FitStatus::kDegenerate, StopReason::kSingularSystem};
        break;
      }
      continue;
    }
    const VecN theta_try = theta + delta;
    evaluate<Scalar, K>(samples, n, theta_try, loss, options.runner, &trial);
    const bool small_step = delta.norm() <= step_tol * (theta.norm() + step_tol);
    if (trial.cost < cur->cost) {
      const double decrease = (cur->cost - trial.cost) / cur->cost;
      theta = theta_try;
      std::swap(*cur, trial);
      lambda = std::max(lambda / 10, 1e-15);
      if (small_step || decrease < cost_tol) {
        end = {FitStatus::kConverged,
               small_step ? StopReason::kStepTolerance : StopReason::kCostTolerance};
        break;
      }
    } else {
      if (small_step) {
        end = {FitStatus::kConverged, StopReason::kStepTolerance};  // the minimum to rounding
        break;
      }
      lambda *= 10;
      if (lambda > 1e16) {
        end = {FitStatus::kConverged, StopReason::kNoDescent};  // no direction lowers the cost
        break;
      }
    }
  }
  *theta_io = theta;
  return end;
}

// Number of samples whose |geometric residual| under c exceeds limit (input units).
template <typename Scalar>
std::size_t count_beyond(std::span<const Vector3<Scalar>> samples, const Calibration<Scalar>& c,
                         double limit) {
  std::size_t far = 0;
  for (const auto& x : samples)
    if (std::fabs(static_cast<double>(geometric_residual(c, x))) > limit) ++far;
  return far;
}

// theta = [b, w] of the initial calibration (normalised units).
template <typename Scalar, int K>
Eigen::Matrix<double, 3 + K, 1> start_theta(const Calibration<Scalar>& initial_n) {
  Eigen::Matrix<double, 3 + K, 1> theta;
  theta.template head<3>() = initial_n.hard_iron.template cast<double>();
  // W_u = W / F maps the initial ellipsoid onto the unit sphere.
  const Eigen::Matrix3d w0 =
      initial_n.soft_iron.template cast<double>() / static_cast<double>(initial_n.field_strength);
  theta.template tail<K>() = shape_params<K>(w0);
  return theta;
}

// kAuto: Cauchy when more than auto_outlier_fraction of the samples lie beyond 5 sigma at theta.
template <typename Scalar, int K>
RobustLoss resolve_auto_loss(std::span<const Vector3<Scalar>> samples,
                             const Normalization<Scalar>& n,
                             const Eigen::Matrix<double, 3 + K, 1>& theta,
                             const MlFitOptions<Scalar>& options, double sigma_robust) {
  const double nscale = static_cast<double>(n.scale);
  const auto far =
      count_beyond(samples, theta_calibration<Scalar, K>(n, theta), 5.0 * sigma_robust * nscale);
  return static_cast<double>(far) > static_cast<double>(options.auto_outlier_fraction) *
                                        static_cast<double>(samples.size())
             ? RobustLoss::kCauchy
             : RobustLoss::kNone;
}

// The summary takes the status and the stop reason of the run whose result it reports.
template <typename Scalar>
void take_end(MlFitSummary<Scalar>* s, const LoopEnd& end) {
  s->status = end.status;
  s->stop_reason = end.reason;
}

// The robust fit: Levenberg-Marquardt with the loss at scale sigma_robust, re-estimated at each
// solution until it settles (at most kRounds fits). False when its failure is the summary's result.
template <typename Scalar, int K>
bool robust_rounds(std::span<const Vector3<Scalar>> samples, const Normalization<Scalar>& n,
                   const MlFitOptions<Scalar>& options, Loss* loss_io, double* sigma_io,
                   Eigen::Matrix<double, 3 + K, 1>* theta_io, Evaluation<K>* cur_io,
                   MlFitSummary<Scalar>* s_io) {
  using VecN = Eigen::Matrix<double, 3 + K, 1>;
  Loss& loss = *loss_io;
  double& sigma_robust = *sigma_io;
  VecN& theta = *theta_io;
  Evaluation<K>& cur = *cur_io;
  MlFitSummary<Scalar>& s = *s_io;
  const double nscale = static_cast<double>(n.scale);
  const double scale2 = nscale * nscale;
  const double tuning = options.loss_tuning > 0           ? static_cast<double>(options.loss_tuning)
                        : loss.kind == RobustLoss::kHuber ? 1.345
                                                          : 2.3849;
  const bool fixed_scale = options.loss_scale > 0;
  if (fixed_scale) sigma_robust = static_cast<double>(options.loss_scale) / nscale;
  constexpr int kRounds = 6;
  bool any = false;
  for (int round = 0; round < kRounds; ++round) {
    loss.t = tuning * sigma_robust;
    loss.sigma = sigma_robust;
    VecN theta_try = theta;
    Evaluation<K> e;
    double c0 = 0;
    const LoopEnd end =
        lm_iterate<Scalar, K>(samples, n, loss, options, &theta_try, &e, &s.iterations, &c0);
    if (!usable(end.status)) {
      if (!any && options.loss != RobustLoss::kAuto) {
        take_end(&s, end);
        return false;
      }
      break;  // keep the last usable solution
    }
    if (!any && options.loss != RobustLoss::kAuto)
      s.initial_cost = static_cast<Scalar>(c0 * scale2);
    any = true;
    theta = theta_try;
    cur = e;
    take_end(&s, end);
    if (fixed_scale) break;
    const double next = sigma_at<Scalar, K>(samples, n, theta);
    const bool settled = std::fabs(next - sigma_robust) <= 0.01 * sigma_robust;
    sigma_robust = std::max(next, 1e-12);
    if (settled) break;
  }
  s.loss_scale = static_cast<Scalar>(sigma_robust * nscale);
  s.rejection_threshold =
      static_cast<Scalar>(static_cast<double>(options.rejection_sigmas) * sigma_robust * nscale);
  if (!any) loss.kind = RobustLoss::kNone;
  s.loss = loss.kind;
  return true;
}

// Fills u from the evaluation at the solution (normalised units, shape matrix w).
template <typename Scalar, int K>
void fill_uncertainty(const Evaluation<K>& cur, std::size_t samples, const Loss& loss,
                      double sigma_robust, double nscale, const Eigen::Matrix3d& w, ModelKind model,
                      MlUncertainty<Scalar>* u_out) {
  constexpr int N = 3 + K;
  using MatN = Eigen::Matrix<double, N, N>;
  MlUncertainty<Scalar>& u = *u_out;
  // Uncertainty: cov(theta) = sigma^2 (J^T W J)^-1 at the solution (normalised units), with sigma
  // the residual standard deviation sqrt(sum r^2 / (N - p)), or the robust scale when a robust
  // loss was used. Mapped to input units: b = c + s b_n, W_u = W_u,n / s (docs/model.md).
  const double dof = static_cast<double>(samples) - N;
  const double sigma_n = loss.kind != RobustLoss::kNone ? sigma_robust
                         : dof > 0                      ? std::sqrt(2.0 * cur.cost / dof)
                                                        : 0.0;
  MatN inv;
  {
    Eigen::LDLT<MatN> ldlt(cur.jtj);
    if (ldlt.info() == Eigen::Success && ldlt.isPositive() && dof > 0) {
      inv = ldlt.solve(MatN::Identity());
      u.valid = inv.allFinite();
    }
  }
  u.noise_sigma = static_cast<Scalar>(sigma_n * nscale);
  u.parameters = N;
  u.model = model;
  if (!u.valid) return;
  // theta in input units = D(s) theta_n (ml_parametrization.hpp).
  const Eigen::Matrix<double, N, 1> d = detail::unit_scale(N, nscale).template head<N>();
  const MatN cov = sigma_n * sigma_n * d.asDiagonal() * inv * d.asDiagonal();
  u.covariance.setZero();
  u.covariance.template topLeftCorner<N, N>() = cov.template cast<Scalar>();
  u.hard_iron_covariance = cov.template topLeftCorner<3, 3>().template cast<Scalar>();
  u.hard_iron_sigma = cov.diagonal().template head<3>().cwiseSqrt().template cast<Scalar>();
  // W = W_u / det(W_u)^(1/3): its derivative over w (ml_parametrization.hpp).
  const Eigen::Matrix<double, 9, K> g = detail::unit_determinant_jacobian<K>(w);
  const Eigen::Matrix<double, K, K> cov_w_n =
      sigma_n * sigma_n * inv.template bottomRightCorner<K, K>();
  const Eigen::Matrix<double, 9, 1> var_w = (g * cov_w_n * g.transpose()).diagonal();
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r)
      u.soft_iron_sigma(r, c) = static_cast<Scalar>(std::sqrt(std::max(var_w(3 * c + r), 0.0)));
}

template <typename Scalar, int K>
MlFitSummary<Scalar> levenberg_marquardt(std::span<const Vector3<Scalar>> samples,
                                         const Normalization<Scalar>& n,
                                         const Calibration<Scalar>& initial_n,
                                         const MlFitOptions<Scalar>& options, ModelKind model) {
  constexpr int N = 3 + K;
  using VecN = Eigen::Matrix<double, N, 1>;
  MlFitSummary<Scalar> s;
  s.samples = samples.size();
  const double nscale = static_cast<double>(n.scale);
  const double scale2 = nscale * nscale;

  VecN theta = start_theta<Scalar, K>(initial_n);

  Evaluation<K> cur;
  // A least-squares run from theta; false when its result cannot be used.
  const auto least_squares = [&]() {
    double initial_cost = 0;
    take_end(&s, lm_iterate<Scalar, K>(samples, n, Loss{}, options, &theta, &cur, &s.iterations,
                                       &initial_cost));
    s.initial_cost = static_cast<Scalar>(initial_cost * scale2);
    return usable(s.status);
  };
  // Least squares first, unless a robust loss is asked for outright (its start is then robust:
  // fit_ml's trimmed algebraic fit).
  if (options.loss == RobustLoss::kNone || options.loss == RobustLoss::kAuto) {
    if (!least_squares()) return s;
  }

  // The robust loss: its scale is 1.4826 median |r| at the start unless given, re-estimated at
  // each solution until it settles (at most kRounds fits), so that a start pulled away by the
  // outliers does not fix a scale that is too large.
  Loss loss;
  loss.kind = options.loss;
  double sigma_robust =
      options.loss == RobustLoss::kNone ? 0.0 : sigma_at<Scalar, K>(samples, n, theta);
  if (options.loss == RobustLoss::kAuto)
    loss.kind = resolve_auto_loss<Scalar, K>(samples, n, theta, options, sigma_robust);
  s.loss = loss.kind;
  if (loss.kind != RobustLoss::kNone && sigma_robust > 1e-12) {
    if (!robust_rounds<Scalar, K>(samples, n, options, &loss, &sigma_robust, &theta, &cur, &s))
      return s;
  } else {
    loss.kind = RobustLoss::kNone;
    s.loss = loss.kind;
    if (options.loss == RobustLoss::kHuber || options.loss == RobustLoss::kCauchy) {
      // A robust loss was asked for, but the residuals are zero to rounding at the start
      // (noise-free data): nothing to down-weight; least squares from here.
      if (!least_squares()) return s;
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

  fill_uncertainty<Scalar, K>(cur, samples.size(), loss, sigma_robust, nscale, w, model,
                              &s.uncertainty);
  return s;
}

// The second stage of a fit with start_samples: Levenberg-Marquardt on all samples from the
// subset's solution, with its loss (kAuto resolved there) and its scale held.
template <typename Scalar>
MlFitSummary<Scalar> refine_ml_from(std::span<const Vector3<Scalar>> samples,
                                    const MlFitSummary<Scalar>& first,
                                    const MlFitOptions<Scalar>& options) {
  MlFitOptions<Scalar> o = options;
  o.start_samples = {};
  o.loss = first.loss;  // kAuto resolved on the subset
  if (first.loss != RobustLoss::kNone && !(options.loss_scale > 0)) o.loss_scale = first.loss_scale;
  MlFitSummary<Scalar> s = refine_ml(samples, first.calibration, o);
  s.iterations += first.iterations;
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
  if (!options.start_samples.empty()) {
    MlFitOptions<Scalar> o = options;
    o.start_samples = {};
    const MlFitSummary<Scalar> first = refine_ml(options.start_samples, initial, o);
    if (usable(first.status)) {
      MlFitSummary<Scalar> all = refine_ml_from(samples, first, options);
      if (usable(all.status)) return all;
    }
    return refine_ml(samples, initial, o);
  }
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
      return levenberg_marquardt<Scalar, detail::shape_count(ModelKind::kOffset)>(
          samples, n, initial_n, options, options.model);
    case ModelKind::kDiagonal:
      return levenberg_marquardt<Scalar, detail::shape_count(ModelKind::kDiagonal)>(
          samples, n, initial_n, options, options.model);
    case ModelKind::kFull:
      return levenberg_marquardt<Scalar, detail::shape_count(ModelKind::kFull)>(
          samples, n, initial_n, options, options.model);
    case ModelKind::kOffset2d:  // planar data: circle_fit.hpp, not this fit
      s.status = FitStatus::kDegenerate;
      return s;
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
  if (!options.start_samples.empty()) {
    MlFitOptions<Scalar> o = options;
    o.start_samples = {};
    const MlFitSummary<Scalar> first = fit_ml(options.start_samples, o);
    if (usable(first.status)) {
      MlFitSummary<Scalar> all = refine_ml_from(samples, first, options);
      if (usable(all.status)) return all;
    }
    return fit_ml(samples, o);
  }
  const EllipsoidFitSummary<Scalar> e =
      options.model != ModelKind::kOffset || options.loss != RobustLoss::kNone
          ? fit_ellipsoid(samples)
          : EllipsoidFitSummary<Scalar>{};
  if (usable(e.status) && options.loss != RobustLoss::kNone) {
    // A robust start: refit the algebraic ellipsoid to the samples within 3 robust sigma of the
    // previous reference until sigma settles. Bursts far off the ellipsoid drag the plain algebraic
    // fit (and the least-squares solution from it) by up to the field's size; trimming drops
    // them after a round or two.
    // The first reference is the median sphere (robust_scale.hpp), not the plain algebraic fit,
    // which the outliers may have pulled anywhere.
    Calibration<Scalar> start = median_sphere(samples);
    double sigma = robust_sigma(samples, start);
    for (int round = 0; round < 10 && sigma > 0; ++round) {
      const auto t = fit_ellipsoid_trimmed(samples, start, static_cast<Scalar>(3.0 * sigma));
      if (!usable(t.status)) break;
      const double next = robust_sigma(samples, t.calibration);
      start = t.calibration;
      const bool settled = std::fabs(next - sigma) <= 0.01 * sigma;
      sigma = next;
      if (settled) break;
    }
    MlFitOptions<Scalar> o = options;
    if (options.loss == RobustLoss::kAuto) {
      // Cauchy when more samples lie beyond 5 sigma of the trimmed start than Gaussian noise
      // gives (5.7e-7 of them): more than auto_outlier_fraction; else plain least squares.
      const bool contaminated =
          static_cast<double>(count_beyond(samples, start, 5.0 * sigma)) >
          static_cast<double>(options.auto_outlier_fraction) * static_cast<double>(samples.size());
      o.loss = contaminated ? RobustLoss::kCauchy : RobustLoss::kNone;
      if (!contaminated) start = e.calibration;
    }
    return refine_ml(samples, start, o);
  }
  if (usable(e.status) && options.model != ModelKind::kOffset)
    return refine_ml(samples, e.calibration, options);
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
