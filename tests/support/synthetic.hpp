// Synthetic magnetometer data with known truth, for the tests.
//
// Truth: m_raw = b + W^-1 (F d) + noise, with d the unit direction of the field in the body frame,
// W symmetric positive definite with det(W) = 1, so that m_cal = W (m_raw - b) has |m_cal| = F.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

#include "magcal/core/calibration.hpp"
#include "poses.hpp"

namespace magcal::test {

using core::Calibration;
using core::ModelKind;

inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> nd;
  Eigen::Quaterniond q(nd(rng), nd(rng), nd(rng), nd(rng));
  return q.normalized().toRotationMatrix();
}

/// Unit vector uniformly distributed on the sphere.
inline Eigen::Vector3d random_direction(std::mt19937_64& rng) {
  std::normal_distribution<double> nd;
  Eigen::Vector3d v(nd(rng), nd(rng), nd(rng));
  return v.normalized();
}

/// A truth calibration: hard iron of norm `offset_ratio * F` in a random direction; soft iron of
/// the given kind whose semi-axes ratio is at most `axis_ratio`; det(W) = 1.
inline Calibration<double> random_truth(std::mt19937_64& rng, ModelKind kind, double field,
                                        double offset_ratio, double axis_ratio) {
  std::uniform_real_distribution<double> ud(0.0, 1.0);
  Calibration<double> c;
  c.model = kind;
  c.field_strength = field;
  c.hard_iron = random_direction(rng) * offset_ratio * field;
  Eigen::Vector3d ev(1.0, axis_ratio, 1.0 + (axis_ratio - 1.0) * ud(rng));
  if (kind == ModelKind::kOffset) ev.setOnes();
  const Eigen::Matrix3d q =
      kind == ModelKind::kFull ? random_rotation(rng) : Eigen::Matrix3d::Identity();
  c.soft_iron = q * ev.asDiagonal() * q.transpose();
  c.soft_iron /= std::cbrt(c.soft_iron.determinant());
  return c;
}

/// Raw sample for a body-frame field direction d (unit) under the truth calibration.
inline Eigen::Vector3d raw_sample(const Calibration<double>& truth, const Eigen::Vector3d& d) {
  return truth.hard_iron + truth.soft_iron.inverse() * (truth.field_strength * d);
}

/// Field directions in the body frame of a device whose roll and pitch stay within +-cap_deg while
/// its yaw is uniform, in a field of inclination dip_deg (NED: field = (cos I, 0, sin I)).
inline Eigen::Vector3d capped_direction(std::mt19937_64& rng, double cap_deg, double dip_deg) {
  constexpr double kDeg = M_PI / 180.0;
  std::uniform_real_distribution<double> yaw(0.0, 2 * M_PI), tilt(-cap_deg * kDeg, cap_deg * kDeg);
  const Eigen::Vector3d field_ned(std::cos(dip_deg * kDeg), 0.0, std::sin(dip_deg * kDeg));
  // Drawn roll first, yaw last: the order GCC gave these draws when they were arguments of one
  // expression, so that the seeded samples stay what they were.
  const double roll = tilt(rng), pitch = tilt(rng), psi = yaw(rng);
  return r_world_body(psi, pitch, roll).transpose() * field_ned;
}

enum class Coverage { kTumble, kCapped45 };

/// N samples under `truth` with isotropic Gaussian noise of std `noise` per axis (input units).
inline std::vector<Eigen::Vector3d> make_samples(const Calibration<double>& truth, int n,
                                                 double noise, std::mt19937_64& rng,
                                                 Coverage coverage = Coverage::kTumble) {
  std::normal_distribution<double> nd;
  std::vector<Eigen::Vector3d> out;
  out.reserve(n);
  for (int i = 0; i < n; ++i) {
    const Eigen::Vector3d d =
        coverage == Coverage::kTumble ? random_direction(rng) : capped_direction(rng, 45.0, 60.0);
    out.push_back(raw_sample(truth, d) + noise * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  return out;
}

/// Relative error of a matrix or vector estimate: |est - truth| / |truth|.
template <typename A, typename B>
double rel_err(const A& est, const B& truth) {
  return (est - truth).norm() / truth.norm();
}

/// Hard-iron error of an estimate relative to the field: |b - b_true| / F_true.
inline double hard_iron_err(const Calibration<double>& est, const Calibration<double>& truth) {
  return (est.hard_iron - truth.hard_iron).norm() / truth.field_strength;
}

}  // namespace magcal::test
