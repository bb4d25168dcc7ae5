// The fit's quality checks in the core: the samples' geometry is classified (identical, collinear,
// planar, volume), the planar circle fit finds the centre, the robust loss rejects disturbances,
// and the ML fit's predicted uncertainty matches the spread of repeated fits.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "../support/synthetic.hpp"
#include "magcal/core/circle_fit.hpp"
#include "magcal/core/crb.hpp"
#include "magcal/core/geometry.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/io/simulate.hpp"

namespace magcal::core {
namespace {

using test::make_samples;
using test::random_truth;

// A level device turning about its z axis: a circle of radius F cos(dip) at height F sin(dip),
// offset by b. Noise per axis.
std::vector<Eigen::Vector3d> circle_samples(const Eigen::Vector3d& b, double field, double dip_deg,
                                            int n, double noise, std::mt19937_64& rng,
                                            double arc_deg = 360) {
  std::normal_distribution<double> nd;
  std::vector<Eigen::Vector3d> out;
  const double h = field * std::cos(dip_deg * M_PI / 180),
               v = field * std::sin(dip_deg * M_PI / 180);
  for (int i = 0; i < n; ++i) {
    const double a = arc_deg * M_PI / 180 * i / n;
    out.push_back(b + Eigen::Vector3d(h * std::cos(a), -h * std::sin(a), v) +
                  noise * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  return out;
}

TEST(Geometry, ClassifiesIdenticalCollinearPlanarAndVolume) {
  std::mt19937_64 rng(1);
  std::normal_distribution<double> nd;
  const double sigma = 0.5;
  std::vector<Eigen::Vector3d> blob, line, plane;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d e(nd(rng), nd(rng), nd(rng));
    blob.push_back(Eigen::Vector3d(300, -20, 45) + sigma * e);
    line.push_back(Eigen::Vector3d(300, -20, 45) + Eigen::Vector3d(1, 2, 2) * (i % 50) + sigma * e);
  }
  plane = circle_samples(Eigen::Vector3d(300, -20, 45), 50, 60, 500, sigma, rng);
  const auto truth = random_truth(rng, ModelKind::kFull, 50, 2, 1.5);
  const auto volume = make_samples(truth, 500, sigma, rng);
  EXPECT_EQ(classify_geometry(sample_geometry<double>(blob), sigma), GeometryKind::kIdentical);
  EXPECT_EQ(classify_geometry(sample_geometry<double>(line), sigma), GeometryKind::kCollinear);
  EXPECT_EQ(classify_geometry(sample_geometry<double>(plane), sigma), GeometryKind::kPlanar);
  EXPECT_EQ(classify_geometry(sample_geometry<double>(volume), sigma), GeometryKind::kVolume);
  // The plane's normal is the rotation axis (z), to the noise.
  const SampleGeometry g = sample_geometry<double>(plane);
  EXPECT_GT(std::fabs(g.axes.col(2).z()), 0.999);
  // The circle's spread: radius / sqrt(2) in each in-plane direction.
  EXPECT_NEAR(g.spread(0), 25 / std::sqrt(2.0), 0.3);
  // Exactly identical samples are identical whatever the noise estimate.
  std::vector<Eigen::Vector3d> same(10, Eigen::Vector3d(1e6, 2, 3));
  EXPECT_EQ(classify_geometry(sample_geometry<double>(same), 0.0), GeometryKind::kIdentical);
}

TEST(CircleFit, RecoversTheCentreInAPlaneThatIsNotTheSensorsXy) {
  std::mt19937_64 rng(2);
  const Eigen::Vector3d b(120, -45, 310);
  auto samples = circle_samples(Eigen::Vector3d::Zero(), 48, 65, 400, 0.2, rng);
  // Mount the sensor tilted by 20 degrees about x and add the hard iron.
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(20 * M_PI / 180, Eigen::Vector3d::UnitX()).matrix();
  for (auto& x : samples) x = tilt * x + b;
  const auto r = fit_circle<double>(samples);
  ASSERT_EQ(r.status, FitStatus::kConverged);
  const double h = 48 * std::cos(65 * M_PI / 180), v = 48 * std::sin(65 * M_PI / 180);
  // The centre: b plus the vertical field along the (tilted) rotation axis.
  const Eigen::Vector3d expected = b + tilt * Eigen::Vector3d(0, 0, v);
  EXPECT_LT((r.centre - expected).norm(), 0.1);
  EXPECT_NEAR(r.radius, h, 0.05);
  EXPECT_GT(std::fabs(r.normal.dot(tilt * Eigen::Vector3d::UnitZ())), 0.9999);
  EXPECT_NEAR(r.residual_rms, 0.2 * std::sqrt(1.0), 0.05);  // the in-plane radial noise
  EXPECT_NEAR(r.out_of_plane_rms, 0.2, 0.03);
  EXPECT_EQ(r.angle_coverage_percent, 100.0);
  const auto& cal = r.calibration;
  EXPECT_EQ(cal.model, ModelKind::kOffset2d);
  // Half a turn: the geometric fit still finds the centre; coverage says half.
  std::mt19937_64 rng2(3);
  const auto half = circle_samples(b, 48, 65, 200, 0.0, rng2, 180);
  const auto rh = fit_circle<double>(half);
  ASSERT_TRUE(usable(rh.status));
  EXPECT_LT((rh.centre - (b + Eigen::Vector3d(0, 0, v))).norm(), 1e-6);
  EXPECT_NEAR(rh.angle_coverage_percent, 50.0, 3.0);
}

TEST(CircleFit, RefusesALine) {
  std::vector<Eigen::Vector3d> line;
  for (int i = 0; i < 20; ++i) line.emplace_back(i, 2 * i, 3 * i);
  EXPECT_EQ(fit_circle<double>(line).status, FitStatus::kDegenerate);
  EXPECT_EQ(fit_circle<double>(std::span<const Eigen::Vector3d>(line).first(3)).status,
            FitStatus::kTooFewSamples);
}

TEST(MlUncertainty, CovarianceMatchesTheCramerRaoBoundAtLargeN) {
  std::mt19937_64 rng(4);
  const auto truth = random_truth(rng, ModelKind::kFull, 50, 1.5, 1.6);
  const double sigma = 0.5;
  std::vector<Eigen::Vector3d> d;
  std::vector<Eigen::Vector3d> samples;
  std::normal_distribution<double> nd;
  for (int i = 0; i < 20000; ++i) {
    d.push_back(test::random_direction(rng));
    samples.push_back(test::raw_sample(truth, d.back()) +
                      sigma * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  const auto fit = fit_ml<double>(samples);
  ASSERT_TRUE(usable(fit.status));
  ASSERT_TRUE(fit.uncertainty.valid);
  EXPECT_NEAR(fit.uncertainty.noise_sigma, sigma, 0.02 * sigma);
  const auto bound = cramer_rao_bound<double>(truth, d, sigma);
  ASSERT_EQ(bound.status, FitStatus::kConverged);
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(fit.uncertainty.hard_iron_sigma(k) / std::sqrt(bound.hard_iron_covariance(k, k)),
                1.0, 0.05);
}

// The predicted uncertainty is honest: over 50 seeds (N = 500, 1 % noise), the predicted 1-sigma of
// each hard-iron component is within 25 % of the empirical spread of the estimates, for random
// orientations and for the figure-8 motion.
void expect_sigma_matches_spread(io::Motion motion) {
  constexpr int kSeeds = 50;
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero(), sum_pred_sq = Eigen::Vector3d::Zero();
  for (int seed = 0; seed < kSeeds; ++seed) {
    io::SimulationOptions o;
    o.samples = 500;
    o.motion = motion;
    o.noise_percent = 1.0;
    o.seed = 1000 + static_cast<std::uint64_t>(seed);
    const io::Simulation sim = io::simulate(o);
    std::vector<Eigen::Vector3d> raw;
    for (const auto& s : sim.samples) raw.push_back(s.mag);
    const auto fit = fit_ml<double>(raw);
    ASSERT_TRUE(usable(fit.status)) << seed;
    ASSERT_TRUE(fit.uncertainty.valid) << seed;
    const Eigen::Vector3d e = fit.calibration.hard_iron - sim.truth.hard_iron;
    sum_sq += e.cwiseProduct(e);
    sum_pred_sq += fit.uncertainty.hard_iron_sigma.cwiseProduct(fit.uncertainty.hard_iron_sigma);
  }
  for (int k = 0; k < 3; ++k) {
    const double empirical = std::sqrt(sum_sq(k) / kSeeds);
    const double predicted = std::sqrt(sum_pred_sq(k) / kSeeds);
    EXPECT_NEAR(predicted / empirical, 1.0, 0.25)
        << "axis " << k << ": predicted " << predicted << ", empirical " << empirical;
    std::printf("%s axis %d: predicted 1-sigma %.4f, empirical %.4f, ratio %.3f\n",
                io::to_string(motion), k, predicted, empirical, predicted / empirical);
  }
}

TEST(MlUncertainty, PredictedHardIronSigmaMatchesSpreadTumble) {
  expect_sigma_matches_spread(io::Motion::kTumble);
}

TEST(MlUncertainty, PredictedHardIronSigmaMatchesSpreadFigure8) {
  expect_sigma_matches_spread(io::Motion::kFigure8);
}

TEST(MlUncertainty, HeadingSigmaScalesAsOneOverRootN) {
  std::mt19937_64 rng(5);
  const auto truth = random_truth(rng, ModelKind::kFull, 50, 1.0, 1.4);
  double h[2];
  for (int k = 0; k < 2; ++k) {
    const auto samples = make_samples(truth, k == 0 ? 1000 : 16000, 0.5, rng);
    const auto fit = fit_ml<double>(samples);
    ASSERT_TRUE(fit.uncertainty.valid);
    CramerRaoBound<double> cov;
    cov.status = FitStatus::kConverged;
    cov.model = fit.uncertainty.model;
    cov.parameters = fit.uncertainty.parameters;
    cov.covariance = fit.uncertainty.covariance;
    h[k] = heading_rms_bound_deg(cov, fit.calibration, 60.0);
  }
  EXPECT_NEAR(h[0] / h[1], 4.0, 0.4);
}

// Bursts of 5 F disturbances on 10 % of the samples: the robust fit's RMS hard-iron error over 20
// seeds is at most 1.5 times the same fit's error on the clean samples alone, while least squares
// on all samples errs at least 3 times as much; the disturbed samples are nearly all rejected.
TEST(RobustMl, TenPercentBurstsOfFiveTimesTheField) {
  double clean_sq = 0, dirty_sq = 0, plain_sq = 0;
  std::size_t rejected_outliers = 0, rejected_clean = 0, outliers = 0;
  constexpr int kSeeds = 20;
  for (int seed = 0; seed < kSeeds; ++seed) {
    io::SimulationOptions o;
    o.samples = 1000;
    o.motion = io::Motion::kFigure8;
    o.noise_percent = 1.0;
    o.outliers_percent = 10;
    o.outlier_scale = 5;
    o.seed = 77 + static_cast<std::uint64_t>(seed);
    const io::Simulation sim = io::simulate(o);
    std::vector<Eigen::Vector3d> all, clean;
    for (const auto& s : sim.samples) {
      all.push_back(s.mag);
      if (!s.outlier) clean.push_back(s.mag);
    }
    MlFitOptions<double> robust;
    robust.loss = RobustLoss::kAuto;
    const auto fc = fit_ml<double>(clean, robust);
    const auto fd = fit_ml<double>(all, robust);
    const auto fp = fit_ml<double>(all);
    ASSERT_TRUE(usable(fc.status) && usable(fd.status));
    EXPECT_EQ(fc.loss, RobustLoss::kNone) << "clean data must not switch the robust loss on";
    EXPECT_EQ(fd.loss, RobustLoss::kCauchy);
    clean_sq += (fc.calibration.hard_iron - sim.truth.hard_iron).squaredNorm();
    dirty_sq += (fd.calibration.hard_iron - sim.truth.hard_iron).squaredNorm();
    if (usable(fp.status))
      plain_sq += (fp.calibration.hard_iron - sim.truth.hard_iron).squaredNorm();
    for (const auto& s : sim.samples) {
      const bool rej =
          std::fabs(geometric_residual(fd.calibration, s.mag)) > fd.rejection_threshold;
      outliers += s.outlier ? 1 : 0;
      rejected_outliers += rej && s.outlier ? 1 : 0;
      rejected_clean += rej && !s.outlier ? 1 : 0;
    }
  }
  const double ratio = std::sqrt(dirty_sq / clean_sq);
  EXPECT_LE(ratio, 1.5);
  EXPECT_GT(std::sqrt(plain_sq / clean_sq), 3.0) << "least squares should suffer from them";
  // Nearly every disturbed sample is rejected, nearly no clean one.
  EXPECT_GT(static_cast<double>(rejected_outliers), 0.95 * static_cast<double>(outliers));
  EXPECT_LT(static_cast<double>(rejected_clean), 0.005 * kSeeds * 900);
  std::printf("robust/clean hard-iron RMSE ratio %.3f, plain/clean %.2f\n", ratio,
              std::sqrt(plain_sq / clean_sq));
}

TEST(RobustMl, HuberAndCauchyOnCleanDataStayNearLeastSquares) {
  std::mt19937_64 rng(6);
  const auto truth = random_truth(rng, ModelKind::kFull, 50, 1.0, 1.5);
  const auto samples = make_samples(truth, 2000, 0.5, rng);
  const auto ls = fit_ml<double>(samples);
  for (RobustLoss l : {RobustLoss::kHuber, RobustLoss::kCauchy}) {
    MlFitOptions<double> o;
    o.loss = l;
    const auto r = fit_ml<double>(samples, o);
    ASSERT_TRUE(usable(r.status));
    EXPECT_EQ(r.loss, l);
    // Within a fraction of the statistical uncertainty of the least-squares fit.
    EXPECT_LT((r.calibration.hard_iron - ls.calibration.hard_iron).norm(),
              0.5 * ls.uncertainty.hard_iron_sigma.norm());
    EXPECT_NEAR(r.loss_scale, 0.5, 0.05);
  }
}

}  // namespace
}  // namespace magcal::core
