// The orientation filter (core::OrientationFilter, float, default settings) judged on BROAD trials
// 01 (undisturbed slow rotation) and 32 (magnet attached from about 40 to 88 s) against the
// optical truth, as issue 19 and docs/accuracy.md define it: the magnetometer calibrated by
// `magcal fit FILE --accept-poor -o cal.json` on the same trial, quaternions sensor-to-ENU, heading
// error = the twist about the reference z axis of q_est * q_true^-1, 2 atan(q_z / q_w).
//   BROAD's metric: RMS over the rows with movement = 1, whole trial, no offset removed;
//   offset removed: rows with t >= 10 s and a truth, one circular-mean offset removed.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/io/calibration_json.hpp"

namespace {

struct BroadRow {
  double t = 0, movement = 0;
  Eigen::Vector3d gyro, acc, mag;
  Eigen::Quaterniond truth;  // NaN components when the optical system lost the body
};

std::vector<BroadRow> read_broad(const std::string& path) {
  std::ifstream in(path);
  EXPECT_TRUE(in.good()) << path;
  std::string line;
  std::getline(in, line);  // time_s, gyr xyz, acc xyz, mag xyz, opt_qw..qz, movement
  std::vector<BroadRow> rows;
  while (std::getline(in, line)) {
    double v[15];
    const char* p = line.c_str();
    for (double& x : v) {
      char* end;
      x = std::strtod(p, &end);
      p = *end == ',' ? end + 1 : end;
    }
    BroadRow r;
    r.t = v[0];
    r.gyro = {v[1], v[2], v[3]};
    r.acc = {v[4], v[5], v[6]};
    r.mag = {v[7], v[8], v[9]};
    r.truth = Eigen::Quaterniond(v[10], v[11], v[12], v[13]);
    r.movement = v[14];
    rows.push_back(r);
  }
  return rows;
}

struct Figures {
  double rms_offset_removed_deg = 0, offset_deg = 0, rms_broad_deg = 0;
  std::size_t rows_offset = 0, rows_broad = 0;
  double max_bias_deg_s = 0;
  std::size_t disturbed_rows = 0;
};

// Heading error of one row, degrees: the twist about the world's z of q_est * q_true^-1.
std::string fmt_double(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", v);
  return buf;
}

double heading_error_deg(const Eigen::Quaterniond& est, const Eigen::Quaterniond& truth) {
  const Eigen::Quaterniond e = est * truth.conjugate();
  return 2.0 * std::atan(e.z() / e.w()) * 180.0 / M_PI;
}

Figures judge(const std::vector<BroadRow>& rows, const magcal::core::Calibration<double>& cal,
              std::vector<double>* errors_out = nullptr) {
  using Filter = magcal::core::OrientationFilter<float>;
  Filter::Settings settings;
  settings.field_strength = static_cast<float>(cal.field_strength);
  Filter filter(settings);
  Figures f;
  double sum_sin = 0, sum_cos = 0, sq_broad = 0;
  std::vector<double> errors;
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const BroadRow& r = rows[i];
    const float dt = i == 0 ? 0.0f : static_cast<float>(r.t - rows[i - 1].t);
    filter.update_gyro(r.gyro.cast<float>(), dt);
    filter.update_accel(r.acc.cast<float>(), dt);
    filter.update_mag(cal.apply(r.mag).cast<float>(), dt);
    f.max_bias_deg_s = std::max(f.max_bias_deg_s, filter.gyro_bias().norm() * 180.0 / M_PI);
    if (filter.mag_disturbed()) ++f.disturbed_rows;
    if (!std::isfinite(r.truth.w())) continue;
    const double e = heading_error_deg(filter.orientation().cast<double>(), r.truth.normalized());
    if (r.movement == 1.0) {
      sq_broad += e * e;
      ++f.rows_broad;
    }
    if (r.t >= 10.0) {
      errors.push_back(e);
      sum_sin += std::sin(e * M_PI / 180.0);
      sum_cos += std::cos(e * M_PI / 180.0);
    }
    if (errors_out) errors_out->push_back(e);
  }
  f.rows_offset = errors.size();
  f.offset_deg = std::atan2(sum_sin, sum_cos) * 180.0 / M_PI;
  double sq = 0;
  for (double e : errors) sq += std::pow(std::remainder(e - f.offset_deg, 360.0), 2);
  f.rms_offset_removed_deg =
      std::sqrt(sq / static_cast<double>(std::max<std::size_t>(1, errors.size())));
  f.rms_broad_deg =
      std::sqrt(sq_broad / static_cast<double>(std::max<std::size_t>(1, f.rows_broad)));
  return f;
}

class AhrsBroad : public magcal::test::CliTest {
 protected:
  Figures run_trial(const std::string& file) {
    const std::string csv = MAGCAL_TEST_DATA_DIR "/broad/" + file;
    const std::string cal = path("cal.json");
    const magcal::test::CliResult r = run("fit '" + csv + "' --accept-poor -o '" + cal + "'");
    EXPECT_TRUE(r.code == 0 || r.code == 6) << r.err;  // 6: a poor verdict, written anyway
    const auto rec = magcal::io::load_calibration(cal);
    const Figures f = judge(read_broad(csv), rec.calibration);
    std::printf(
        "%s: offset removed %.3f deg (offset %.2f, %zu rows), BROAD %.3f deg (%zu rows), "
        "disturbed rows %zu, max |bias| %.3f deg/s\n",
        file.c_str(), f.rms_offset_removed_deg, f.offset_deg, f.rows_offset, f.rms_broad_deg,
        f.rows_broad, f.disturbed_rows, f.max_bias_deg_s);
    RecordProperty("rms_offset_removed_deg", std::to_string(f.rms_offset_removed_deg));
    RecordProperty("offset_deg", std::to_string(f.offset_deg));
    RecordProperty("rms_broad_deg", std::to_string(f.rms_broad_deg));
    RecordProperty("disturbed_rows", static_cast<int>(f.disturbed_rows));
    return f;
  }
};

TEST_F(AhrsBroad, Trial01UndisturbedSlowRotation) {
  const Figures f = run_trial("01_undisturbed_slow_rotation_A_dec5.csv");
  EXPECT_GT(f.rows_offset, 10000u);
  EXPECT_GT(f.rows_broad, 5000u);
  // Measured 0.727 and 0.799 (docs/accuracy.md); issue 19's goals 1.1 and 1.3, VQF 1.13 and 1.99.
  EXPECT_LE(f.rms_offset_removed_deg, 0.80);
  EXPECT_LE(f.rms_broad_deg, 0.88);
  EXPECT_LT(f.disturbed_rows, 2500u);  // a fifth of the rows: the field's norm off by > 4 %
}

TEST_F(AhrsBroad, Trial32AttachedMagnet) {
  const Figures f = run_trial("32_disturbed_attached_magnet_1cm_dec5.csv");
  EXPECT_GT(f.rows_offset, 5000u);
  EXPECT_GT(f.rows_broad, 4000u);
  // Measured 2.233 and 3.921 (docs/accuracy.md); goals 3.0 and 5.0, VQF 5.62 and 8.01.
  EXPECT_LE(f.rms_offset_removed_deg, 2.45);
  EXPECT_LE(f.rms_broad_deg, 4.30);
  // The magnet is on for about 48 s of the 166: at least 2700 rows (57 Hz) are flagged.
  EXPECT_GT(f.disturbed_rows, 2700u);
}

}  // namespace

namespace {

// `magcal heading` on trial 01 with its gyroscope (found by name, rad/s): the filter's heading
// column against the truth's (the sensor's y axis, forward, clockwise from north; rows with
// t >= 10 s, one offset removed) within 1.5 degrees, where --filter none (the per-sample compass)
// is off by more than 5. The same rows with the gyroscope in deg/s (named so) give the same
// headings.
class AhrsHeadingCli : public magcal::test::CliTest {
 protected:
  // heading_deg of every row of a heading CSV, and the header.
  std::vector<double> headings(const std::string& csv, std::string* header) {
    std::ifstream in(csv);
    std::getline(in, *header);
    std::size_t col = 0;
    for (std::size_t p = 0; p < header->find("heading_deg"); ++p) col += (*header)[p] == ',';
    std::vector<double> out;
    std::string line;
    while (std::getline(in, line)) {
      std::stringstream ss(line);
      std::string field;
      for (std::size_t i = 0; i <= col; ++i) std::getline(ss, field, ',');
      out.push_back(std::stod(field));
    }
    return out;
  }
  // RMS of heading - truth over rows with t >= 10 s and a truth, one circular offset removed.
  static double rms_against_truth(const std::vector<BroadRow>& rows, const std::vector<double>& h) {
    std::vector<double> e;
    double s = 0, c = 0;
    for (std::size_t i = 0; i < rows.size(); ++i) {
      const Eigen::Quaterniond& q = rows[i].truth;
      if (rows[i].t < 10.0 || !std::isfinite(q.w())) continue;
      const Eigen::Vector3d fwd = q.normalized() * Eigen::Vector3d::UnitY();
      if (std::hypot(fwd.x(), fwd.y()) < 0.3) continue;  // forward axis near vertical
      const double d = std::remainder(h[i] - std::atan2(fwd.x(), fwd.y()) * 180.0 / M_PI, 360.0);
      e.push_back(d);
      s += std::sin(d * M_PI / 180.0);
      c += std::cos(d * M_PI / 180.0);
    }
    const double off = std::atan2(s, c) * 180.0 / M_PI;
    double sq = 0;
    for (double d : e) sq += std::pow(std::remainder(d - off, 360.0), 2);
    return std::sqrt(sq / static_cast<double>(e.size()));
  }
};

TEST_F(AhrsHeadingCli, GyroColumnsUseTheFilter) {
  const std::string csv = MAGCAL_TEST_DATA_DIR "/broad/01_undisturbed_slow_rotation_A_dec5.csv";
  const std::string cal = path("cal.json");
  ASSERT_EQ(run("fit '" + csv + "' --accept-poor -o '" + cal + "'").code, 0);
  const auto rows = read_broad(csv);
  std::string header;
  magcal::test::CliResult r =
      run("heading -c '" + cal + "' '" + csv + "' --frame enu -o '" + path("f.csv") + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<double> filtered = headings(path("f.csv"), &header);
  EXPECT_EQ(header.rfind("q_w,q_x,q_y,q_z,gyro_bias_x_rad_s,gyro_bias_y_rad_s,gyro_bias_z_rad_s,"
                         "mag_disturbed,heading_deg,",
                         0),
            0u)
      << header;
  r = run("heading -c '" + cal + "' '" + csv + "' --frame enu --filter none -o '" + path("n.csv") +
          "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<double> compass = headings(path("n.csv"), &header);
  EXPECT_EQ(header.find("q_w"), std::string::npos);
  ASSERT_EQ(filtered.size(), rows.size());
  const double rms_filter = rms_against_truth(rows, filtered);
  const double rms_compass = rms_against_truth(rows, compass);
  RecordProperty("cli_filter_rms_deg", std::to_string(rms_filter));
  RecordProperty("cli_compass_rms_deg", std::to_string(rms_compass));
  EXPECT_LT(rms_filter, 1.5);
  EXPECT_GT(rms_compass, 5.0);

  // The first 1000 rows with the gyroscope in deg/s, the columns named so.
  std::ifstream in(csv);
  std::ofstream deg(path("deg.csv"));
  std::string line;
  std::getline(in, line);
  deg << "time_s,gyr_x_deg_s,gyr_y_deg_s,gyr_z_deg_s,acc_x,acc_y,acc_z,mag_x,mag_y,mag_z\n";
  for (int i = 0; i < 1000 && std::getline(in, line); ++i) {
    std::stringstream ss(line);
    std::string f;
    for (int k = 0; k < 10; ++k) {
      std::getline(ss, f, ',');
      const double v = std::stod(f);
      deg << (k > 0 ? "," : "") << fmt_double(k >= 1 && k <= 3 ? v * 180.0 / M_PI : v);
    }
    deg << "\n";
  }
  deg.close();
  r = run("heading -c '" + cal + "' '" + path("deg.csv") + "' --frame enu -o '" + path("d.csv") +
          "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<double> from_deg = headings(path("d.csv"), &header);
  ASSERT_EQ(from_deg.size(), 1000u);
  for (std::size_t i = 0; i < from_deg.size(); ++i)
    ASSERT_NEAR(std::remainder(from_deg[i] - filtered[i], 360.0), 0.0, 0.01) << i;
  // Stated wrongly (rad/s), the same file gives other headings once the device turns.
  r = run("heading -c '" + cal + "' '" + path("deg.csv") + "' --frame enu --gyro-units rad/s -o '" +
          path("w.csv") + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const std::vector<double> wrong = headings(path("w.csv"), &header);
  double worst = 0;
  for (std::size_t i = 0; i < wrong.size(); ++i)
    worst = std::max(worst, std::fabs(std::remainder(wrong[i] - filtered[i], 360.0)));
  EXPECT_GT(worst, 1.0);
}

// --filter orientation without a gyroscope, and rows whose time does not increase, are errors.
TEST_F(AhrsHeadingCli, RefusesWhatTheFilterCannotUse) {
  const std::string cal = path("cal.json");
  {
    std::ofstream c(cal);
    c << R"({"format": "magcal-calibration", "version": 1, "model": "offset", "method": "ml",
             "hard_iron": [0, 0, 0], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
             "field_strength": 50})";
  }
  {
    std::ofstream f(path("nogyro.csv"));
    f << "t,ax,ay,az,mx,my,mz\n0,0,0,-9.8,20,0,45\n0.01,0,0,-9.8,20,0,45\n";
    std::ofstream g(path("back.csv"));
    g << "t,gx,gy,gz,ax,ay,az,mx,my,mz\n0,0,0,0,0,0,-9.8,20,0,45\n0.02,0,0,0,0,0,-9.8,20,0,45\n"
         "0.01,0,0,0,0,0,-9.8,20,0,45\n";
  }
  magcal::test::CliResult r =
      run("heading -c '" + cal + "' '" + path("nogyro.csv") + "' --filter orientation");
  EXPECT_EQ(r.code, 2) << r.err;
  EXPECT_NE(r.err.find("needs gyroscope columns"), std::string::npos) << r.err;
  r = run("heading -c '" + cal + "' '" + path("back.csv") + "' -o '" + path("o.csv") + "'");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("back.csv:4"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("larger than the previous row's"), std::string::npos) << r.err;
  EXPECT_FALSE(magcal::test::fs::exists(path("o.csv")));
  // A --gyro-columns name the header lacks.
  r = run("heading -c '" + cal + "' '" + path("back.csv") + "' --gyro-columns gx,gy,nope");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_NE(r.err.find("found no gyroscope column: no column is named 'nope'"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("(check --gyro-columns)"), std::string::npos) << r.err;
  // --rate instead of the time column.
  r = run("heading -c '" + cal + "' '" + path("back.csv") + "' --rate 100 -o '" + path("o.csv") +
          "'");
  EXPECT_EQ(r.code, 0) << r.err;
}

}  // namespace
