#include "magcal/core/alignment.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>
#include <vector>

#include "../support/synthetic.hpp"

namespace {

struct Data {
  std::vector<Eigen::Vector3d> m, f;
};

// Random attitudes; the magnetometer frame is the accelerometer frame rotated by r_mag_accel.
Data tumble(const Eigen::Matrix3d& r_accel_mag, double dip_deg, double noise, int n, int seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  const double dip = dip_deg * M_PI / 180.0;
  const Eigen::Vector3d field_ned(std::cos(dip), 0, std::sin(dip)), force_ned(0, 0, -9.81);
  Data d;
  for (int i = 0; i < n; ++i) {
    const Eigen::Matrix3d r_world_body = magcal::test::random_rotation(rng);
    const Eigen::Vector3d m_accel_frame = r_world_body.transpose() * field_ned * 50.0;
    d.m.push_back(r_accel_mag.transpose() * m_accel_frame +
                  noise * 50.0 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
    d.f.push_back(r_world_body.transpose() * force_ned +
                  noise * 9.81 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  return d;
}

double rotation_angle_deg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle() * 180.0 / M_PI;
}

TEST(Alignment, RecoversAFullRotationAndTheDip) {
  // A chip mounted upside down and turned 90 degrees, then 3 degrees off about a skew axis.
  const Eigen::Matrix3d mount = (Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()) *
                                 Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitX()))
                                    .toRotationMatrix();
  const Eigen::Matrix3d truth =
      Eigen::AngleAxisd(3.0 * M_PI / 180.0, Eigen::Vector3d(1, 2, -1).normalized())
          .toRotationMatrix() *
      mount;
  const Data noise_free = tumble(truth, 64.0, 0.0, 300, 1);
  const auto r0 = magcal::core::fit_alignment(noise_free.m, noise_free.f);
  ASSERT_EQ(r0.status, magcal::core::FitStatus::kConverged);
  EXPECT_LT(rotation_angle_deg(r0.r_accel_mag, truth), 1e-6);
  EXPECT_NEAR(r0.dip_deg, 64.0, 1e-6);
  EXPECT_LT(r0.dip_std_deg, 1e-6);
  EXPECT_GT(r0.dip_std_identity_deg, 10.0);
  EXPECT_TRUE(r0.r_axis_aligned.isApprox(mount, 1e-12));  // the mounting is found

  const Data noisy = tumble(truth, 64.0, 0.005, 2000, 2);
  const auto r = magcal::core::fit_alignment(noisy.m, noisy.f);
  ASSERT_EQ(r.status, magcal::core::FitStatus::kConverged);
  EXPECT_LT(rotation_angle_deg(r.r_accel_mag, truth), 0.2);
  EXPECT_NEAR(r.dip_deg, 64.0, 0.05);
}

// A 3 degree mounting error under noise is found to 0.2 degrees, the aligned field-gravity angle
// spreads at least 3 times less than the unaligned one, and the nearest axis-aligned mounting is
// the identity.
TEST(Alignment, ThreeDegreesOfMisalignmentWithNoise) {
  const Eigen::Matrix3d truth =
      Eigen::AngleAxisd(3.0 * M_PI / 180.0, Eigen::Vector3d(-2, 1, 3).normalized())
          .toRotationMatrix();
  const Data d = tumble(truth, 60.0, 0.003, 2000, 3);
  const auto r = magcal::core::fit_alignment(d.m, d.f);
  ASSERT_EQ(r.status, magcal::core::FitStatus::kConverged);
  EXPECT_LT(rotation_angle_deg(r.r_accel_mag, truth), 0.2);
  EXPECT_LT(3.0 * r.dip_std_deg, r.dip_std_identity_deg)
      << r.dip_std_deg << " vs " << r.dip_std_identity_deg;
  EXPECT_TRUE(r.r_axis_aligned.isIdentity());
}

TEST(Alignment, RefusesTooLittleVariety) {
  // A flat turn: the attitude only changes about the vertical, the rotation is not observable.
  std::vector<Eigen::Vector3d> m, f;
  for (int i = 0; i < 100; ++i) {
    const double yaw = 2 * M_PI * i / 100;
    const Eigen::Matrix3d r = Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    m.push_back(r.transpose() * Eigen::Vector3d(20, 0, 45));
    f.push_back(Eigen::Vector3d(0, 0, -9.81));
  }
  const auto flat = magcal::core::fit_alignment(m, f);
  EXPECT_EQ(flat.status, magcal::core::FitStatus::kDegenerate);
  // Refused in the loop: the normal equations of the first step are singular.
  EXPECT_EQ(flat.stop_reason, magcal::core::StopReason::kSingularSystem);
  EXPECT_EQ(flat.iterations, 0);
  const auto few = magcal::core::fit_alignment(std::span<const Eigen::Vector3d>(m).first(5),
                                               std::span<const Eigen::Vector3d>(f).first(5));
  EXPECT_EQ(few.status, magcal::core::FitStatus::kTooFewSamples);
  EXPECT_EQ(few.stop_reason, magcal::core::StopReason::kNotRun);  // refused before the loop
}

TEST(Alignment, StopReasons) {
  using magcal::core::FitStatus;
  using magcal::core::StopReason;
  // The step rule is the loop's only convergence test: a fit that converges stops by it.
  const Eigen::Matrix3d truth =
      Eigen::AngleAxisd(2.0 * M_PI / 180.0, Eigen::Vector3d(1, -1, 2).normalized())
          .toRotationMatrix();
  const Data d = tumble(truth, 55.0, 0.003, 1000, 4);
  const auto r = magcal::core::fit_alignment(d.m, d.f);
  ASSERT_EQ(r.status, FitStatus::kConverged);
  EXPECT_EQ(r.stop_reason, StopReason::kStepTolerance);
  EXPECT_GE(r.iterations, 2);  // 2 degrees off the axis-aligned start: at least one real step
  magcal::core::AlignmentOptions one;
  one.max_iterations = 1;
  const auto r1 = magcal::core::fit_alignment(d.m, d.f, one);
  EXPECT_EQ(r1.status, FitStatus::kMaxIterations);
  EXPECT_EQ(r1.stop_reason, StopReason::kMaxIterations);
  EXPECT_EQ(r1.iterations, 1);
}

}  // namespace
