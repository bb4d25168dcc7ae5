// Real recordings with known properties (data/ and tests/data/, each with its source note).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <string>

#include "magcal/core/alignment.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/heading.hpp"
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

// BROAD trial 01 (tests/data/broad/SOURCE.md): heading against the OptiTrack truth.
namespace broad {

struct Row {
  double gyro[3], acc[3], mag[3], q[4];
};

std::vector<Row> read_rows() {
  std::ifstream in(MAGCAL_TEST_DATA_DIR "/broad/01_undisturbed_slow_rotation_A_dec5.csv");
  EXPECT_TRUE(in.good()) << "BROAD test file missing";
  std::string line;
  std::getline(in, line);  // header: time_s, gyr xyz, acc xyz, mag xyz, opt_qw..qz, movement
  std::vector<Row> rows;
  while (std::getline(in, line)) {
    double v[15];
    const char* p = line.c_str();
    for (double& x : v) {
      char* end;
      x = std::strtod(p, &end);
      p = *end == ',' ? end + 1 : end;
    }
    Row r;
    for (int i = 0; i < 3; ++i) r.gyro[i] = v[1 + i], r.acc[i] = v[4 + i], r.mag[i] = v[7 + i];
    for (int i = 0; i < 4; ++i) r.q[i] = v[10 + i];
    rows.push_back(r);
  }
  return rows;
}

// RMS heading error against the truth after removing one constant offset (the circular mean:
// the truth's north is not exactly magnetic north). `alignment` maps the calibrated magnetometer
// into the accelerometer frame (identity: none). Quasi-static rows as docs/accuracy.md counts
// them: |a| within 0.3 m/s^2 of g, gyro below 0.3 rad/s, |pitch| < 60 deg.
struct HeadingError {
  std::size_t rows = 0;
  double rms_deg = 0, offset_deg = 0;
};

HeadingError heading_error(const std::vector<Row>& rows,
                           const magcal::core::Calibration<double>& cal,
                           const Eigen::Matrix3d& alignment, bool quasi_static) {
  // Sensor axes: x right, y forward, z up (ENU-like); NED body: x = y, y = x, z = -z.
  const auto enu_to_ned = [](const Eigen::Vector3d& v) {
    return Eigen::Vector3d(v.y(), v.x(), -v.z());
  };
  double sum_sin = 0, sum_cos = 0;
  std::vector<double> errors;
  for (const auto& r : rows) {
    const double w = r.q[0], x = r.q[1], y = r.q[2], z = r.q[3];
    if (!std::isfinite(w + x + y + z)) continue;
    const Eigen::Vector3d acc(r.acc[0], r.acc[1], r.acc[2]), gyro(r.gyro[0], r.gyro[1], r.gyro[2]);
    const Eigen::Vector3d m_cal =
        alignment * cal.apply(Eigen::Vector3d(r.mag[0], r.mag[1], r.mag[2]));
    const auto h =
        magcal::core::tilt_compensated_heading<double>(enu_to_ned(m_cal), enu_to_ned(acc));
    if (!h.reliable) continue;
    if (quasi_static && (std::fabs(acc.norm() - 9.81) > 0.3 || gyro.norm() > 0.3 ||
                         std::fabs(h.attitude.pitch_deg) >= 60))
      continue;
    // Truth: the body's forward axis (sensor y) rotated into east-north-up, clockwise from north.
    const double fx = 2 * (x * y - w * z), fy = 1 - 2 * (x * x + z * z);
    if (std::hypot(fx, fy) < 0.3) continue;  // forward axis near vertical: no truth heading
    const double e = std::remainder(h.heading_deg - std::atan2(fx, fy) * 180.0 / M_PI, 360.0);
    errors.push_back(e);
    sum_sin += std::sin(e * M_PI / 180.0);
    sum_cos += std::cos(e * M_PI / 180.0);
  }
  HeadingError out;
  out.rows = errors.size();
  out.offset_deg = std::atan2(sum_sin, sum_cos) * 180.0 / M_PI;
  double sq = 0;
  for (double e : errors) sq += std::pow(std::remainder(e - out.offset_deg, 360.0), 2);
  out.rms_deg = std::sqrt(sq / static_cast<double>(std::max<std::size_t>(errors.size(), 1)));
  return out;
}

TEST(BroadTrial01, QuasiStaticHeadingWithinThreeDegreesOfTheTruth) {
  const std::vector<Row> rows = read_rows();
  ASSERT_EQ(rows.size(), 11388u);
  std::vector<Eigen::Vector3d> mag, mag_cal, acc;
  for (const auto& r : rows) mag.emplace_back(r.mag[0], r.mag[1], r.mag[2]);
  magcal::core::MlFitOptions<double> o;
  const auto fit = magcal::core::fit_ml<double>(std::span<const Eigen::Vector3d>(mag), o);
  ASSERT_EQ(fit.status, magcal::core::FitStatus::kConverged);
  for (std::size_t i = 0; i < rows.size(); ++i) {
    mag_cal.push_back(fit.calibration.apply(mag[i]));
    acc.emplace_back(rows[i].acc[0], rows[i].acc[1], rows[i].acc[2]);
  }
  const auto aligned = magcal::core::fit_alignment(mag_cal, acc);
  ASSERT_TRUE(magcal::core::usable(aligned.status));

  const Eigen::Matrix3d identity = Eigen::Matrix3d::Identity();
  const HeadingError quasi = heading_error(rows, fit.calibration, identity, true);
  const HeadingError all = heading_error(rows, fit.calibration, identity, false);
  const HeadingError quasi_aligned =
      heading_error(rows, fit.calibration, aligned.r_accel_mag, true);
  const HeadingError all_aligned = heading_error(rows, fit.calibration, aligned.r_accel_mag, false);
  // The figures of docs/accuracy.md.
  RecordProperty("quasi_static_rows", static_cast<int>(quasi.rows));
  RecordProperty("quasi_static_rms_deg", std::to_string(quasi.rms_deg));
  RecordProperty("offset_deg", std::to_string(quasi.offset_deg));
  RecordProperty("all_rows", static_cast<int>(all.rows));
  RecordProperty("all_rms_deg", std::to_string(all.rms_deg));
  RecordProperty("quasi_static_aligned_rms_deg", std::to_string(quasi_aligned.rms_deg));
  RecordProperty("all_aligned_rms_deg", std::to_string(all_aligned.rms_deg));
  RecordProperty("dip_std_deg", std::to_string(aligned.dip_std_deg));
  RecordProperty("dip_std_unaligned_deg", std::to_string(aligned.dip_std_identity_deg));
  EXPECT_GT(quasi.rows, 4000u);
  EXPECT_LE(quasi.rms_deg, 3.0);
  EXPECT_LT(std::fabs(quasi.offset_deg), 5.0);
}

}  // namespace broad
