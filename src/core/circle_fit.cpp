#include "magcal/core/circle_fit.hpp"

#include <array>
#include <cmath>

#include "linear_solve.hpp"
#include "magcal/core/geometry.hpp"

namespace magcal::core {
namespace {

// Plane coordinates of a sample, scaled by 1 / spread(0) so that the fit works near unit size.
struct Plane {
  Eigen::Vector3d mean, a1, a2, a3;
  double scale;
  template <typename Scalar>
  Eigen::Vector2d coords(const Vector3<Scalar>& x) const {
    const Eigen::Vector3d d = x.template cast<double>() - mean;
    return Eigen::Vector2d(a1.dot(d), a2.dot(d)) / scale;
  }
};

template <typename Scalar>
double geometric_cost(std::span<const Vector3<Scalar>> samples, const Plane& pl,
                      const Eigen::Vector3d& t) {
  double cost = 0;
  for (const auto& x : samples) {
    const double r = (pl.coords(x) - t.head<2>()).norm() - t(2);
    cost += r * r;
  }
  return cost;
}

// Kasa: |p|^2 = 2 c . p + k, linear least squares in (c, k); false when singular.
template <typename Scalar>
bool kasa_fit(std::span<const Vector3<Scalar>> samples, const Plane& pl, Eigen::Vector3d* k) {
  Eigen::Matrix3d ata = Eigen::Matrix3d::Zero();
  Eigen::Vector3d atb = Eigen::Vector3d::Zero();
  for (const auto& x : samples) {
    const Eigen::Vector2d p = pl.coords(x);
    const Eigen::Vector3d row(2 * p.x(), 2 * p.y(), 1.0);
    ata.noalias() += row * row.transpose();
    atb += row * p.squaredNorm();
  }
  return detail::solve_spd<double, 3>(ata, atb, k);
}

// J^T J and J^T r of r_i = |p_i - c| - R at t = [c, R].
template <typename Scalar>
void circle_normal_equations(std::span<const Vector3<Scalar>> samples, const Plane& pl,
                             const Eigen::Vector3d& t, Eigen::Matrix3d* jtj_out,
                             Eigen::Vector3d* jtr_out) {
  Eigen::Matrix3d& jtj = *jtj_out;
  Eigen::Vector3d& jtr = *jtr_out;
  jtj.setZero();
  jtr.setZero();
  for (const auto& x : samples) {
    const Eigen::Vector2d d = pl.coords(x) - t.head<2>();
    const double nd = d.norm();
    if (!(nd > 0)) continue;
    const Eigen::Vector3d j(-d.x() / nd, -d.y() / nd, -1.0);
    jtj.noalias() += j * j.transpose();
    jtr += j * (nd - t(2));
  }
}

// How many of 36 azimuth sectors around the centre t hold a sample; adds the squared distances
// from the plane to *out_of_plane.
template <typename Scalar>
int sectors_hit(std::span<const Vector3<Scalar>> samples, const Plane& pl, const Eigen::Vector3d& t,
                double* out_of_plane) {
  std::array<bool, 36> sector{};
  for (const auto& x : samples) {
    const Eigen::Vector3d d = x.template cast<double>() - pl.mean;
    *out_of_plane += pl.a3.dot(d) * pl.a3.dot(d);
    const Eigen::Vector2d p = pl.coords(x) - t.head<2>();
    double az = std::atan2(p.y(), p.x()) + 3.14159265358979323846;  // [0, 2 pi]
    int k36 = static_cast<int>(az / (2 * 3.14159265358979323846) * 36);
    sector[static_cast<std::size_t>(k36 >= 36 ? 35 : k36)] = true;
  }
  int hit = 0;
  for (bool b : sector) hit += b ? 1 : 0;
  return hit;
}

}  // namespace

template <typename Scalar>
CircleFitSummary<Scalar> fit_circle(std::span<const Vector3<Scalar>> samples,
                                    const CircleFitOptions<Scalar>& options) {
  CircleFitSummary<Scalar> s;
  s.samples = samples.size();
  if (samples.size() < 4) return s;
  const SampleGeometry g = sample_geometry(samples);
  if (!g.finite) {
    s.status = FitStatus::kNonFinite;
    return s;
  }
  if (!(g.spread(1) > 1e-12 * (g.spread(0) + g.mean.norm())) || !(g.spread(0) > 0)) {
    s.status = FitStatus::kDegenerate;  // one point or one line: no circle
    return s;
  }
  const Plane pl{g.mean, g.axes.col(0), g.axes.col(1), g.axes.col(2), g.spread(0)};

  // Kasa: |p|^2 = 2 c . p + k, linear least squares in (c, k); R^2 = k + |c|^2.
  Eigen::Vector3d k;
  if (!kasa_fit(samples, pl, &k)) {
    s.status = FitStatus::kDegenerate;
    return s;
  }
  Eigen::Vector3d t(k(0), k(1), std::sqrt(std::max(k(2) + k.head<2>().squaredNorm(), 0.0)));

  // Gauss-Newton on r_i = |p_i - c| - R: dr/dc = -(p - c) / |p - c|, dr/dR = -1.
  double cost = geometric_cost(samples, pl, t);
  s.status = FitStatus::kMaxIterations;
  s.stop_reason = StopReason::kMaxIterations;
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix3d jtj;
    Eigen::Vector3d jtr;
    circle_normal_equations(samples, pl, t, &jtj, &jtr);
    Eigen::Vector3d delta;
    s.iterations = it + 1;
    if (!detail::solve_spd<double, 3>(jtj, Eigen::Vector3d(-jtr), &delta)) {
      s.status = FitStatus::kDegenerate;
      s.stop_reason = StopReason::kSingularSystem;
      return s;
    }
    double step = 1.0, trial = 0;
    for (int h = 0; h < 30; ++h, step *= 0.5) {
      trial = geometric_cost(samples, pl, t + step * delta);
      if (trial <= cost) break;
    }
    if (!(trial <= cost)) {
      s.status = FitStatus::kConverged;  // no step lowers the cost: at the minimum to rounding
      s.stop_reason = StopReason::kNoDescent;
      break;
    }
    t += step * delta;
    cost = trial;
    if ((step * delta).norm() <= static_cast<double>(options.step_tolerance) * (t(2) + 1e-300)) {
      s.status = FitStatus::kConverged;
      s.stop_reason = StopReason::kStepTolerance;
      break;
    }
  }
  if (!t.allFinite() || !(t(2) > 0)) {
    s.status = FitStatus::kNonFinite;
    return s;
  }

  double out_of_plane = 0;
  const int hit = sectors_hit(samples, pl, t, &out_of_plane);
  const double n = static_cast<double>(samples.size());
  const Eigen::Vector3d centre = pl.mean + pl.scale * (t(0) * pl.a1 + t(1) * pl.a2);
  s.centre = centre.cast<Scalar>();
  s.normal = pl.a3.cast<Scalar>();
  s.radius = static_cast<Scalar>(pl.scale * t(2));
  s.residual_rms = static_cast<Scalar>(pl.scale * std::sqrt(cost / n));
  s.out_of_plane_rms = static_cast<Scalar>(std::sqrt(out_of_plane / n));
  s.angle_coverage_percent = static_cast<Scalar>(100.0 * hit / 36.0);
  s.calibration.hard_iron = s.centre;
  s.calibration.soft_iron.setIdentity();
  s.calibration.field_strength = s.radius;
  s.calibration.model = ModelKind::kOffset2d;
  return s;
}

template CircleFitSummary<float> fit_circle(std::span<const Vector3<float>>,
                                            const CircleFitOptions<float>&);
template CircleFitSummary<double> fit_circle(std::span<const Vector3<double>>,
                                             const CircleFitOptions<double>&);

}  // namespace magcal::core
