// From a log to the autopilot's parameters and headings: `magcal fit` on a PX4 ULog, an ArduPilot
// DataFlash log and a serial capture records the unit and frame the format fixes ("gauss" and
// "sensor", "mG" and "ardupilot-body", "uT"), --units given explicitly wins; `magcal export` of
// such a calibration needs no --units, refuses a frame change without --orientation and applies it
// with one; `magcal heading -c cal.json LOG` gives the log's rows, times and accelerometer, and
// headings equal to the attitude the log was written with (its ATT yaw for DataFlash).
//
// The logs are written by the test (tests/support/ulog_writer.hpp, dataflash_writer.hpp) from a
// known truth: a device turned through known attitudes in a known field, its magnetometer seen
// through a known hard and soft iron.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"
#include "../support/dataflash_writer.hpp"
#include "../support/synthetic.hpp"
#include "../support/ulog_writer.hpp"

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using magcal::test::CliTest;
using magcal::test::read_json;
using magcal::test::UlogWriter;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// A device turned through known attitudes: roll, pitch, yaw (degrees, to 0.01 as ATT logs them)
// and, in its body frame (NED: x forward, y right, z down), the Earth's field (F along
// (cos I, 0, sin I) in NED, I = 60 deg, no declination) and the specific force (0, 0, -g level).
struct Motion {
  std::vector<Vector3d> rpy_deg, field, force;
};

Motion make_motion(int n, double field_strength) {
  Motion m;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> yaw(0.0, 360.0), tilt(-60.0, 60.0);
  const Vector3d f_ned = field_strength * Vector3d(std::cos(60 * kDeg), 0, std::sin(60 * kDeg));
  for (int k = 0; k < n; ++k) {
    const Vector3d rpy(std::round(tilt(rng) * 100) / 100, std::round(tilt(rng) * 100) / 100,
                       std::round(yaw(rng) * 100) / 100);
    // Body to NED: yaw about z, then pitch about y, then roll about x (ZYX).
    const Matrix3d c = (Eigen::AngleAxisd(rpy.z() * kDeg, Vector3d::UnitZ()) *
                        Eigen::AngleAxisd(rpy.y() * kDeg, Vector3d::UnitY()) *
                        Eigen::AngleAxisd(rpy.x() * kDeg, Vector3d::UnitX()))
                           .toRotationMatrix();
    m.rpy_deg.push_back(rpy);
    m.field.push_back(c.transpose() * f_ned);
    m.force.push_back(c.transpose() * Vector3d(0, 0, -9.80665));
  }
  return m;
}

// The raw reading of `field` (in the truth's units) through the truth's hard and soft iron.
Vector3d raw_of(const magcal::core::Calibration<double>& truth, const Vector3d& field) {
  return magcal::test::raw_sample(truth, field / truth.field_strength);
}

constexpr int kImu = 67;  // the DataFlash log's IMU message type (beside dataflash_writer.hpp's)

// A DataFlash log of one compass with ArduPilot's calibration left at its defaults (offsets 0,
// diagonal 1, scale 1: MagX/Y/Z are the raw field), an IMU and the autopilot's ATT, every 0.1 s.
std::string dataflash_log(const Motion& m, const magcal::core::Calibration<double>& truth,
                          std::vector<double>* time_us) {
  using magcal::test::kAtt;
  using magcal::test::kMag;
  using magcal::test::kParm;
  magcal::test::BinWriter w;
  w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
  w.fmt(kParm, "PARM", "QNf", "TimeUS,Name,Value");
  w.fmt(kMag, "MAG", "QBfffhhhhhhBI",
        "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S");
  w.fmt(kImu, "IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ");
  w.fmt(kAtt, "ATT", "QccccCCCCB",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF");
  const magcal::test::OldCal none{Vector3d::Zero(), Vector3d::Ones(), Vector3d::Zero(),
                                  Vector3d::Zero(), 1.0};
  none.write(w, "");
  for (std::size_t k = 0; k < m.field.size(); ++k) {
    const double t = 3e6 + 1e5 * static_cast<double>(k);
    time_us->push_back(t);
    const Vector3d r = raw_of(truth, m.field[k]);
    const Vector3d& a = m.force[k];
    w.msg(kImu, {t, 0, 0, 0, 0, a.x(), a.y(), a.z()});
    w.msg(kMag, {t, 0, r.x(), r.y(), r.z(), 0, 0, 0, 0, 0, 0, 1, t});
    const Vector3d& e = m.rpy_deg[k];
    w.msg(kAtt, {t, 0, e.x(), 0, e.y(), 0, e.z(), 0, 0, 0});
  }
  return w.bytes();
}

// A ULog with sensor_mag (raw, sensor frame, gauss) and sensor_accel, every 0.1 s.
std::string ulog_log(const Motion& m, const magcal::core::Calibration<double>& truth,
                     std::vector<double>* time_us) {
  static constexpr const char* kTail =
      ":uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float y;float "
      "z;float temperature;uint8_t[4] _padding0;";
  UlogWriter w(1'000'000);
  w.flag_bits()
      .format(std::string("sensor_mag") + kTail)
      .format(std::string("sensor_accel") + kTail)
      .add(0, 3, "sensor_mag")
      .add(0, 4, "sensor_accel");
  const auto payload = [](std::uint64_t t, const Vector3d& v) {
    std::string s;
    UlogWriter::u64(&s, t + 3);
    UlogWriter::u64(&s, t);
    UlogWriter::u32(&s, 0x12345);
    for (const double c : {v.x(), v.y(), v.z(), 25.0}) UlogWriter::f32(&s, static_cast<float>(c));
    return s;
  };
  for (std::size_t k = 0; k < m.field.size(); ++k) {
    const auto t = static_cast<std::uint64_t>(2'000'000 + 100'000 * k);
    time_us->push_back(static_cast<double>(t));
    w.data(4, payload(t, m.force[k]));
    w.data(3, payload(t, raw_of(truth, m.field[k])));
  }
  return w.bytes();
}

// The value of parameter `name` in an exported ArduPilot (NAME,VALUE) or PX4 (tab-separated
// 1 1 NAME VALUE 9) parameter file; NaN when absent.
double param(const std::string& file, const std::string& name) {
  std::istringstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    for (char& c : line)
      if (c == ',' || c == '\t') c = ' ';
    std::istringstream fields(line);
    std::vector<std::string> f;
    for (std::string s; fields >> s;) f.push_back(s);
    for (std::size_t i = 0; i + 1 < f.size(); ++i)
      if (f[i] == name) return std::stod(f[i + 1]);
  }
  return NAN;
}

// The heading CSV's columns by header name.
std::vector<std::vector<double>> csv_columns(const std::string& csv,
                                             const std::vector<std::string>& names) {
  std::istringstream in(csv);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> header;
  std::istringstream h(line);
  for (std::string s; std::getline(h, s, ',');) header.push_back(s);
  std::vector<int> at;
  for (const auto& n : names) {
    const auto it = std::find(header.begin(), header.end(), n);
    EXPECT_NE(it, header.end()) << "no column " << n << " in " << line;
    at.push_back(static_cast<int>(it - header.begin()));
  }
  std::vector<std::vector<double>> out(names.size());
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::istringstream row(line);
    for (std::string s; std::getline(row, s, ',');) f.push_back(s);
    for (std::size_t i = 0; i < at.size(); ++i)
      out[i].push_back(at[i] >= 0 && static_cast<std::size_t>(at[i]) < f.size()
                           ? std::stod(f[static_cast<std::size_t>(at[i])])
                           : NAN);
  }
  return out;
}

std::string fmt_deg(double v) {
  std::ostringstream s;
  s << std::scientific << v;
  return s.str();
}

double angle_diff_deg(double a, double b) {
  return std::fabs(std::remainder(a - b, 360.0));
}

class LogUnitsCli : public CliTest {
 protected:
  static constexpr int kSamples = 400;
  LogUnitsCli() {
    std::mt19937_64 rng(3);
    truth_ = magcal::test::random_truth(rng, magcal::core::ModelKind::kFull, 1.0, 0.4, 1.3);
  }
  // The truth in `field_strength` units (mG: 500; gauss: 0.5).
  magcal::core::Calibration<double> truth_in(double field_strength) const {
    auto t = truth_;
    t.hard_iron *= field_strength;
    t.field_strength = field_strength;
    return t;
  }
  magcal::core::Calibration<double> truth_;
};

TEST_F(LogUnitsCli, DataflashCalibrationRecordsMgAndBodyFrameAndExportsWithoutOptions) {
  const auto truth = truth_in(500.0);
  Motion m = make_motion(kSamples, 500.0);
  std::vector<double> t_us;
  const std::string log = path("00000042.BIN");
  magcal::test::write_file(log, dataflash_log(m, truth, &t_us));
  const auto fit = run("fit -o " + path("cal.json") + " " + log);
  ASSERT_EQ(fit.code, 0) << fit.err;
  const auto j = read_json(path("cal.json"));
  EXPECT_EQ(j.value("units", ""), "mG");
  EXPECT_EQ(j.value("frame", ""), "ardupilot-body");
  const Vector3d b(j["hard_iron"][0].get<double>(), j["hard_iron"][1].get<double>(),
                   j["hard_iron"][2].get<double>());
  EXPECT_LT((b - truth.hard_iron).norm(), 1e-2) << b.transpose();

  // ArduPilot's own frame and unit: no --units, no --orientation; OFS = -b in mG.
  const auto ap = run("export " + path("cal.json") + " -f ardupilot");
  ASSERT_EQ(ap.code, 0) << ap.err;
  EXPECT_TRUE(contains(ap.err, "the exported parameters replace the old ones")) << ap.err;
  EXPECT_FALSE(contains(ap.err, "records no")) << ap.err;
  EXPECT_NEAR(param(ap.out, "COMPASS_OFS_X"), -b.x(), 1e-4 * std::fabs(b.x()) + 1e-3);
  EXPECT_NEAR(param(ap.out, "COMPASS_OFS_Z"), -b.z(), 1e-4 * std::fabs(b.z()) + 1e-3);

  // PX4 applies its parameters in the sensor frame: refused without the orientation...
  const auto refused = run("export " + path("cal.json") + " -f px4");
  EXPECT_EQ(refused.code, 4) << refused.err;
  EXPECT_TRUE(contains(refused.err, "--orientation")) << refused.err;
  // ...and rotated with it: ROTATION_YAW_90 takes the sensor's (x, y, z) to the body's (-y, x, z),
  // so the sensor-frame offset is (b_y, -b_x, b_z), in gauss.
  const auto px4 = run("export " + path("cal.json") + " -f px4 --orientation yaw-90");
  ASSERT_EQ(px4.code, 0) << px4.err;
  EXPECT_NEAR(param(px4.out, "CAL_MAG0_XOFF"), b.y() * 1e-3, 1e-6);
  EXPECT_NEAR(param(px4.out, "CAL_MAG0_YOFF"), -b.x() * 1e-3, 1e-6);
  EXPECT_NEAR(param(px4.out, "CAL_MAG0_ZOFF"), b.z() * 1e-3, 1e-6);

  // --compare records them too.
  const auto cmp = run("fit --compare --json -q " + log);
  ASSERT_EQ(cmp.code, 0) << cmp.err;
  const auto methods = nlohmann::json::parse(cmp.out).at("methods");
  for (const auto& rec : methods)
    if (!rec.contains("refusal")) EXPECT_EQ(rec.value("units", ""), "mG") << rec.dump();
}

TEST_F(LogUnitsCli, DataflashHeadingIsTheLogsOwnAttitude) {
  const auto truth = truth_in(500.0);
  Motion m = make_motion(kSamples, 500.0);
  std::vector<double> t_us;
  const std::string log = path("flight.BIN");
  magcal::test::write_file(log, dataflash_log(m, truth, &t_us));
  ASSERT_EQ(run("fit -q -o " + path("cal.json") + " " + log).code, 0);
  const auto h =
      run("heading -c " + path("cal.json") + " --filter none --keep-columns time_s " + log);
  ASSERT_EQ(h.code, 0) << h.err;
  const auto c = csv_columns(h.out, {"time_s", "heading_deg", "pitch_deg", "roll_deg"});
  ASSERT_EQ(c[0].size(), m.rpy_deg.size()) << "one row per MAG message";
  double worst_yaw = 0, worst_tilt = 0;
  for (std::size_t k = 0; k < c[0].size(); ++k) {
    EXPECT_NEAR(c[0][k] - c[0][0], (t_us[k] - t_us[0]) * 1e-6, 1e-6) << "row " << k;
    worst_yaw = std::max(worst_yaw, angle_diff_deg(c[1][k], m.rpy_deg[k].z()));
    worst_tilt = std::max(
        {worst_tilt, std::fabs(c[2][k] - m.rpy_deg[k].y()), std::fabs(c[3][k] - m.rpy_deg[k].x())});
  }
  // The ATT yaw the log holds (no declination in the simulated field), to the fit's accuracy.
  EXPECT_LT(worst_yaw, 0.05) << "largest |heading - ATT.Yaw|";
  EXPECT_LT(worst_tilt, 1e-3) << "pitch and roll from the log's IMU";
  RecordProperty("max_heading_minus_att_yaw_deg", fmt_deg(worst_yaw));
}

TEST_F(LogUnitsCli, UlogSensorMagRecordsGaussAndSensorFrameExportsToPx4AndHeading) {
  const auto truth = truth_in(0.5);
  Motion m = make_motion(kSamples, 0.5);
  std::vector<double> t_us;
  const std::string log = path("flight.ulg");
  magcal::test::write_file(log, ulog_log(m, truth, &t_us));
  const auto fit = run("fit -o " + path("cal.json") + " " + log);
  ASSERT_EQ(fit.code, 0) << fit.err;
  const auto j = read_json(path("cal.json"));
  EXPECT_EQ(j.value("units", ""), "gauss");
  EXPECT_EQ(j.value("frame", ""), "sensor");
  const Vector3d b(j["hard_iron"][0].get<double>(), j["hard_iron"][1].get<double>(),
                   j["hard_iron"][2].get<double>());
  EXPECT_LT((b - truth.hard_iron).norm(), 1e-5);

  const auto px4 = run("export " + path("cal.json") + " -f px4");
  ASSERT_EQ(px4.code, 0) << px4.err;
  EXPECT_TRUE(contains(px4.err, "the exported parameters replace the old ones")) << px4.err;
  EXPECT_NEAR(param(px4.out, "CAL_MAG0_XOFF"), b.x(), 1e-6);
  EXPECT_NEAR(param(px4.out, "CAL_MAG0_YOFF"), b.y(), 1e-6);

  // magcal batch reads it through the same dispatch: the same record, byte for byte.
  const auto batch = run("batch -q -d " + path("out") + " " + log);
  ASSERT_EQ(batch.code, 0) << batch.err;
  EXPECT_EQ(magcal::test::slurp(path("out/flight.json")), magcal::test::slurp(path("cal.json")));

  // --location's field strength is in the log's gauss, not uT.
  const auto loc =
      run("fit -o " + path("cal_loc.json") + " --location 47.37,8.54,0.4 --date 2026-06-01 " + log);
  ASSERT_EQ(loc.code, 0) << loc.err;
  EXPECT_TRUE(contains(loc.err, " gauss from wmm")) << loc.err;
  EXPECT_NEAR(read_json(path("cal_loc.json")).at("field_strength").get<double>(), 0.48, 0.02);

  // Heading: the log's rows, times and sensor_accel, and the attitude it was written with.
  const auto h =
      run("heading -c " + path("cal.json") + " --filter none --keep-columns time_s " + log);
  ASSERT_EQ(h.code, 0) << h.err;
  const auto c = csv_columns(h.out, {"time_s", "heading_deg", "pitch_deg", "roll_deg"});
  ASSERT_EQ(c[0].size(), m.rpy_deg.size());
  double worst_yaw = 0, worst_tilt = 0;
  for (std::size_t k = 0; k < c[0].size(); ++k) {
    EXPECT_NEAR(c[0][k] - c[0][0], (t_us[k] - t_us[0]) * 1e-6, 1e-6) << "row " << k;
    worst_yaw = std::max(worst_yaw, angle_diff_deg(c[1][k], m.rpy_deg[k].z()));
    worst_tilt = std::max(
        {worst_tilt, std::fabs(c[2][k] - m.rpy_deg[k].y()), std::fabs(c[3][k] - m.rpy_deg[k].x())});
  }
  EXPECT_LT(worst_yaw, 0.05);
  EXPECT_LT(worst_tilt, 1e-3);
}

TEST_F(LogUnitsCli, CaptureRecordsMicroteslaAndExplicitUnitsWin) {
  const std::string capture = MAGCAL_TEST_DATA_DIR "/serial/raw_and_uni.txt";
  const auto fit = run("fit -q -o " + path("cal.json") + " " + capture);
  ASSERT_EQ(fit.code, 0) << fit.err;
  EXPECT_EQ(read_json(path("cal.json")).value("units", ""), "uT");
  EXPECT_FALSE(read_json(path("cal.json")).contains("frame"));
  const auto given = run("fit -q --units nT -o " + path("cal_nt.json") + " " + capture);
  ASSERT_EQ(given.code, 0) << given.err;
  EXPECT_EQ(read_json(path("cal_nt.json")).value("units", ""), "nT");
  EXPECT_TRUE(contains(given.err, "gives its samples in uT, and --units says nT")) << given.err;
  // Delimited text says no unit: none recorded.
  const auto csv = run("fit -q -o " + path("cal_csv.json") + " '" + magcal::test::kQmc + "'");
  ASSERT_EQ(csv.code, 0) << csv.err;
  EXPECT_FALSE(read_json(path("cal_csv.json")).contains("units"));
}

}  // namespace
