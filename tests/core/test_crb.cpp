// The Cramer-Rao bound (core/crb.hpp) against independent computations: a numerically
// differentiated Fisher information, closed forms on the sphere, a perturbed heading, and a
// Monte-Carlo run of the ML fit.
#include "magcal/core/crb.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "../support/synthetic.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/ml_fit.hpp"

namespace magcal::test {
namespace {

using Samples = std::vector<Eigen::Vector3d>;
constexpr double kPi = 3.14159265358979323846;

// W_u from theta = [b, w] in ml_fit's order, written out here independently of the library.
Eigen::Matrix3d w_of(ModelKind model, const Eigen::VectorXd& th) {
  Eigen::Matrix3d w = Eigen::Matrix3d::Zero();
  if (model == ModelKind::kOffset) return th(3) * Eigen::Matrix3d::Identity();
  w.diagonal() = th.segment<3>(3);
  if (model == ModelKind::kFull) {
    w(1, 2) = w(2, 1) = th(6);
    w(0, 2) = w(2, 0) = th(7);
    w(0, 1) = w(1, 0) = th(8);
  }
  return w;
}

Eigen::VectorXd theta_of(ModelKind model, const Calibration<double>& c) {
  const Eigen::Matrix3d w = c.soft_iron / c.field_strength;
  Eigen::VectorXd th(core::ml_parameter_count(model));
  th.head<3>() = c.hard_iron;
  if (model == ModelKind::kOffset) {
    th(3) = w(0, 0);
  } else {
    th.segment<3>(3) = w.diagonal();
    if (model == ModelKind::kFull) th.tail<3>() << w(1, 2), w(0, 2), w(0, 1);
  }
  return th;
}

// The inverse Fisher information (J^T diag(1 / var_i) J)^-1 with J the numerical derivative of
// r_i = |W_u (x_i - b)| - 1 and var_i = sigma^2 |W_u u_i|^2 (the first-order variance of r_i).
Eigen::MatrixXd numeric_bound(ModelKind model, const Calibration<double>& truth,
                              const Samples& clean, double sigma) {
  const Eigen::VectorXd th = theta_of(model, truth);
  const int p = static_cast<int>(th.size());
  auto residuals = [&](const Eigen::VectorXd& t) {
    const Eigen::Matrix3d w = w_of(model, t);
    Eigen::VectorXd r(clean.size());
    for (std::size_t i = 0; i < clean.size(); ++i)
      r(i) = (w * (clean[i] - t.head<3>())).norm() - 1.0;
    return r;
  };
  Eigen::MatrixXd j(clean.size(), p);
  for (int k = 0; k < p; ++k) {
    const double h = 1e-6 * std::max(1.0, std::abs(th(k)));
    Eigen::VectorXd tp = th, tm = th;
    tp(k) += h;
    tm(k) -= h;
    j.col(k) = (residuals(tp) - residuals(tm)) / (2 * h);
  }
  const Eigen::Matrix3d w = w_of(model, th);
  Eigen::VectorXd var(clean.size());
  for (std::size_t i = 0; i < clean.size(); ++i)
    var(i) = sigma * sigma * (w * (w * (clean[i] - truth.hard_iron)).normalized()).squaredNorm();
  return (j.transpose() * var.cwiseInverse().asDiagonal() * j).inverse();
}

TEST(CramerRao, EqualsTheNumericallyDifferentiatedFisherInformation) {
  int case_no = 0;
  for (ModelKind model : {ModelKind::kOffset, ModelKind::kDiagonal, ModelKind::kFull}) {
    std::mt19937_64 rng(600 + ++case_no);
    const auto truth = random_truth(rng, model, 1075.0, 5.0, 2.0);
    const double sigma = 0.01 * 1075.0;
    const Samples clean = make_samples(truth, 500, 0.0, rng, Coverage::kCapped45);
    core::FisherAccumulator<double> acc(truth, model, sigma);
    for (const auto& x : clean) acc.update_raw(x);
    const auto bound = acc.result();
    ASSERT_EQ(bound.status, core::FitStatus::kConverged);
    const Eigen::MatrixXd expected = numeric_bound(model, truth, clean, sigma);
    const int p = bound.parameters;
    ASSERT_EQ(p, expected.rows());
    const Eigen::MatrixXd got = bound.covariance.topLeftCorner(p, p);
    EXPECT_LT((got - expected).norm() / expected.norm(), 1e-5) << core::to_string(model);
    const Eigen::Matrix3d expected_b = expected.topLeftCorner(3, 3);
    EXPECT_LT((bound.hard_iron_covariance - expected_b).norm() / expected_b.norm(), 1e-5);
    EXPECT_NEAR(bound.hard_iron_rms, std::sqrt(expected_b.trace()), 1e-5 * bound.hard_iron_rms);
    EXPECT_TRUE(bound.covariance.bottomRightCorner(9 - p, 9 - p).isZero(0.0));
  }
}

TEST(CramerRao, OffsetModelOnTheWholeSphereIsThreeSigmaSquaredOverN) {
  // W = I, directions uniform on the sphere: sum d d^T = N / 3 I and sum d = 0, so the
  // information of b is N / (3 sigma^2) I and is uncoupled from the radius: cov(b) = 3 sigma^2 / N
  // I. Level heading: delta psi = -(sin psi, cos psi, 0) . delta b / (F cos I), so its variance is
  // 3 sigma^2 / (N F^2 cos^2 I) at every heading.
  const int n = 4000;
  const double field = 50.0, sigma = 0.5, dip = 60.0;
  Calibration<double> truth;
  truth.field_strength = field;
  truth.hard_iron = Eigen::Vector3d(100.0, -40.0, 7.0);
  const auto dirs = fibonacci_directions(n);
  const auto bound = core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(dirs),
                                                    sigma, ModelKind::kOffset);
  ASSERT_EQ(bound.status, core::FitStatus::kConverged);
  const double expected = 3.0 * sigma * sigma / n;
  EXPECT_LT((bound.hard_iron_covariance - expected * Eigen::Matrix3d::Identity()).norm(),
            1e-3 * expected);
  const double heading_expected =
      std::sqrt(3.0 / n) * sigma / (field * std::cos(dip * kPi / 180.0)) * 180.0 / kPi;
  EXPECT_NEAR(core::heading_rms_bound_deg(bound, truth, dip), heading_expected,
              1e-3 * heading_expected);
  // The full model on the same data: more parameters can only raise the bound.
  const auto full = core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(dirs),
                                                   sigma, ModelKind::kFull);
  ASSERT_EQ(full.status, core::FitStatus::kConverged);
  EXPECT_GE(full.hard_iron_rms, bound.hard_iron_rms * (1 - 1e-9));
  // On the whole sphere with W = I the soft iron is uncoupled from b too: same hard-iron bound.
  EXPECT_NEAR(full.hard_iron_rms, bound.hard_iron_rms, 1e-3 * bound.hard_iron_rms);
}

TEST(CramerRao, HeadingGradientMatchesAPerturbedLevelHeading) {
  // Perturb theta, recompute the level heading of W_u (x - b) with core::level_heading on the true
  // raw sample of a level device, and compare with c^T delta theta.
  std::mt19937_64 rng(610);
  const auto truth = random_truth(rng, ModelKind::kFull, 1075.0, 4.0, 1.8);
  const double dip = 55.0;
  std::normal_distribution<double> nd;
  for (double psi_deg : {0.0, 37.0, 130.0, 222.0, 311.0}) {
    const Eigen::Vector3d x = raw_sample(truth, still_pose(psi_deg, 0, 0, dip, 1.0).m);
    const auto c = core::heading_gradient<double>(truth, ModelKind::kFull, psi_deg, dip);
    const Eigen::VectorXd th = theta_of(ModelKind::kFull, truth);
    Eigen::VectorXd dir(9);
    for (int k = 0; k < 9; ++k) dir(k) = nd(rng) * (k < 3 ? 1.0 : 1e-3 / 1075.0);
    const double h = 1e-3;
    double got[2];
    for (int s = 0; s < 2; ++s) {
      const Eigen::VectorXd t = th + (s == 0 ? h : -h) * dir;
      const Eigen::Vector3d mc = w_of(ModelKind::kFull, t) * (x - t.head<3>());
      double d = core::level_heading<double>(mc).heading_deg - psi_deg;
      d = std::remainder(d, 360.0);
      got[s] = d * kPi / 180.0;
    }
    const double numeric = (got[0] - got[1]) / (2 * h);
    const double analytic = c.dot(dir);
    EXPECT_NEAR(analytic, numeric, 1e-6 * std::max(1.0, std::abs(numeric))) << psi_deg;
  }
}

TEST(CramerRao, MonteCarloOfTheMlFitReachesTheBound) {
  // One truth, one set of 3000 directions, 200 noise draws at 0.5 %: the ML estimate's mean
  // normalised squared hard-iron error is near 3 (chi-square, 3 degrees of freedom; its standard
  // error over 200 draws is 0.17) and its heading RMS error is near the heading bound.
  std::mt19937_64 rng(620);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
  const double sigma = 0.005 * 50.0, dip = 60.0;
  const Samples clean = make_samples(truth, 3000, 0.0, rng);
  core::FisherAccumulator<double> acc(truth, ModelKind::kFull, sigma);
  for (const auto& x : clean) acc.update_raw(x);
  const auto bound = acc.result();
  ASSERT_EQ(bound.status, core::FitStatus::kConverged);
  const Eigen::Matrix3d cov_inv = bound.hard_iron_covariance.inverse();
  const int draws = 200, headings = 36;
  std::normal_distribution<double> nd;
  double d2 = 0, heading_sq = 0;
  for (int k = 0; k < draws; ++k) {
    Samples noisy = clean;
    for (auto& x : noisy) x += sigma * Eigen::Vector3d(nd(rng), nd(rng), nd(rng));
    core::MlFitOptions<double> o;
    const auto r = core::fit_ml<double>(std::span<const Eigen::Vector3d>(noisy), o);
    ASSERT_EQ(r.status, core::FitStatus::kConverged);
    const Eigen::Vector3d e = r.calibration.hard_iron - truth.hard_iron;
    d2 += e.dot(cov_inv * e);
    for (int j = 0; j < headings; ++j) {
      const double psi_deg = 360.0 * j / headings;
      const Eigen::Vector3d m = still_pose(psi_deg, 0, 0, dip, 1.0).m;  // level, at heading psi
      const Eigen::Vector3d mc = r.calibration.apply(raw_sample(truth, m));
      const double err =
          std::remainder(core::level_heading<double>(mc).heading_deg - psi_deg, 360.0);
      heading_sq += err * err;
    }
  }
  const double mean_d2 = d2 / draws;
  const double heading_rms = std::sqrt(heading_sq / (draws * headings));
  const double heading_bound = core::heading_rms_bound_deg(bound, truth, dip, headings);
  RecordProperty("mean_normalised_squared_error", std::to_string(mean_d2));
  RecordProperty("heading_rms_over_bound", std::to_string(heading_rms / heading_bound));
  EXPECT_GT(mean_d2, 2.5);
  EXPECT_LT(mean_d2, 3.6);
  EXPECT_GT(heading_rms / heading_bound, 0.85);
  EXPECT_LT(heading_rms / heading_bound, 1.15);
}

TEST(CramerRao, RefusesWhatCannotBeBounded) {
  Calibration<double> truth;
  truth.field_strength = 50.0;
  // Yaw only (one circle of directions): the full model is not identifiable.
  const std::vector<Eigen::Vector3d> circle = horizontal_circle({0, 0, 0.866}, 0.5, 100);
  EXPECT_EQ(
      core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(circle), 0.5).status,
      core::FitStatus::kDegenerate);
  const auto dirs = fibonacci_directions(8);
  EXPECT_EQ(
      core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(dirs), 0.5).status,
      core::FitStatus::kTooFewSamples);
  EXPECT_EQ(
      core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(dirs), 0.0).status,
      core::FitStatus::kNonFinite);
  std::vector<Eigen::Vector3d> with_zero = fibonacci_directions(50);
  with_zero.push_back(Eigen::Vector3d::Zero());
  EXPECT_EQ(core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(with_zero), 0.5)
                .status,
            core::FitStatus::kNonFinite);
}

TEST(CramerRao, FloatAgreesWithDouble) {
  std::mt19937_64 rng(630);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 3.0, 1.5);
  const auto dirs = fibonacci_directions(1000);
  std::vector<Eigen::Vector3f> dirs_f;
  for (const auto& d : dirs) dirs_f.push_back(d.cast<float>());
  Calibration<float> truth_f;
  truth_f.hard_iron = truth.hard_iron.cast<float>();
  truth_f.soft_iron = truth.soft_iron.cast<float>();
  truth_f.field_strength = 50.0f;
  const auto bd =
      core::cramer_rao_bound<double>(truth, std::span<const Eigen::Vector3d>(dirs), 0.5);
  const auto bf =
      core::cramer_rao_bound<float>(truth_f, std::span<const Eigen::Vector3f>(dirs_f), 0.5f);
  ASSERT_EQ(bf.status, core::FitStatus::kConverged);
  EXPECT_NEAR(static_cast<double>(bf.hard_iron_rms), bd.hard_iron_rms, 1e-4 * bd.hard_iron_rms);
  EXPECT_NEAR(static_cast<double>(core::heading_rms_bound_deg(bf, truth_f, 60.0f)),
              core::heading_rms_bound_deg(bd, truth, 60.0), 1e-3);
}

}  // namespace
}  // namespace magcal::test
