// cases.hpp - the inputs of the on-target comparison, generated identically on the host and on
// the Cortex-M4F (tests/target/core_on_target.cpp, tests/target/host_reference.cpp).
//
// Every number comes from a 32-bit linear congruential generator (integer arithmetic only, the
// same on both machines) and is rounded to float before use, so that the target's float run and
// the host's double reference see bit-identical samples. The transcendental functions of the
// generator (sqrt, sin, cos in double) may differ in the last bit between newlib and glibc; a
// sample is then rounded to the same float all but never, and a one-ulp difference of a float
// input is far inside the tolerances (host_reference.cpp).
#pragma once

#include <cmath>
#include <cstdint>

#include "magcal/core/types.hpp"

namespace magcal::target {

/// Samples of the distortion case: a full-sphere tumble in a field of F = 50 (uT) with hard iron
/// b = (120, -45, 60) and a full soft iron (axes 1.15, 0.9, 1.0 with off-diagonals), Gaussian-like
/// noise of 0.25 uT (sum of four uniforms).
inline constexpr int kSamples = 300;
inline constexpr double kField = 50.0;
inline constexpr double kHardIron[3] = {120.0, -45.0, 60.0};
/// The distortion A with m_raw = A m_true + b (its inverse is the soft iron W up to scale).
inline constexpr double kDistortion[3][3] = {
    {1.15, 0.06, -0.03}, {0.06, 0.90, 0.04}, {-0.03, 0.04, 1.00}};
inline constexpr double kNoise = 0.25;

class Lcg {
 public:
  explicit Lcg(std::uint32_t seed) : state_(seed) {}
  /// Uniform in [0, 1), 24 bits.
  double uniform() {
    state_ = state_ * 1664525u + 1013904223u;
    return static_cast<double>(state_ >> 8) / 16777216.0;
  }
  /// Zero mean, unit variance (Irwin-Hall with four terms).
  double normal() {
    return (uniform() + uniform() + uniform() + uniform() - 2.0) * 1.7320508075688772;
  }

 private:
  std::uint32_t state_;
};

/// The samples of the distortion case one at a time, rounded to float (as Scalar).
class TumbleStream {
 public:
  explicit TumbleStream(std::uint32_t seed = 12345u) : lcg_(seed) {}
  template <typename Scalar>
  core::Vector3<Scalar> next() {
    constexpr double kTwoPi = 6.283185307179586;
    const double z = 2.0 * lcg_.uniform() - 1.0;
    const double phi = kTwoPi * lcg_.uniform();
    const double r = std::sqrt(1.0 - z * z);
    const double u[3] = {kField * r * std::cos(phi), kField * r * std::sin(phi), kField * z};
    core::Vector3<Scalar> out;
    for (int k = 0; k < 3; ++k) {
      double v = kHardIron[k] + kNoise * lcg_.normal();
      for (int j = 0; j < 3; ++j) v += kDistortion[k][j] * u[j];
      out[k] = static_cast<Scalar>(static_cast<float>(v));
    }
    return out;
  }

 private:
  Lcg lcg_;
};

/// The first `count` samples of TumbleStream(seed).
template <typename Scalar>
void make_samples(core::Vector3<Scalar>* out, int count, std::uint32_t seed = 12345u) {
  TumbleStream stream(seed);
  for (int i = 0; i < count; ++i) out[i] = stream.next<Scalar>();
}

/// The calibrator's stream: samples at 100 Hz (time stamps i * 10 ms).
inline constexpr int kStreamSamples = 3000;
inline constexpr std::uint32_t kStreamSeed = 777u;

/// Poses of the heading case: yaw, pitch, roll (degrees) in a field of dip 60 degrees.
struct Pose {
  double yaw_deg, pitch_deg, roll_deg;
};
inline constexpr int kPoses = 6;
inline constexpr Pose kPosesDeg[kPoses] = {{0, 0, 0},      {90, 10, 20},   {200, -30, 15},
                                           {315, 45, -40}, {47, -75, 170}, {133, 5, -5}};

/// The calibrated field and the specific force seen in the NED body frame at `pose` (field 50 at
/// dip 60, g = 9.80665), rounded to float (docs/conventions.md: v_body = R^T v_world with
/// R = Rz(yaw) Ry(pitch) Rx(roll)).
template <typename Scalar>
void make_pose(const Pose& pose, core::Vector3<Scalar>* m_body, core::Vector3<Scalar>* f_body) {
  constexpr double kDeg = 0.017453292519943295;
  const double cy = std::cos(pose.yaw_deg * kDeg), sy = std::sin(pose.yaw_deg * kDeg);
  const double cp = std::cos(pose.pitch_deg * kDeg), sp = std::sin(pose.pitch_deg * kDeg);
  const double cr = std::cos(pose.roll_deg * kDeg), sr = std::sin(pose.roll_deg * kDeg);
  // R = Rz Ry Rx, row-major.
  const double r[3][3] = {{cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr},
                          {sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr},
                          {-sp, cp * sr, cp * cr}};
  const double m_world[3] = {50.0 * 0.5, 0.0, 50.0 * 0.8660254037844386};
  const double f_world[3] = {0.0, 0.0, -9.80665};
  for (int k = 0; k < 3; ++k) {
    double m = 0, f = 0;
    for (int j = 0; j < 3; ++j) {
      m += r[j][k] * m_world[j];  // R^T
      f += r[j][k] * f_world[j];
    }
    (*m_body)[k] = static_cast<Scalar>(static_cast<float>(m));
    (*f_body)[k] = static_cast<Scalar>(static_cast<float>(f));
  }
}

/// The orientation filter's case: kAhrsUpdates updates at 100 Hz of gyroscope, accelerometer and
/// magnetometer, the sensor turning at a body rate that varies smoothly (up to about 60 deg/s on
/// every axis) from the world's orientation (identity, ENU), in a field of 50 (uT) at dip 60
/// degrees, g = 9.80665, with a constant gyroscope bias and noise (sums of four uniforms). The true
/// q_world_sensor is integrated in double as the filter does (rate held over each interval).
inline constexpr int kAhrsUpdates = 500;
inline constexpr double kAhrsDt = 0.01;
inline constexpr std::uint32_t kAhrsSeed = 4242u;

class AhrsStream {
 public:
  explicit AhrsStream(std::uint32_t seed = kAhrsSeed) : lcg_(seed) {}
  /// The next samples (rounded to float, as Scalar), and the true orientation after the gyroscope
  /// sample's interval (w, x, y, z), at which the accelerometer and magnetometer are sampled.
  template <typename Scalar>
  void next(core::Vector3<Scalar>* gyro, core::Vector3<Scalar>* accel, core::Vector3<Scalar>* mag) {
    const double t = kAhrsDt * step_++;
    const double w[3] = {0.9 * std::sin(0.7 * t), 0.8 * std::cos(0.45 * t),
                         0.6 + 0.4 * std::sin(0.3 * t)};
    // q <- q * exp(w dt / 2)
    const double wn = std::sqrt(w[0] * w[0] + w[1] * w[1] + w[2] * w[2]);
    const double half = 0.5 * wn * kAhrsDt;
    const double c = std::cos(half), sn = std::sin(half) / wn;
    const double d[4] = {c, w[0] * sn, w[1] * sn, w[2] * sn};
    const double a[4] = {q_[0], q_[1], q_[2], q_[3]};
    q_[0] = a[0] * d[0] - a[1] * d[1] - a[2] * d[2] - a[3] * d[3];
    q_[1] = a[0] * d[1] + a[1] * d[0] + a[2] * d[3] - a[3] * d[2];
    q_[2] = a[0] * d[2] - a[1] * d[3] + a[2] * d[0] + a[3] * d[1];
    q_[3] = a[0] * d[3] + a[1] * d[2] - a[2] * d[1] + a[3] * d[0];
    const double n = std::sqrt(q_[0] * q_[0] + q_[1] * q_[1] + q_[2] * q_[2] + q_[3] * q_[3]);
    for (double& v : q_) v /= n;
    // R = R(q), v_sensor = R^T v_world
    const double qw = q_[0], qx = q_[1], qy = q_[2], qz = q_[3];
    const double r[3][3] = {
        {1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy - qw * qz), 2 * (qx * qz + qw * qy)},
        {2 * (qx * qy + qw * qz), 1 - 2 * (qx * qx + qz * qz), 2 * (qy * qz - qw * qx)},
        {2 * (qx * qz - qw * qy), 2 * (qy * qz + qw * qx), 1 - 2 * (qx * qx + qy * qy)}};
    const double f_world[3] = {0.0, 0.0, 9.80665};
    const double m_world[3] = {0.0, 50.0 * 0.5, -50.0 * 0.8660254037844386};
    for (int k = 0; k < 3; ++k) {
      double f = 0, m = 0;
      for (int j = 0; j < 3; ++j) {
        f += r[j][k] * f_world[j];
        m += r[j][k] * m_world[j];
      }
      (*gyro)[k] =
          static_cast<Scalar>(static_cast<float>(w[k] + kGyroBias[k] + 0.002 * lcg_.normal()));
      (*accel)[k] = static_cast<Scalar>(static_cast<float>(f + 0.02 * lcg_.normal()));
      (*mag)[k] = static_cast<Scalar>(static_cast<float>(m + 0.1 * lcg_.normal()));
    }
  }
  /// The true q_world_sensor after the last next(): w, x, y, z.
  const double* truth() const { return q_; }

 private:
  static constexpr double kGyroBias[3] = {0.004, -0.003, 0.002};  // rad/s
  Lcg lcg_;
  int step_ = 0;
  double q_[4] = {1, 0, 0, 0};
};

/// Points of the geomagnetic case (WMM2025): latitude, longitude (degrees), height (km), year.
struct GeomagPoint {
  double latitude_deg, longitude_deg, height_km, year;
};
inline constexpr int kGeomagPoints = 4;
inline constexpr GeomagPoint kGeomagPointsDeg[kGeomagPoints] = {{80.0, 0.0, 0.0, 2025.0},
                                                                {0.0, 120.0, 0.0, 2025.0},
                                                                {-80.0, 240.0, 0.0, 2025.0},
                                                                {59.9, 10.75, 0.1, 2026.5}};

}  // namespace magcal::target
