#include "magcal/core/sphere_fit.hpp"

#include <gtest/gtest.h>

#include "../support/synthetic.hpp"

namespace magcal::test {
namespace {

using Samples = std::vector<Eigen::Vector3d>;

core::SphereFitSummary<double> fit(const Samples& s, const core::SphereFitOptions<double>& o = {}) {
  return core::fit_sphere_newton<double>(std::span<const Eigen::Vector3d>(s), o);
}

TEST(SphereNewton, RecoversNoiseFreeOffset) {
  for (int seed = 0; seed < 10; ++seed) {
    std::mt19937_64 rng(seed);
    const double offset_ratio = 0.5 * seed;  // up to 4.5x the field
    const auto truth = random_truth(rng, ModelKind::kOffset, 1075.0, offset_ratio, 1.0);
    const Samples s = make_samples(truth, 300, 0.0, rng);
    const auto r = fit(s);
    ASSERT_EQ(r.status, core::FitStatus::kConverged) << "seed " << seed;
    EXPECT_LT(hard_iron_err(r.calibration, truth), 1e-9);
    EXPECT_NEAR(r.calibration.field_strength, truth.field_strength, 1e-9 * truth.field_strength);
    EXPECT_LE(r.iterations, 10);
    EXPECT_LT(r.final_cost, 1e-12 * r.initial_cost + 1e-18);
  }
}

TEST(SphereNewton, ConvergesFromPartialCoverageWithNoise) {
  std::mt19937_64 rng(7);
  const auto truth = random_truth(rng, ModelKind::kOffset, 50.0, 5.0, 1.0);
  Samples s;
  std::normal_distribution<double> nd;
  for (int i = 0; i < 2000; ++i) {
    Eigen::Vector3d d = random_direction(rng);
    if (d.z() < -0.3) continue;  // a cap is missing
    s.push_back(raw_sample(truth, d) + 0.25 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  const auto r = fit(s);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  // 0.5 % noise on ~1300 samples: the centre is good to a small fraction of the noise.
  EXPECT_LT((r.calibration.hard_iron - truth.hard_iron).norm(), 0.1);
}

// With fix_radius the radius stays the one given and the centre is still exact on noise-free data.
TEST(SphereNewton, FixedRadius) {
  std::mt19937_64 rng(3);
  const auto truth = random_truth(rng, ModelKind::kOffset, 0.5, 2.0, 1.0);
  const Samples s = make_samples(truth, 200, 0.0, rng);
  core::SphereFitOptions<double> o;
  o.fix_radius = true;
  o.radius = 0.5;
  const auto r = fit(s, o);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT((r.calibration.hard_iron - truth.hard_iron).norm() / 0.5, 1e-9);
  EXPECT_DOUBLE_EQ(r.calibration.field_strength, 0.5);
}

TEST(SphereNewton, IterationLimitIsReported) {
  std::mt19937_64 rng(4);
  const auto truth = random_truth(rng, ModelKind::kOffset, 1.0, 1.0, 1.0);
  const Samples s = make_samples(truth, 200, 0.01, rng);
  core::SphereFitOptions<double> o;
  o.max_iterations = 1;
  o.step_tolerance = 0;  // never met
  const auto r = fit(s, o);
  EXPECT_EQ(r.status, core::FitStatus::kMaxIterations);
  EXPECT_EQ(r.iterations, 1);
}

TEST(SphereNewton, RefusesDegenerateData) {
  EXPECT_EQ(fit(Samples(3, Eigen::Vector3d(1, 2, 3))).status, core::FitStatus::kTooFewSamples);
  EXPECT_EQ(fit(Samples(50, Eigen::Vector3d(1, 2, 3))).status, core::FitStatus::kDegenerate);
  Samples line;
  for (int i = 0; i < 50; ++i) line.push_back(Eigen::Vector3d(1, 2, 3) * i);
  EXPECT_EQ(fit(line).status, core::FitStatus::kDegenerate);
  Samples bad(50, Eigen::Vector3d(1, 2, 3));
  bad[10].x() = std::numeric_limits<double>::infinity();
  EXPECT_EQ(fit(bad).status, core::FitStatus::kNonFinite);
}

}  // namespace
}  // namespace magcal::test
