// core::OrientationFilter against synthetic motion with a known truth: the orientation is
// integrated exactly from a known angular rate, and the sensors are its gyroscope (plus a constant
// bias and noise), specific force and field (plus noise) seen in the body.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "magcal/core/orientation_filter.hpp"

namespace {

using Filter = magcal::core::OrientationFilter<float>;
using Vec3d = Eigen::Vector3d;
using Quatd = Eigen::Quaterniond;

constexpr double kDeg = M_PI / 180.0;
const Vec3d kGravityUp(0, 0, 9.81);  // specific force, ENU
const Vec3d kField = Vec3d(0, std::cos(65 * kDeg), -std::sin(65 * kDeg)) * 50;  // uT, dip 65

// Heading error (degrees): the twist about the world's up of q_est * q_true^-1.
double heading_error_deg(const Quatd& est, const Quatd& truth) {
  const Quatd e = est * truth.conjugate();
  return 2.0 * std::atan(e.z() / e.w()) / kDeg;
}

// Smooth rotation about all three axes, up to about 60 deg/s, after `rest_s` seconds still.
Vec3d angular_rate(double t, double rest_s) {
  if (t < rest_s) return Vec3d::Zero();
  const double u = t - rest_s;
  return Vec3d(0.6 * std::sin(0.7 * u), 0.5 * std::sin(0.45 * u + 1.0),
               0.8 * std::sin(0.3 * u + 2.0));
}

struct Scenario {
  double duration_s = 60, rest_s = 5;
  Vec3d bias_rad_s = Vec3d::Zero();
  double gyro_noise = 0.002, accel_noise = 0.05, mag_noise = 0.5;  // per sample
  // Sensor periods (s) and the relative jitter of each interval.
  double gyro_dt = 0.01, accel_dt = 0.01, mag_dt = 0.01, jitter = 0;
  // A body-fixed magnet (uT) between these times.
  Vec3d magnet = Vec3d::Zero();
  double magnet_on_s = 1e9, magnet_off_s = 1e9;
};

struct Outcome {
  double max_error_deg = 0, max_error_magnet_deg = 0, final_error_deg = 0;
  double flagged_after_s = -1;  ///< first disturbance flag after the magnet went on
  double max_error_after_recovery_deg = 0;
  double max_error_last_30s_deg = 0;
  Vec3d bias = Vec3d::Zero();
  double reference_norm = 0;
  bool disturbed_at_end = false;
};

// Runs the filter over the scenario: every sensor at its own (jittered) times, the truth
// integrated in steps of 1 ms between them.
Outcome run(const Scenario& sc, Filter::Settings settings = Filter::Settings()) {
  if (settings.field_strength == 0.0f) settings.field_strength = 50.0f;
  Filter f(settings);
  std::mt19937 rng(7);
  std::normal_distribution<double> n01(0, 1);
  std::uniform_real_distribution<double> u11(-1, 1);
  const auto jit = [&](std::mt19937& g) { return 1 + sc.jitter * u11(g); };
  Quatd q = Quatd::Identity(), q_last_g = Quatd::Identity();
  double t = 0, next_g = 0, next_a = 0, next_m = 0, last_g = 0, last_a = 0, last_m = 0;
  const double h = 0.001;
  Outcome out;
  const auto noise = [&](double s) -> Vec3d { return Vec3d(n01(rng), n01(rng), n01(rng)) * s; };
  while (t < sc.duration_s) {
    if (t >= next_g) {
      // The mean rate over the interval since the last sample (what an integrating gyroscope
      // reports), so that integrating it reproduces the truth.
      const Eigen::AngleAxisd step(q_last_g.conjugate() * q);
      const Vec3d mean =
          t > last_g ? Vec3d(step.axis() * step.angle() / (t - last_g)) : Vec3d::Zero();
      const Vec3d w = mean + sc.bias_rad_s + noise(sc.gyro_noise);
      f.update_gyro(w.cast<float>(), static_cast<float>(t - last_g));
      last_g = t;
      q_last_g = q;
      next_g = t + sc.gyro_dt * jit(rng);
    }
    if (t >= next_a) {
      const Vec3d a = q.conjugate() * kGravityUp + noise(sc.accel_noise);
      f.update_accel(a.cast<float>(), static_cast<float>(t - last_a));
      last_a = t;
      next_a = t + sc.accel_dt * jit(rng);
    }
    if (t >= next_m) {
      Vec3d m = q.conjugate() * kField + noise(sc.mag_noise);
      const bool magnet = t >= sc.magnet_on_s && t < sc.magnet_off_s;
      if (magnet) m += sc.magnet;
      f.update_mag(m.cast<float>(), static_cast<float>(t - last_m));
      last_m = t;
      next_m = t + sc.mag_dt * jit(rng);
      if (magnet && f.mag_disturbed() && out.flagged_after_s < 0)
        out.flagged_after_s = t - sc.magnet_on_s;
    }
    // The truth, held over the step with the rate at its start (as the gyroscope's sample is).
    const Vec3d w = angular_rate(t, sc.rest_s);
    if (w.norm() > 0) q = (q * Quatd(Eigen::AngleAxisd(w.norm() * h, w.normalized()))).normalized();
    t += h;
    if (t > 2.0) {
      const double e = std::fabs(heading_error_deg(f.orientation().cast<double>(), q));
      out.max_error_deg = std::max(out.max_error_deg, e);
      if (t >= sc.magnet_on_s && t < sc.magnet_off_s)
        out.max_error_magnet_deg = std::max(out.max_error_magnet_deg, e);
      if (t >= sc.magnet_off_s + 15.0)
        out.max_error_after_recovery_deg = std::max(out.max_error_after_recovery_deg, e);
      if (t >= sc.duration_s - 30.0)
        out.max_error_last_30s_deg = std::max(out.max_error_last_30s_deg, e);
      out.final_error_deg = e;
    }
  }
  out.bias = f.gyro_bias().cast<double>();
  out.reference_norm = f.mag_reference_norm();
  out.disturbed_at_end = f.mag_disturbed();
  return out;
}

// A constant bias of up to 0.8 deg/s is found at rest: within 0.03 deg/s after 8 s still.
TEST(OrientationFilter, ConstantGyroBiasEstimatedAtRest) {
  Scenario sc;
  sc.duration_s = 8;
  sc.rest_s = 100;
  sc.bias_rad_s = Vec3d(0.5, -0.3, 0.8) * kDeg;
  const Outcome o = run(sc);
  EXPECT_LT((o.bias - sc.bias_rad_s).norm() / kDeg, 0.03) << o.bias.transpose() / kDeg;
  EXPECT_LT(o.max_error_deg, 1.5);
}

// The same bias without any rest (the motion starts at once): the accelerometer's and
// magnetometer's corrections find it within 0.1 deg/s after 90 s of rotation; the heading stays
// within 3 degrees throughout and within 1 degree over the last 30 s.
TEST(OrientationFilter, ConstantGyroBiasEstimatedInMotion) {
  Scenario sc;
  sc.duration_s = 90;
  sc.rest_s = 0;
  sc.bias_rad_s = Vec3d(0.5, -0.3, 0.8) * kDeg;
  const Outcome o = run(sc);
  EXPECT_LT((o.bias - sc.bias_rad_s).norm() / kDeg, 0.1) << o.bias.transpose() / kDeg;
  EXPECT_LT(o.max_error_deg, 3.0);
  EXPECT_LT(o.max_error_last_30s_deg, 1.0);
  // Without a bias estimate the magnetometer holds the heading only some degrees off the truth
  // (the drift times its time constant): the test can fail.
  Filter::Settings frozen;
  frozen.bias_sigma0_deg_s = 0;
  frozen.bias_random_walk_deg_s = 0;
  EXPECT_GT(run(sc, frozen).max_error_last_30s_deg, 2.0);
}

// A magnet fixed to the body (30 uT, most of it along the sensor's z) from 30 to 60 s while the
// sensor turns: flagged within a second, the heading held within 2 degrees while it lasts, and
// back within 1 degree 15 s after it is removed. Without the rejection the same magnet pulls the
// heading off by far more.
TEST(OrientationFilter, MagnetStepFlaggedAndHeadingHeld) {
  Scenario sc;
  sc.duration_s = 80;
  sc.bias_rad_s = Vec3d(0.2, -0.1, 0.3) * kDeg;
  sc.magnet = Vec3d(8, -4, 28);
  sc.magnet_on_s = 30;
  sc.magnet_off_s = 60;
  const Outcome o = run(sc);
  ASSERT_GE(o.flagged_after_s, 0.0);
  EXPECT_LT(o.flagged_after_s, 1.0);
  EXPECT_LT(o.max_error_magnet_deg, 2.0);
  EXPECT_LT(o.max_error_after_recovery_deg, 1.0);
  Filter::Settings accept_all;
  accept_all.mag_norm_tolerance = 100;
  accept_all.mag_dip_tolerance_deg = 180;
  EXPECT_GT(run(sc, accept_all).max_error_magnet_deg, 10.0);
}

// Three sensors at their own rates (gyroscope 400 Hz, accelerometer 100 Hz, magnetometer 25 Hz)
// with every interval jittered by up to 30 %: the heading as good as with one regular rate.
TEST(OrientationFilter, DifferentAndIrregularRates) {
  Scenario sc;
  sc.duration_s = 60;
  sc.bias_rad_s = Vec3d(0.3, 0.2, -0.4) * kDeg;
  sc.gyro_dt = 0.0025;
  sc.accel_dt = 0.01;
  sc.mag_dt = 0.04;
  sc.jitter = 0.3;
  const Outcome o = run(sc);
  EXPECT_LT(o.max_error_deg, 1.5);
  EXPECT_LT(o.final_error_deg, 0.5);
  EXPECT_LT((o.bias - sc.bias_rad_s).norm() / kDeg, 0.1);
}

}  // namespace

namespace {

// A wrong F (60 for a field of 50: every sample fails the 4 % norm test): the field, consistent
// while the sensor turns, becomes the new reference after 20 s, and the heading is right by the
// end. With the new reference disabled the field stays rejected to the end.
TEST(OrientationFilter, WrongFieldStrengthBecomesTheNewReference) {
  Scenario sc;
  sc.duration_s = 60;
  sc.rest_s = 2;
  sc.bias_rad_s = Vec3d(0.1, -0.1, 0.2) * kDeg;
  Filter::Settings wrong_f;
  wrong_f.field_strength = 60.0f;
  const Outcome o = run(sc, wrong_f);
  EXPECT_NEAR(o.reference_norm, 50.0, 1.0);
  EXPECT_FALSE(o.disturbed_at_end);
  EXPECT_LT(o.max_error_last_30s_deg, 2.0);
  Filter::Settings never = wrong_f;
  never.mag_new_reference_s = 0;
  const Outcome held = run(sc, never);
  EXPECT_TRUE(held.disturbed_at_end);
  EXPECT_NEAR(held.reference_norm, 60.0, 1e-3);
}

}  // namespace
