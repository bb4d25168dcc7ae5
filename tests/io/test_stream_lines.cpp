// The serial line parser (magcal/io/stream_lines.hpp) and the capture reader
// (magcal/io/serial_capture.hpp), against values worked out by hand from MotionCal's documented
// scales (imuread.h: G_PER_COUNT 1/8192, DEG_PER_SEC_PER_COUNT 1/16, UT_PER_COUNT 0.1) and
// Adafruit's unified units (m/s^2, rad/s, uT).
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <string>

#include "magcal/io/input_error.hpp"
#include "magcal/io/serial_capture.hpp"
#include "magcal/io/stream_lines.hpp"

namespace {

using magcal::io::LineKind;
using magcal::io::StreamFormat;
using magcal::io::StreamLineParser;

TEST(StreamLines, RawLineInMotionCalsCounts) {
  StreamLineParser p;
  const auto l = p.parse("Raw:8192,-4096,0,16,-32,160,123,-456,7890\r\n");
  ASSERT_EQ(l.kind, LineKind::kSample);
  EXPECT_EQ(p.format(), StreamFormat::kMotionCalRaw);
  EXPECT_EQ(p.mag_units().value_or(""), "uT");
  // 0.1 uT per count.
  EXPECT_DOUBLE_EQ(l.mag.x(), 12.3);
  EXPECT_DOUBLE_EQ(l.mag.y(), -45.6);
  EXPECT_DOUBLE_EQ(l.mag.z(), 789.0);
  // 8192 counts per g; g = 9.80665 m/s^2.
  ASSERT_TRUE(l.accel);
  EXPECT_DOUBLE_EQ(l.accel->x(), 9.80665);
  EXPECT_DOUBLE_EQ(l.accel->y(), -9.80665 / 2);
  // 16 counts per deg/s, in rad/s.
  ASSERT_TRUE(l.gyro);
  EXPECT_DOUBLE_EQ(l.gyro->x(), std::numbers::pi / 180);
  EXPECT_DOUBLE_EQ(l.gyro->z(), 10 * std::numbers::pi / 180);
}

TEST(StreamLines, UniLinesAndTheOtherKindOnce) {
  StreamLineParser p;
  // Adafruit's calibration example prints Raw: then Uni: for each sample: Uni: came first here.
  auto l = p.parse("Uni:0.12,-9.79,0.33,0.0012,-0.0030,0.0100,21.50,-3.25,-40.06");
  ASSERT_EQ(l.kind, LineKind::kSample);
  EXPECT_EQ(p.format(), StreamFormat::kAdafruitUni);
  EXPECT_DOUBLE_EQ(l.mag.x(), 21.5);
  EXPECT_DOUBLE_EQ(l.mag.z(), -40.06);
  EXPECT_DOUBLE_EQ(l.accel->y(), -9.79);
  EXPECT_DOUBLE_EQ(l.gyro->z(), 0.01);
  EXPECT_EQ(p.parse("Raw:1,2,3,4,5,6,215,-32,-400").kind, LineKind::kOther);
  EXPECT_EQ(p.parse("Magnitude: 9.81").kind, LineKind::kOther);
  EXPECT_EQ(p.parse("1,2,3").kind, LineKind::kOther);
}

TEST(StreamLines, MalformedRawLineSaysWhatWasExpected) {
  StreamLineParser p;
  auto l = p.parse("Raw:1,2,3,4,5,6,7,8");
  EXPECT_EQ(l.kind, LineKind::kBadSample);
  EXPECT_NE(l.problem.find("nine comma-separated integers"), std::string::npos) << l.problem;
  EXPECT_EQ(p.parse("Raw:1,2,3,4,5,6,7,8,9.5").kind, LineKind::kBadSample);
  EXPECT_EQ(p.format(), StreamFormat::kUnknown);
}

TEST(StreamLines, CalibrationEchoWithItsPrecision) {
  StreamLineParser p;
  auto l = p.parse("Cal1:0.000,0.000,0.000,0.000,0.000,0.000,-12.345,6.700,30.125,48.21");
  ASSERT_EQ(l.kind, LineKind::kCal1);
  ASSERT_EQ(l.cal.size(), 10u);
  EXPECT_DOUBLE_EQ(l.cal[6], -12.345);
  EXPECT_EQ(l.cal_decimals[6], 3);
  EXPECT_EQ(l.cal_decimals[9], 2);
  l = p.parse("Cal2:1.0012,0.0100,-0.0030,0.0100,0.9900,0.0021,-0.0030,0.0021,1.0090");
  ASSERT_EQ(l.kind, LineKind::kCal2);
  EXPECT_DOUBLE_EQ(l.cal[4], 0.99);
  EXPECT_EQ(p.parse("Cal2:1,2").kind, LineKind::kOther);
}

TEST(StreamLines, CsvHeaderThenRows) {
  StreamLineParser p;
  EXPECT_EQ(p.parse("booting...").kind, LineKind::kOther);
  EXPECT_EQ(p.parse("t,ax,ay,az,mx,my,mz").kind, LineKind::kHeader);
  auto l = p.parse("0.01,0.1,0.2,9.8,11.5,-2.25,40");
  ASSERT_EQ(l.kind, LineKind::kSample);
  EXPECT_EQ(l.mag, Eigen::Vector3d(11.5, -2.25, 40));
  ASSERT_TRUE(l.accel);
  EXPECT_EQ(*l.accel, Eigen::Vector3d(0.1, 0.2, 9.8));
  EXPECT_EQ(p.mag_column_names()[1], "my");
  EXPECT_FALSE(p.mag_units());
  EXPECT_EQ(p.parse("0.02,0.1,0.2").kind, LineKind::kBadSample);
}

TEST(StreamLines, BareLinesOfThreeSixNine) {
  for (const auto& [line, mag] :
       {std::pair{"1 2 3", Eigen::Vector3d(1, 2, 3)},
        std::pair{"0.1,0.2,9.8,4,5,6", Eigen::Vector3d(4, 5, 6)},
        std::pair{"0.1;0.2;9.8;0;0;0;-7;8;9", Eigen::Vector3d(-7, 8, 9)}}) {
    StreamLineParser p;
    const auto l = p.parse(line);
    ASSERT_EQ(l.kind, LineKind::kSample) << line;
    EXPECT_EQ(l.mag, mag) << line;
    EXPECT_EQ(p.format(), StreamFormat::kBareNumbers);
  }
  StreamLineParser p;
  EXPECT_EQ(p.parse("1 2 3 4").kind, LineKind::kOther);  // 4 numbers: not a sample format
  EXPECT_EQ(p.parse("1 2 3").kind, LineKind::kSample);
  EXPECT_EQ(p.parse("1 2 3 4 5 6").kind, LineKind::kBadSample);
}

TEST(StreamLines, ColumnsAndAxesOptions) {
  magcal::io::StreamOptions o;
  o.columns = "3,1,2";
  o.axes = magcal::io::AxisRemap::parse("x,-y,-z");
  StreamLineParser p(o);
  const auto l = p.parse("10,20,30,40");
  ASSERT_EQ(l.kind, LineKind::kSample);
  EXPECT_EQ(l.mag, Eigen::Vector3d(30, -10, -20));
}

TEST(SerialCapture, RawLinesAmongTheSketchsOtherLines) {
  const std::string text =
      "w,-1,2,3,4,5,6,7,8\n"  // the capture started mid-line
      "Adafruit AHRS calibration\n"
      "Raw:0,0,8192,0,0,0,100,-200,300\r\n"
      "Uni:0.00,0.00,9.81,0.0000,0.0000,0.0000,10.00,-20.00,30.00\r\n"
      "Cal1:0.000,0.000,0.000,0.000,0.000,0.000,0.000,0.000,0.000,50.000\r\n"
      "Raw:0,0,8192,0,0,0,101,-199,298\r\n"
      "Raw:0,0,81\r\n";  // and stopped mid-line
  const auto s = magcal::io::read_serial_capture_text(text, "cap.txt");
  EXPECT_EQ(s.format, magcal::io::InputFormat::kSerialCapture);
  ASSERT_EQ(s.mag.values.size(), 2u);
  EXPECT_DOUBLE_EQ(s.mag.values[1].x(), 10.1);
  EXPECT_DOUBLE_EQ(s.mag.values[1].z(), 29.8);
  EXPECT_EQ(s.mag.byte_offsets[0], text.find("Raw:"));
  EXPECT_EQ(s.accel.values.size(), 2u);
  EXPECT_DOUBLE_EQ(s.accel.values[0].z(), 9.80665);
  EXPECT_EQ(s.mag_units.value_or(""), "uT");
  EXPECT_EQ(s.mag.source, "Raw: lines");
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_NE(s.warnings[0].find("cap.txt: skipped 1 malformed 'Raw:' line"), std::string::npos)
      << s.warnings[0];
  EXPECT_NE(s.warnings[0].find("line 7"), std::string::npos) << s.warnings[0];
}

TEST(SerialCapture, NoSampleLineIsAnErrorThatSaysWhatWasExpected) {
  try {
    (void)magcal::io::read_serial_capture_text("hello\nworld\n", "cap.txt");
    FAIL() << "no error";
  } catch (const magcal::io::InputError& e) {
    EXPECT_EQ(e.kind(), magcal::io::InputErrorKind::kNoData);
    EXPECT_NE(std::string(e.what()).find("cap.txt: no 'Raw:' or 'Uni:' sample lines"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW((void)magcal::io::read_serial_capture("/nonexistent/cap.txt"),
               magcal::io::InputError);
}

}  // namespace
