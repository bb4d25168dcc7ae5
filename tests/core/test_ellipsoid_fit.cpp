#include "magcal/core/ellipsoid_fit.hpp"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "../support/synthetic.hpp"

namespace magcal::test {
namespace {

core::EllipsoidFitSummary<double> fit(const std::vector<Eigen::Vector3d>& s) {
  return core::fit_ellipsoid<double>(std::span<const Eigen::Vector3d>(s));
}

TEST(EllipsoidFit, RecoversNoiseFreeDistortions) {
  int case_no = 0;
  for (ModelKind kind : {ModelKind::kOffset, ModelKind::kDiagonal, ModelKind::kFull}) {
    for (double offset : {0.0, 1.0, 5.0}) {
      for (double ratio : {1.0, 1.5, 2.0}) {
        std::mt19937_64 rng(++case_no);
        const auto truth = random_truth(rng, kind, 1075.0, offset, ratio);
        const auto s = make_samples(truth, 500, 0.0, rng);
        const auto r = fit(s);
        ASSERT_EQ(r.status, core::FitStatus::kConverged) << case_no;
        EXPECT_EQ(r.solution, core::EllipsoidSolution::kUnitNorm);
        EXPECT_LT(hard_iron_err(r.calibration, truth), 1e-9) << "case " << case_no;
        EXPECT_LT(rel_err(r.calibration.soft_iron, truth.soft_iron), 1e-9) << "case " << case_no;
        EXPECT_NEAR(r.calibration.field_strength, truth.field_strength, 1e-9 * 1075.0);
        EXPECT_NEAR(r.calibration.soft_iron.determinant(), 1.0, 1e-12);
        EXPECT_LT((r.calibration.soft_iron - r.calibration.soft_iron.transpose()).norm(), 1e-12);
      }
    }
  }
}

TEST(EllipsoidFit, NeverReturnsAHyperboloid) {
  // Samples from the hyperboloid x^2 + y^2 - z^2 / 4 = 1: the unit-norm solution is that
  // hyperboloid; the fit must fall back to the ellipsoid-specific constraint.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> ud(-1, 1);
  std::vector<Eigen::Vector3d> s;
  for (int i = 0; i < 300; ++i) {
    const double z = ud(rng), t = M_PI * ud(rng), rho = std::sqrt(1 + z * z / 4);
    s.emplace_back(rho * std::cos(t), rho * std::sin(t), z);
  }
  const auto r = fit(s);
  if (r.status == core::FitStatus::kConverged) {
    EXPECT_EQ(r.solution, core::EllipsoidSolution::kLiGriffiths);
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(r.calibration.soft_iron);
    EXPECT_GT(eig.eigenvalues().minCoeff(), 0.0);
  } else {
    EXPECT_EQ(r.status, core::FitStatus::kNotAnEllipsoid);
  }
}

TEST(EllipsoidFit, RefusesPlanarAndTooFew) {
  std::vector<Eigen::Vector3d> circle = horizontal_circle({300, -20, 40}, 50, 100);
  EXPECT_EQ(fit(circle).status, core::FitStatus::kDegenerate);
  circle.resize(9);
  EXPECT_EQ(fit(circle).status, core::FitStatus::kTooFewSamples);
}

}  // namespace
}  // namespace magcal::test
