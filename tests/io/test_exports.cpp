// The exports against their consumers: each exported file is parsed back and applied with the
// consumer's own documented formula, written here from that project's documentation and source
// (not by calling magcal's code), in double; the result must reproduce magcal's m_cal = W (m - b)
// (core::Calibration::apply, what magcal apply prints) to 1e-6 F per component, in the
// consumer's units.
//   ArduPilot (AP_Compass_Backend::correct_field): field = M (s (raw + OFS)), mGauss, body frame.
//   PX4 (calibration::Magnetometer::Correct): field = R_rot (S (raw - OFF)), gauss, S in the
//     sensor frame.
//   MotionCal / Adafruit_Sensor_Calibration::calibrate: field = S (raw - V), uT.
//   C header: magcal_apply, compiled with -std=c99 -Wall -Wextra -Werror -pedantic and run.
#include "magcal/io/exports.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "../support/consumers.hpp"
#include "../support/files.hpp"
#include "../support/motioncal_decode.hpp"
#include "magcal/io/frames.hpp"
#include "magcal/io/motioncal_packet.hpp"

namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;
using magcal::io::CalibrationRecord;
using magcal::io::export_calibration;
using magcal::io::ExportFormat;
using magcal::io::ExportOptions;
using magcal::io::ExportRefused;
using magcal::test::ardupilot_apply;
using magcal::test::ardupilot_params;
using magcal::test::px4_apply;
using magcal::test::px4_params;

// A full calibration in counts (0.1 uT per count, as MotionCal's Raw: lines): F = 480 counts =
// 48 uT = 480 mG, offsets of a few hundred mG.
CalibrationRecord truth_record(const std::string& units = "counts", double cpg = 1000.0) {
  CalibrationRecord r;
  r.calibration.hard_iron = {123.5, -456.25, 789.0};
  r.calibration.soft_iron << 1.06, 0.031, -0.012, 0.031, 0.95, 0.024, -0.012, 0.024, 0.995;
  r.calibration.field_strength = 480.0;
  r.calibration.model = magcal::core::ModelKind::kFull;
  r.method = "ml";
  r.units = units;
  if (units == "counts") r.counts_per_gauss = cpg;
  return r;
}

// Raw samples near the calibrated sphere (the raw ellipsoid), in the calibration's units.
std::vector<Vector3d> raw_samples(const magcal::core::Calibration<double>& c, int n = 200) {
  std::mt19937 rng(7);
  std::normal_distribution<double> g;
  const Matrix3d winv = c.soft_iron.inverse();
  std::vector<Vector3d> out;
  for (int i = 0; i < n; ++i) {
    const Vector3d u = Vector3d(g(rng), g(rng), g(rng)).normalized();
    out.push_back(c.hard_iron + winv * (u * c.field_strength * (1.0 + 0.01 * g(rng))));
  }
  return out;
}

ExportOptions options(ExportFormat f) {
  ExportOptions o;
  o.format = f;
  o.source_name = "cal.json";
  return o;
}

TEST(Exports, ArdupilotReproducesApplyInMilligauss) {
  const CalibrationRecord rec = truth_record();
  const double k = 1.0;  // mG per count at 1000 counts per gauss
  for (const int instance : {1, 2, 3}) {
    ExportOptions o = options(ExportFormat::kArdupilot);
    o.instance = instance;
    o.frame = "ardupilot-body";
    const auto res = export_calibration(rec, o);
    EXPECT_TRUE(res.warnings.empty()) << res.warnings.front();
    const auto p = ardupilot_params(res.contents);
    const std::string sfx = instance == 1 ? "" : std::to_string(instance);
    EXPECT_EQ(p.size(), 10u);
    EXPECT_EQ(p.at("COMPASS_SCALE" + sfx), 1.0);
    const double f_mg = rec.calibration.field_strength * k;
    for (const Vector3d& raw : raw_samples(rec.calibration)) {
      const Vector3d expected = rec.calibration.apply(raw) * k;
      const Vector3d got = ardupilot_apply(p, sfx, raw * k);
      for (int i = 0; i < 3; ++i) ASSERT_NEAR(got[i], expected[i], 1e-6 * f_mg) << instance;
    }
  }
}

TEST(Exports, PX4ReproducesApplyInGauss) {
  const CalibrationRecord rec = truth_record("uT");  // 0.01 gauss per uT
  for (const int slot : {0, 3}) {
    ExportOptions o = options(ExportFormat::kPx4);
    o.instance = slot;
    o.frame = "sensor";
    const auto p = px4_params(export_calibration(rec, o).contents);
    EXPECT_EQ(p.size(), 9u);
    const double f_g = rec.calibration.field_strength * 0.01;
    for (const Vector3d& raw : raw_samples(rec.calibration)) {
      const Vector3d expected = rec.calibration.apply(raw) * 0.01;
      const Vector3d got = px4_apply(p, slot, raw * 0.01);
      for (int i = 0; i < 3; ++i) ASSERT_NEAR(got[i], expected[i], 1e-6 * f_g);
    }
  }
}

// A calibration in ArduPilot's body frame exported to PX4, which applies CAL_MAGn_* in the
// sensor frame and rotates after: with the orientation given, PX4's body-frame output is
// magcal's.
TEST(Exports, FramesAreConvertedWithTheOrientation) {
  CalibrationRecord rec = truth_record("mG");
  rec.frame = "ardupilot-body";
  const Matrix3d r = magcal::io::parse_orientation("roll-180-yaw-90");
  ExportOptions o = options(ExportFormat::kPx4);
  EXPECT_THROW(export_calibration(rec, o), ExportRefused);
  o.orientation = r;
  const auto p = px4_params(export_calibration(rec, o).contents);
  const double f_g = rec.calibration.field_strength * 1e-3;
  for (const Vector3d& raw_body : raw_samples(rec.calibration)) {
    const Vector3d raw_sensor_g = r.transpose() * raw_body * 1e-3;
    const Vector3d got = r * px4_apply(p, 0, raw_sensor_g);  // CAL_MAG0_ROT = roll-180-yaw-90
    const Vector3d expected = rec.calibration.apply(raw_body) * 1e-3;
    for (int i = 0; i < 3; ++i) ASSERT_NEAR(got[i], expected[i], 1e-6 * f_g);
  }
  // And back: a sensor-frame calibration to ArduPilot, whose raw field is R times the sensor's.
  rec.frame = "sensor";
  ExportOptions a = options(ExportFormat::kArdupilot);
  EXPECT_THROW(export_calibration(rec, a), ExportRefused);
  a.orientation = r;
  const auto ap = ardupilot_params(export_calibration(rec, a).contents);
  for (const Vector3d& raw_sensor : raw_samples(rec.calibration)) {
    const Vector3d got = ardupilot_apply(ap, "", r * raw_sensor);
    const Vector3d expected = r * rec.calibration.apply(raw_sensor);
    for (int i = 0; i < 3; ++i)
      ASSERT_NEAR(got[i], expected[i], 1e-6 * rec.calibration.field_strength);
  }
}

// The rotation names follow ArduPilot's Vector3::rotate (AP_Math/vector3.cpp):
// ROTATION_YAW_90: (x, y, z) -> (-y, x, z); ROTATION_ROLL_180_YAW_90: -> (y, x, -z);
// ROTATION_PITCH_270: -> (-z, y, x); and PX4's ROTATION_ROLL_270_YAW_90 (rotation.cpp):
// -> (-z, x, -y).
TEST(Exports, RotationNamesMatchArdupilot) {
  const Vector3d v(1, 2, 3);
  const auto near = [](const Vector3d& a, const Vector3d& b) { return (a - b).norm() < 1e-12; };
  EXPECT_TRUE(near(magcal::io::parse_orientation("yaw-90") * v, Vector3d(-2, 1, 3)));
  EXPECT_TRUE(near(magcal::io::parse_orientation("roll-180-yaw-90") * v, Vector3d(2, 1, -3)));
  EXPECT_TRUE(near(magcal::io::parse_orientation("pitch-270") * v, Vector3d(-3, 2, 1)));
  EXPECT_TRUE(near(magcal::io::parse_orientation("roll-270-yaw-90") * v, Vector3d(-3, 1, -2)));
  EXPECT_TRUE(near(magcal::io::parse_orientation("none") * v, v));
  EXPECT_TRUE(near(magcal::io::parse_orientation("0,-1,0,1,0,0,0,0,1") * v, Vector3d(-2, 1, 3)));
  EXPECT_THROW(magcal::io::parse_orientation("yaw-90-roll-180"), std::invalid_argument);
  EXPECT_THROW(magcal::io::parse_orientation("1,0,0,0,1,0,0,0,2"), std::invalid_argument);
  EXPECT_THROW(magcal::io::parse_orientation("sideways"), std::invalid_argument);
}

TEST(Exports, MotionCalPacketReproducesApplyInMicrotesla) {
  const CalibrationRecord rec = truth_record("counts", 1000.0);  // 0.1 uT per count
  for (const bool hex : {false, true}) {
    ExportOptions o = options(ExportFormat::kMotionCal);
    o.hex = hex;
    const auto res = export_calibration(rec, o);
    EXPECT_EQ(res.binary, !hex);
    std::vector<std::uint8_t> bytes;
    if (hex) {
      std::istringstream in(res.contents);
      std::string byte;
      while (in >> byte) bytes.push_back(static_cast<std::uint8_t>(std::stoul(byte, nullptr, 16)));
    } else {
      bytes.assign(res.contents.begin(), res.contents.end());
    }
    ASSERT_EQ(bytes.size(), 68u);
    EXPECT_EQ(magcal::io::crc16_a001(bytes), 0);
    const auto d = magcal::test::decode_motioncal(bytes.data());
    EXPECT_EQ(d.signature[0], 117);
    EXPECT_EQ(d.signature[1], 84);
    EXPECT_DOUBLE_EQ(d.b_ut, 48.0);
    const double f_ut = 48.0;
    for (const Vector3d& raw : raw_samples(rec.calibration)) {
      const Vector3d expected = rec.calibration.apply(raw) * 0.1;
      for (int i = 0; i < 3; ++i) {
        double got = 0;
        for (int j = 0; j < 3; ++j) got += double(d.w[i][j]) * (raw[j] * 0.1 - double(d.v_ut[j]));
        ASSERT_NEAR(got, expected[i], 1e-6 * f_ut);
      }
    }
  }
}

}  // namespace

namespace {

// The numbers of `name`'s initialiser in a C header ("static const float NAME... = {...};").
std::vector<double> c_array(const std::string& header, const std::string& name) {
  const auto at = header.find(name);
  EXPECT_NE(at, std::string::npos) << name;
  const auto open = header.find('{', at), close = header.find(';', at);
  std::string body = header.substr(open, close - open);
  std::vector<double> out;
  const std::regex number("[-+0-9.eE]+f");
  for (auto it = std::sregex_iterator(body.begin(), body.end(), number);
       it != std::sregex_iterator(); ++it)
    out.push_back(std::stod(it->str()));
  return out;
}

// Compiles the header with a C99 program that applies it to `raws` and prints the results;
// the printed rows (the C compiler's float arithmetic).
std::vector<Vector3d> run_c_header(const std::string& header, const std::vector<Vector3d>& raws) {
  const auto num = [](double v) {
    char text[40];
    std::snprintf(text, sizeof text, "%.9g", v);
    return std::string(text);
  };
  magcal::test::TempDir dir("c_header");
  magcal::test::write_file(dir.dir() / "magcal_calibration.h", header);
  std::string main = "#include <stdio.h>\n#include \"magcal_calibration.h\"\nint main(void) {\n";
  main += "  static const float raw[][3] = {\n";
  for (const Vector3d& r : raws)
    main += "    {" + num(r.x()) + ", " + num(r.y()) + ", " + num(r.z()) + "},\n";
  main +=
      "  };\n  size_t i;\n  for (i = 0; i < sizeof raw / sizeof raw[0]; ++i) {\n"
      "    float x = raw[i][0], y = raw[i][1], z = raw[i][2];\n"
      "    magcal_apply(&x, &y, &z);\n    printf(\"%.9g %.9g %.9g\\n\", x, y, z);\n  }\n"
      "  return MAGCAL_FIELD_STRENGTH > 0 ? 0 : 1;\n}\n";
  magcal::test::write_file(dir.dir() / "main.c", main);
  const std::string exe = (dir.dir() / "main").string();
  const std::string cmd = std::string(MAGCAL_TEST_CC) +
                          " -std=c99 -Wall -Wextra -Werror -pedantic -o '" + exe + "' '" +
                          (dir.dir() / "main.c").string() + "' 2>&1 && '" + exe + "' > '" +
                          (dir.dir() / "out.txt").string() + "'";
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << "\n" << main;
  std::istringstream in(magcal::test::slurp(dir.dir() / "out.txt"));
  std::vector<Vector3d> out;
  double x = 0, y = 0, z = 0;
  while (in >> x >> y >> z) out.emplace_back(x, y, z);
  return out;
}

TEST(Exports, CAndArduinoHeadersCompileAndReproduceApply) {
  const CalibrationRecord rec = truth_record("counts", 1000.0);
  std::vector<Vector3d> raws = raw_samples(rec.calibration, 50);
  for (Vector3d& r : raws) r = r.array().round();  // whole counts: exact in float and in text
  for (const ExportFormat f : {ExportFormat::kC, ExportFormat::kArduino}) {
    const double k = f == ExportFormat::kC ? 1.0 : 0.1;  // arduino: uT
    const std::string header = export_calibration(rec, options(f)).contents;
    // The constants parsed back, applied in double: to 1e-6 F.
    const std::vector<double> b = c_array(header, "magcal_hard_iron"),
                              w = c_array(header, "magcal_soft_iron");
    ASSERT_EQ(b.size(), 3u);
    ASSERT_EQ(w.size(), 9u);
    const double f_out = rec.calibration.field_strength * k;
    std::vector<Vector3d> c_in;
    for (const Vector3d& r : raws) c_in.push_back(r * k);
    const std::vector<Vector3d> c_out = run_c_header(header, c_in);
    ASSERT_EQ(c_out.size(), raws.size());
    for (std::size_t n = 0; n < raws.size(); ++n) {
      const Vector3d expected = rec.calibration.apply(raws[n]) * k;
      for (int i = 0; i < 3; ++i) {
        double got = 0;
        for (int j = 0; j < 3; ++j) got += w[3 * i + j] * (raws[n][j] * k - b[j]);
        ASSERT_NEAR(got, expected[i], 1e-6 * f_out);
        // The compiled float function: float rounding of terms of size |raw - b| ~ 2 F.
        EXPECT_NEAR(c_out[n][i], expected[i], 1e-5 * f_out);
      }
    }
  }
}

TEST(Exports, RefusesWithWhatToPass) {
  const auto refusal = [](const CalibrationRecord& rec, ExportOptions o) {
    try {
      export_calibration(rec, o);
    } catch (const ExportRefused& e) {
      return std::string(e.what());
    }
    return std::string("not refused");
  };
  CalibrationRecord none = truth_record("");
  const std::string m = refusal(none, options(ExportFormat::kArdupilot));
  EXPECT_NE(m.find("cal.json: the calibration records no units"), std::string::npos) << m;
  EXPECT_NE(m.find("pass --units U"), std::string::npos) << m;
  // The C header needs none; --units declares them.
  EXPECT_NO_THROW(export_calibration(none, options(ExportFormat::kC)));
  ExportOptions declared = options(ExportFormat::kPx4);
  declared.units = "uT";
  EXPECT_NO_THROW(export_calibration(none, declared));
  CalibrationRecord counts = truth_record("counts");
  counts.counts_per_gauss.reset();
  EXPECT_NE(refusal(counts, options(ExportFormat::kMotionCal)).find("pass --counts-per-gauss N"),
            std::string::npos);
  ExportOptions contra = options(ExportFormat::kPx4);
  contra.units = "gauss";
  EXPECT_NE(refusal(truth_record("uT"), contra).find("contradicts"), std::string::npos);
  CalibrationRecord body = truth_record("uT");
  body.frame = "ardupilot-body";
  EXPECT_NE(refusal(body, options(ExportFormat::kPx4)).find("pass --orientation"),
            std::string::npos);
}

// ArduPilot's limits: an offset beyond COMPASS_OFFS_MAX's default is exported with a warning;
// a W whose diagonal is beyond DIA < 5 gets COMPASS_SCALE (within ArduPilot's 1.5), and the
// round trip still holds.
TEST(Exports, ArdupilotLimitsWarnAndScaleMends) {
  CalibrationRecord rec = truth_record("mG");
  rec.calibration.hard_iron.x() = 2500;
  auto res = export_calibration(rec, options(ExportFormat::kArdupilot));
  ASSERT_EQ(res.warnings.size(), 1u);
  EXPECT_NE(res.warnings[0].find("COMPASS_OFS_X = -2500 mGauss is beyond ArduPilot's offset "
                                 "limit COMPASS_OFFS_MAX (default 1800)"),
            std::string::npos)
      << res.warnings[0];
  rec = truth_record("mG");
  rec.calibration.soft_iron *= 6.0;  // diagonal about 6 > 5
  rec.calibration.field_strength *= 6.0 / 4.0;
  res = export_calibration(rec, options(ExportFormat::kArdupilot));
  const auto p = ardupilot_params(res.contents);
  EXPECT_EQ(p.at("COMPASS_SCALE"), 1.5);
  EXPECT_LT(p.at("COMPASS_DIA_X"), 5.0);
  for (const Vector3d& raw : raw_samples(rec.calibration)) {
    const Vector3d expected = rec.calibration.apply(raw);
    const Vector3d got = ardupilot_apply(p, "", raw);
    for (int i = 0; i < 3; ++i)
      ASSERT_NEAR(got[i], expected[i], 1e-6 * rec.calibration.field_strength);
  }
  rec.calibration.soft_iron *= 10.0;  // beyond what COMPASS_SCALE can mend
  res = export_calibration(rec, options(ExportFormat::kArdupilot));
  ASSERT_FALSE(res.warnings.empty());
  EXPECT_NE(res.warnings[0].find("outside ArduPilot's calibrator limits 0.2 < DIA < 5"),
            std::string::npos)
      << res.warnings[0];
}

// json: today's calibration file, with the declared units and frame recorded; it loads back.
TEST(Exports, JsonRecordsDeclaredUnitsAndFrame) {
  CalibrationRecord rec = truth_record("");
  ExportOptions o = options(ExportFormat::kJson);
  o.units = "gauss";
  o.frame = "sensor";
  const auto back =
      magcal::io::parse_calibration(export_calibration(rec, o).contents, "export.json");
  EXPECT_EQ(back.units, "gauss");
  EXPECT_EQ(back.frame, "sensor");
  EXPECT_EQ(back.calibration.hard_iron, rec.calibration.hard_iron);
  EXPECT_EQ(back.calibration.soft_iron, rec.calibration.soft_iron);
}

}  // namespace
