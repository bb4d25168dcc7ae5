#include "magcal/core/alignment.hpp"

#include <Eigen/Geometry>
#include <cmath>

#include "linear_solve.hpp"

namespace magcal::core {
namespace {

constexpr double kRadToDeg = 57.29577951308232;

// Cost, and the spread of the per-sample dip, for rotation r; s = mean of (r u_i) . d_i.
struct Score {
  double cost = 0, mean = 0, std_dev = 0;
  std::size_t used = 0;
};

Score score(std::span<const Vector3<double>> m, std::span<const Vector3<double>> f,
            const Matrix3<double>& r) {
  double sum = 0, sum_sq = 0, sum_dip = 0, sum_dip_sq = 0;
  std::size_t n = 0;
  for (std::size_t i = 0; i < m.size(); ++i) {
    const double nm = m[i].norm(), nf = f[i].norm();
    if (!(nm > 0) || !(nf > 0)) continue;
    const double c = (r * m[i]).dot(-f[i]) / (nm * nf);
    const double dip = std::asin(std::fmax(-1.0, std::fmin(1.0, c))) * kRadToDeg;
    sum += c;
    sum_sq += c * c;
    sum_dip += dip;
    sum_dip_sq += dip * dip;
    ++n;
  }
  Score s;
  s.used = n;
  if (n == 0) return s;
  s.mean = sum / static_cast<double>(n);
  s.cost = sum_sq - static_cast<double>(n) * s.mean * s.mean;
  const double mean_dip = sum_dip / static_cast<double>(n);
  s.std_dev = std::sqrt(std::fmax(0.0, sum_dip_sq / static_cast<double>(n) - mean_dip * mean_dip));
  return s;
}

}  // namespace

AlignmentResult fit_alignment(std::span<const Vector3<double>> m_cal,
                              std::span<const Vector3<double>> f_accel,
                              const AlignmentOptions& options) {
  AlignmentResult out;
  out.samples = m_cal.size();
  if (m_cal.size() != f_accel.size()) {
    out.status = FitStatus::kDegenerate;
    return out;
  }
  if (m_cal.size() < 10) return out;
  for (std::size_t i = 0; i < m_cal.size(); ++i)
    if (!m_cal[i].allFinite() || !f_accel[i].allFinite()) {
      out.status = FitStatus::kNonFinite;
      return out;
    }
  out.dip_std_identity_deg = score(m_cal, f_accel, Matrix3<double>::Identity()).std_dev;

  // Start: the best of the 24 proper signed permutations.
  Matrix3<double> r = Matrix3<double>::Identity();
  double best = score(m_cal, f_accel, r).cost;
  const int perms[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
  for (const auto& p : perms)
    for (int signs = 0; signs < 8; ++signs) {
      Matrix3<double> c = Matrix3<double>::Zero();
      for (int row = 0; row < 3; ++row) c(row, p[row]) = (signs >> row) & 1 ? -1.0 : 1.0;
      if (c.determinant() < 0) continue;
      const double cost = score(m_cal, f_accel, c).cost;
      if (cost < best) {
        best = cost;
        r = c;
      }
    }

  out.r_axis_aligned = r;
  out.status = FitStatus::kMaxIterations;
  out.stop_reason = StopReason::kMaxIterations;
  // Residuals in angle, not in the dot product: the variance of sin(dip) can be made small by
  // pushing every dip towards 90 degrees, where the sine is flat; angles have no such attractor.
  double phi0 = std::acos(std::fmax(-1.0, std::fmin(1.0, -score(m_cal, f_accel, r).mean)));
  for (int it = 0; it < options.max_iterations; ++it) {
    Eigen::Matrix4d h = Eigen::Matrix4d::Zero();
    Eigen::Vector4d g = Eigen::Vector4d::Zero();
    for (std::size_t i = 0; i < m_cal.size(); ++i) {
      const double nm = m_cal[i].norm(), nf = f_accel[i].norm();
      if (!(nm > 0) || !(nf > 0)) continue;
      // phi = angle between the field and "up" (90 deg + dip): acos(u . up), up = f / |f|.
      const Vector3<double> u = r * m_cal[i] / nm, up = f_accel[i] / nf;
      const double c = std::fmax(-1.0, std::fmin(1.0, u.dot(up)));
      const double sin_phi = std::sqrt(1.0 - c * c);
      if (!(sin_phi > 1e-9)) continue;  // field along gravity: no information here
      Eigen::Vector4d j;
      j << -u.cross(up) / sin_phi, -1.0;  // d(u . up) = delta . (u x up); dphi = -dc / sin(phi)
      const double res = std::acos(c) - phi0;
      h.noalias() += j * j.transpose();
      g += j * res;
    }
    Eigen::Vector4d delta;
    if (!detail::solve_spd<double, 4>(h, Eigen::Vector4d(-g), &delta)) {
      out.status = FitStatus::kDegenerate;  // too little variety of attitude
      out.stop_reason = StopReason::kSingularSystem;
      return out;
    }
    const Vector3<double> w = delta.head<3>();
    const double angle = w.norm();
    if (angle > 0) r = Eigen::AngleAxisd(angle, w / angle).toRotationMatrix() * r;
    phi0 += delta(3);
    out.iterations = it + 1;
    if (delta.norm() < options.step_tolerance) {
      out.status = FitStatus::kConverged;
      out.stop_reason = StopReason::kStepTolerance;
      break;
    }
  }
  // Re-orthonormalise against accumulated rounding.
  Eigen::JacobiSVD<Matrix3<double>> svd(r, Eigen::ComputeFullU | Eigen::ComputeFullV);
  r = svd.matrixU() * svd.matrixV().transpose();
  const Score final_score = score(m_cal, f_accel, r);
  out.r_accel_mag = r;
  out.dip_deg = std::asin(std::fmax(-1.0, std::fmin(1.0, final_score.mean))) * kRadToDeg;
  out.dip_std_deg = final_score.std_dev;
  return out;
}

}  // namespace magcal::core
