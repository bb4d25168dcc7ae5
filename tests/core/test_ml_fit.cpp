#include "magcal/core/ml_fit.hpp"

#include <gtest/gtest.h>

#include <cstdio>

#include "../support/synthetic.hpp"
#include "magcal/core/crb.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/residuals.hpp"

namespace magcal::test {
namespace {

using Samples = std::vector<Eigen::Vector3d>;

core::MlFitSummary<double> fit(const Samples& s, ModelKind model) {
  core::MlFitOptions<double> o;
  o.model = model;
  return core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
}

TEST(MlFit, RecoversNoiseFreeDistortionsForEveryCoveringModel) {
  int case_no = 0;
  for (ModelKind truth_kind : {ModelKind::kOffset, ModelKind::kDiagonal, ModelKind::kFull}) {
    for (double offset : {0.0, 2.0, 5.0}) {
      for (double ratio : {1.2, 2.0}) {
        std::mt19937_64 rng(1000 + ++case_no);
        const auto truth = random_truth(rng, truth_kind, 1075.0, offset, ratio);
        const auto s = make_samples(truth, 400, 0.0, rng);
        for (ModelKind model : {ModelKind::kOffset, ModelKind::kDiagonal, ModelKind::kFull}) {
          if (static_cast<int>(model) < static_cast<int>(truth_kind)) continue;  // cannot cover
          const auto r = fit(s, model);
          ASSERT_TRUE(core::usable(r.status)) << case_no;
          EXPECT_EQ(r.calibration.model, model);
          EXPECT_LT(hard_iron_err(r.calibration, truth), 1e-9)
              << "case " << case_no << " model " << core::to_string(model);
          EXPECT_LT(rel_err(r.calibration.soft_iron, truth.soft_iron), 1e-9) << case_no;
          EXPECT_NEAR(r.calibration.field_strength, truth.field_strength, 1e-9 * 1075.0);
        }
      }
    }
  }
}

// Cramer-Rao bound for b at the truth, for isotropic raw noise sigma: core/crb.hpp (checked
// against a numerically differentiated Fisher information and closed forms in test_crb.cpp).
Eigen::Matrix3d hard_iron_covariance(const Calibration<double>& truth, const Samples& clean,
                                     double sigma) {
  core::FisherAccumulator<double> fisher(truth, ModelKind::kFull, sigma);
  for (const auto& x : clean) fisher.update_raw(x);
  const auto bound = fisher.result();
  EXPECT_EQ(bound.status, core::FitStatus::kConverged);
  return bound.hard_iron_covariance;
}

TEST(MlFit, NoisyHardIronErrorMatchesItsStatisticalExpectation) {
  // N = 1000, 1 % noise, random orientations. The normalised squared error e^T C^-1 e of b is
  // chi-square with 3 degrees of freedom when the estimator reaches its predicted covariance C:
  // its mean over 20 seeds must be near 3, and no seed may exceed the 0.9999 quantile (21.1).
  double sum = 0;
  const int seeds = 20;
  for (int seed = 0; seed < seeds; ++seed) {
    std::mt19937_64 rng(2000 + seed);
    const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
    const double sigma = 0.01 * 50.0;
    std::mt19937_64 rng_dirs(3000 + seed), rng_noise(4000 + seed);
    const Samples clean = make_samples(truth, 1000, 0.0, rng_dirs);
    Samples noisy = clean;
    std::normal_distribution<double> nd;
    for (auto& x : noisy) x += sigma * Eigen::Vector3d(nd(rng_noise), nd(rng_noise), nd(rng_noise));
    const auto r = fit(noisy, ModelKind::kFull);
    ASSERT_EQ(r.status, core::FitStatus::kConverged);
    const Eigen::Vector3d e = r.calibration.hard_iron - truth.hard_iron;
    const Eigen::Matrix3d cov = hard_iron_covariance(truth, clean, sigma);
    const double d2 = e.dot(cov.ldlt().solve(e));
    EXPECT_LT(d2, 21.1) << "seed " << seed;
    sum += d2;
  }
  const double mean = sum / seeds;
  RecordProperty("mean_normalised_squared_error", std::to_string(mean));
  EXPECT_GT(mean, 1.5);
  EXPECT_LT(mean, 4.5);
}

TEST(MlFit, AtLeastTwiceAsAccurateAsTheAlgebraicFitUnderLimitedTilt) {
  double sq_ml = 0, sq_alg = 0;
  for (int seed = 0; seed < 20; ++seed) {
    std::mt19937_64 rng(5000 + seed);
    const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
    const Samples s = make_samples(truth, 1000, 0.5, rng, Coverage::kCapped45);
    const auto ml = fit(s, ModelKind::kFull);
    const auto alg = core::fit_ellipsoid<double>(std::span<const Eigen::Vector3d>(s));
    ASSERT_EQ(ml.status, core::FitStatus::kConverged);
    ASSERT_EQ(alg.status, core::FitStatus::kConverged);
    sq_ml += (ml.calibration.hard_iron - truth.hard_iron).squaredNorm();
    sq_alg += (alg.calibration.hard_iron - truth.hard_iron).squaredNorm();
  }
  const double rmse_ml = std::sqrt(sq_ml / 20), rmse_alg = std::sqrt(sq_alg / 20);
  RecordProperty("rmse_ml", std::to_string(rmse_ml));
  RecordProperty("rmse_ellipsoid", std::to_string(rmse_alg));
  EXPECT_LT(2.0 * rmse_ml, rmse_alg) << "ml " << rmse_ml << " ellipsoid " << rmse_alg;
}

// The properties hold at the exact minimum: these fits run to the cost tolerance, without the
// standard-error stopping rule (which may stop up to 2 % of a standard error short of it).
core::MlFitSummary<double> fit_to_minimum(const Samples& s, ModelKind model) {
  core::MlFitOptions<double> o;
  o.model = model;
  o.standard_error_tolerance = 0;
  return core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
}

class MlProperty : public ::testing::Test {
 protected:
  void SetUp() override {
    std::mt19937_64 rng(77);
    truth_ = random_truth(rng, ModelKind::kFull, 1075.0, 4.0, 2.0);
    samples_ = make_samples(truth_, 600, 10.0, rng);
    base_ = fit_to_minimum(samples_, ModelKind::kFull);
    ASSERT_EQ(base_.status, core::FitStatus::kConverged);
  }
  Calibration<double> truth_;
  Samples samples_;
  core::MlFitSummary<double> base_;
};

TEST_F(MlProperty, TranslationMovesTheOffset) {
  const Eigen::Vector3d t(12345.0, -678.0, 90.0);
  Samples moved = samples_;
  for (auto& x : moved) x += t;
  const auto r = fit_to_minimum(moved, ModelKind::kFull);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT((r.calibration.hard_iron - (base_.calibration.hard_iron + t)).norm() / 1075.0, 1e-8);
  EXPECT_LT(rel_err(r.calibration.soft_iron, base_.calibration.soft_iron), 1e-8);
}

TEST_F(MlProperty, RotationConjugatesTheSoftIron) {
  std::mt19937_64 rng(78);
  const Eigen::Matrix3d rot = random_rotation(rng);
  Samples rotated = samples_;
  for (auto& x : rotated) x = rot * x;
  const auto r = fit_to_minimum(rotated, ModelKind::kFull);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT((r.calibration.hard_iron - rot * base_.calibration.hard_iron).norm() / 1075.0, 1e-8);
  EXPECT_LT(rel_err(r.calibration.soft_iron, rot * base_.calibration.soft_iron * rot.transpose()),
            1e-8);
  EXPECT_NEAR(r.calibration.field_strength, base_.calibration.field_strength, 1e-8 * 1075.0);
}

TEST_F(MlProperty, ScalingScalesOffsetAndField) {
  const double k = 1e-3;  // counts to some other unit
  Samples scaled = samples_;
  for (auto& x : scaled) x *= k;
  const auto r = fit_to_minimum(scaled, ModelKind::kFull);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT(rel_err(r.calibration.hard_iron, k * base_.calibration.hard_iron), 1e-8);
  EXPECT_NEAR(r.calibration.field_strength, k * base_.calibration.field_strength,
              1e-8 * k * 1075.0);
  EXPECT_LT(rel_err(r.calibration.soft_iron, base_.calibration.soft_iron), 1e-8);
}

// rescaled_to(F) changes the calibrated field strength only: the relative residual is unchanged
// and a calibrated sample has norm near the new F.
TEST_F(MlProperty, RescaledFieldStrength) {
  const auto c = base_.calibration.rescaled_to(50.0);
  const auto res = core::residual_stats<double>(c, std::span<const Eigen::Vector3d>(samples_));
  const auto res0 =
      core::residual_stats<double>(base_.calibration, std::span<const Eigen::Vector3d>(samples_));
  EXPECT_NEAR(res.rms_percent, res0.rms_percent, 1e-9);
  EXPECT_NEAR((c.apply(samples_[0])).norm(), 50.0, 50.0 * 0.05);
}

// The geometric cost, written out here independently of the library: sum of
// ((|W (x - b)| - F) / |W u|)^2 over the samples, theta = [b, W00 W11 W22 W12 W02 W01, F].
double geometric_cost(const Samples& s, const Eigen::Matrix<double, 10, 1>& th) {
  Eigen::Matrix3d w;
  w << th(3), th(8), th(7), th(8), th(4), th(6), th(7), th(6), th(5);
  double c = 0;
  for (const auto& x : s) {
    const Eigen::Vector3d y = w * (x - th.head<3>());
    const double r = (y.norm() - th(9)) / (w * y.normalized()).norm();
    c += r * r;
  }
  return c;
}

Eigen::Matrix<double, 10, 1> numeric_gradient(const Samples& s,
                                              const Eigen::Matrix<double, 10, 1>& th) {
  Eigen::Matrix<double, 10, 1> g;
  for (int k = 0; k < 10; ++k) {
    const double h = 1e-6 * std::max(1.0, std::abs(th(k)));
    Eigen::Matrix<double, 10, 1> tp = th, tm = th;
    tp(k) += h;
    tm(k) -= h;
    g(k) = (geometric_cost(s, tp) - geometric_cost(s, tm)) / (2 * h);
  }
  return g;
}

TEST(MlFit, SolutionIsAStationaryPointOfTheGeometricCost) {
  // Checks the analytic Jacobian through its consequence: the LM fixed point J^T r = 0 must be
  // where the numerically differentiated cost has zero gradient in every direction.
  std::mt19937_64 rng(92);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 2.0, 1.7);
  const Samples s = make_samples(truth, 2000, 1.0, rng, Coverage::kCapped45);
  const auto r = fit(s, ModelKind::kFull);
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  const auto& c = r.calibration;
  Eigen::Matrix<double, 10, 1> th;
  th << c.hard_iron, c.soft_iron(0, 0), c.soft_iron(1, 1), c.soft_iron(2, 2), c.soft_iron(1, 2),
      c.soft_iron(0, 2), c.soft_iron(0, 1), c.field_strength;
  Eigen::Matrix<double, 10, 1> off = th;
  off(0) += 0.02 * 50.0;  // 1 uT away
  const double g_solution = numeric_gradient(s, th).norm();
  const double g_off = numeric_gradient(s, off).norm();
  char ratio[32];
  std::snprintf(ratio, sizeof ratio, "%.3g", g_solution / g_off);
  RecordProperty("gradient_ratio", ratio);
  EXPECT_LT(g_solution, 1e-4 * g_off);
}

TEST(MlFit, SplitPassesGiveTheSameAnswer) {
  // A runner that executes the chunk tasks out of order in this thread: the fit must merge the
  // partial sums into the same solution as a single pass.
  core::TaskRunner reverse;
  reverse.max_tasks = 4;
  int calls = 0;
  reverse.self = &calls;
  reverse.run = [](void* self, int count, void (*task)(void*, int), void* context) {
    ++*static_cast<int*>(self);
    for (int i = count - 1; i >= 0; --i) task(context, i);
  };
  std::mt19937_64 rng(91);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
  const Samples s = make_samples(truth, 100000, 0.5, rng);
  core::MlFitOptions<double> o;
  const auto single = core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
  o.runner = &reverse;
  const auto split = core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
  ASSERT_EQ(split.status, core::FitStatus::kConverged);
  EXPECT_GT(calls, 0);
  EXPECT_LT((split.calibration.hard_iron - single.calibration.hard_iron).norm() / 50.0, 1e-9);
  EXPECT_LT(rel_err(split.calibration.soft_iron, single.calibration.soft_iron), 1e-9);
}

TEST(MlFit, StartSubsetReachesTheSameMinimum) {
  // MlFitOptions::start_samples: the fit of every 25th sample, then Levenberg-Marquardt on all,
  // must land on the minimum the plain fit finds, within a small fraction of the estimate's own
  // standard error (the stopping rule allows 2 %), with the same loss decision; clean and
  // with bursts of outliers (kAuto turns Cauchy on in both).
  for (const bool outliers : {false, true}) {
    SCOPED_TRACE(outliers ? "with outliers" : "clean");
    std::mt19937_64 rng(outliers ? 17 : 16);
    const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
    Samples s = make_samples(truth, 200000, 0.5, rng);
    if (outliers)
      for (std::size_t i = 50000; i < 56000; ++i) s[i] += Eigen::Vector3d(150.0, -90.0, 40.0);
    Samples subset;
    for (std::size_t i = 0; i < s.size(); i += 25) subset.push_back(s[i]);
    core::MlFitOptions<double> o;
    o.loss = core::RobustLoss::kAuto;
    const auto plain = core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
    o.start_samples = subset;
    const auto two_stage = core::fit_ml<double>(std::span<const Eigen::Vector3d>(s), o);
    ASSERT_EQ(plain.status, core::FitStatus::kConverged);
    ASSERT_EQ(two_stage.status, core::FitStatus::kConverged);
    EXPECT_EQ(two_stage.loss, plain.loss);
    EXPECT_EQ(plain.loss, outliers ? core::RobustLoss::kCauchy : core::RobustLoss::kNone);
    const Eigen::Vector3d sigma = plain.uncertainty.hard_iron_sigma;
    for (int k = 0; k < 3; ++k) {
      EXPECT_LT(std::fabs(two_stage.calibration.hard_iron(k) - plain.calibration.hard_iron(k)),
                0.05 * sigma(k))
          << "axis " << k;
      EXPECT_LT(std::fabs(plain.calibration.hard_iron(k) - truth.hard_iron(k)), 5 * sigma(k));
    }
    EXPECT_LT(rel_err(two_stage.calibration.soft_iron, plain.calibration.soft_iron), 1e-4);
    EXPECT_NEAR(two_stage.uncertainty.hard_iron_sigma.norm(), sigma.norm(), 0.02 * sigma.norm());
    if (!outliers) {
      // Least squares from the subset's minimum: one or two steps on all samples.
      core::MlFitOptions<double> sub;
      sub.loss = core::RobustLoss::kAuto;
      const auto first = core::fit_ml<double>(std::span<const Eigen::Vector3d>(subset), sub);
      EXPECT_LE(two_stage.iterations - first.iterations, 2);
    }
  }
}

TEST(MlFit, FloatInstantiationIsAccurate) {
  std::mt19937_64 rng(90);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
  const Samples s = make_samples(truth, 500, 0.0, rng);
  std::vector<Eigen::Vector3f> sf;
  for (const auto& x : s) sf.push_back(x.cast<float>());
  core::MlFitOptions<float> o;
  const auto r = core::fit_ml<float>(std::span<const Eigen::Vector3f>(sf), o);
  ASSERT_TRUE(core::usable(r.status)) << core::to_string(r.status);
  EXPECT_LT((r.calibration.hard_iron.cast<double>() - truth.hard_iron).norm() / 50.0, 1e-4);
}

TEST(MlFit, RefusesDegenerateData) {
  const Samples circle = horizontal_circle({30, -20, 40}, 50, 200);
  EXPECT_FALSE(core::usable(fit(circle, ModelKind::kFull).status));
  EXPECT_EQ(fit(Samples(5, Eigen::Vector3d(1, 2, 3)), ModelKind::kFull).status,
            core::FitStatus::kTooFewSamples);
}

}  // namespace
}  // namespace magcal::test
