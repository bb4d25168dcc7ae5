// Real recordings with known properties (data/ and tests/data/, each with its source note).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>

#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/io/sample_reader.hpp"

namespace {

using Samples = std::vector<Eigen::Vector3d>;

const Samples& qmc() {
  static const Samples s = [] {
    magcal::io::ReaderInfo info;
    Samples v = magcal::io::read_magnetometer(
        MAGCAL_DATA_DIR "/qmc5883l-tumble/filtered_raw_data.csv", {}, &info);
    EXPECT_EQ(info.preamble_lines, 2u);
    return v;
  }();
  return s;
}

TEST(Qmc5883lTumble, IsReadCompletely) {
  EXPECT_EQ(qmc().size(), 22745u);
}

TEST(Qmc5883lTumble, FullMlResidualStdWithinThreePercent) {
  magcal::core::MlFitOptions<double> o;
  o.model = magcal::core::ModelKind::kFull;
  const auto r = magcal::core::fit_ml<double>(std::span<const Eigen::Vector3d>(qmc()), o);
  ASSERT_EQ(r.status, magcal::core::FitStatus::kConverged);
  const auto res =
      magcal::core::residual_stats<double>(r.calibration, std::span<const Eigen::Vector3d>(qmc()));
  EXPECT_LE(res.std_percent, 3.0);
  // What the data's README measured independently: field about 1,075 counts, radii ratio about
  // 2.2 (W's eigenvalue ratio), offset "about 5x" the radius (6.6 measured here).
  EXPECT_NEAR(r.calibration.field_strength, 1075.0, 50.0);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(r.calibration.soft_iron);
  EXPECT_NEAR(eig.eigenvalues().maxCoeff() / eig.eigenvalues().minCoeff(), 2.2, 0.2);
  const double offset_ratio = r.calibration.hard_iron.norm() / r.calibration.field_strength;
  EXPECT_GT(offset_ratio, 4.0);
  EXPECT_LT(offset_ratio, 8.0);
}

TEST(Qmc5883lTumble, AutoChoosesFullSoftIron) {
  const auto sel = magcal::core::fit_ml_auto<double>(std::span<const Eigen::Vector3d>(qmc()));
  ASSERT_TRUE(sel.ok);
  EXPECT_EQ(sel.chosen, magcal::core::ModelKind::kFull);
}

TEST(Qmc5883lTumble, RlsIsWorseThanTheFullModel) {
  // The seed's axis-aligned ellipsoid cannot represent this sensor's rotated soft iron.
  magcal::core::EllipsoidRls<double> rls;
  for (const auto& x : qmc()) rls.update(x);
  const auto r = rls.result();
  ASSERT_EQ(r.status, magcal::core::FitStatus::kConverged);
  const auto rls_res =
      magcal::core::residual_stats<double>(r.calibration, std::span<const Eigen::Vector3d>(qmc()));
  const auto ml = magcal::core::fit_ml<double>(std::span<const Eigen::Vector3d>(qmc()));
  const auto ml_res =
      magcal::core::residual_stats<double>(ml.calibration, std::span<const Eigen::Vector3d>(qmc()));
  EXPECT_GT(rls_res.rms_percent, ml_res.rms_percent);
}

}  // namespace
