#include "magcal/core/minmax.hpp"

#include <gtest/gtest.h>

#include <limits>

#include "../support/synthetic.hpp"

namespace magcal::test {
namespace {

TEST(MinMax, RecoversOffsetOnFullCoverage) {
  std::mt19937_64 rng(1);
  const auto truth = random_truth(rng, ModelKind::kOffset, 48.0, 5.0, 1.0);
  core::MinMaxCalibrator<double> mm;
  // Full coverage: the sphere is reached at both ends of every axis.
  for (int axis = 0; axis < 3; ++axis)
    for (double sign : {-1.0, 1.0})
      mm.update(raw_sample(truth, sign * Eigen::Vector3d::Unit(axis)));
  for (int i = 0; i < 500; ++i) mm.update(raw_sample(truth, random_direction(rng)));
  const auto r = mm.result();
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_EQ(r.samples, 506u);
  EXPECT_LT(hard_iron_err(r.calibration, truth), 1e-12);
  EXPECT_NEAR(r.calibration.field_strength, 48.0, 1e-9 * 48.0);
  EXPECT_EQ(r.calibration.model, ModelKind::kOffset);
  EXPECT_TRUE(r.calibration.soft_iron.isIdentity());
}

TEST(MinMax, CentreIsHalfSumNotHalfDifference) {
  // Seed 3.2.2 prints (max - min) / 2: that is the radius. Circle of radius 2 centred at (10, -3,
  // 7).
  core::MinMaxCalibrator<double> mm;
  for (const Eigen::Vector3d d :
       {Eigen::Vector3d(2, 0, 0), Eigen::Vector3d(-2, 0, 0), Eigen::Vector3d(0, 2, 0),
        Eigen::Vector3d(0, -2, 0), Eigen::Vector3d(0, 0, 2), Eigen::Vector3d(0, 0, -2)})
    mm.update(Eigen::Vector3d(10, -3, 7) + d);
  const auto r = mm.result();
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_DOUBLE_EQ(r.calibration.hard_iron.x(), 10.0);
  EXPECT_DOUBLE_EQ(r.calibration.hard_iron.y(), -3.0);
  EXPECT_DOUBLE_EQ(r.calibration.hard_iron.z(), 7.0);
  EXPECT_DOUBLE_EQ(r.calibration.field_strength, 2.0);
}

TEST(MinMax, RefusesDegenerateInput) {
  core::MinMaxCalibrator<double> mm;
  EXPECT_EQ(mm.result().status, core::FitStatus::kTooFewSamples);
  mm.update(Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(mm.result().status, core::FitStatus::kTooFewSamples);
  mm.update(Eigen::Vector3d(2, 3, 3));  // z never changes
  EXPECT_EQ(mm.result().status, core::FitStatus::kDegenerate);
  mm.update(Eigen::Vector3d(std::numeric_limits<double>::quiet_NaN(), 0, 0));
  EXPECT_EQ(mm.result().status, core::FitStatus::kNonFinite);
  mm.reset();
  EXPECT_EQ(mm.result().samples, 0u);
}

}  // namespace
}  // namespace magcal::test
