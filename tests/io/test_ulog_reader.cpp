// The PX4 ULog reader (magcal/io/ulog_reader.hpp), format detection and the input dispatch
// (magcal/io/read_input.hpp): against pyulog's CSV exports of two real logs (tests/data/px4,
// SOURCE.md), and against logs written here with known contents (support/ulog_writer.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "../support/files.hpp"
#include "../support/ulog_writer.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/log_samples.hpp"
#include "magcal/io/read_input.hpp"
#include "magcal/io/ulog_reader.hpp"

namespace {

using magcal::io::InputError;
using magcal::io::InputErrorKind;
using magcal::io::InputFormat;
using magcal::io::LogSamples;
using magcal::io::LogSelection;
using magcal::test::UlogWriter;

const std::string kPx4Dir = MAGCAL_TEST_DATA_DIR "/px4/";

std::vector<std::vector<double>> read_csv(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> r;
    std::stringstream ss(line);
    for (std::string f; std::getline(ss, f, ',');) r.push_back(std::stod(f));
    rows.push_back(r);
  }
  return rows;
}

/// pyulog's CSV prints floats with 6 significant digits (%g).
bool same6(double csv, double v) {
  return std::abs(csv - v) <= 5.01e-6 * std::max(std::abs(csv), 1e-30) + 1e-12;
}

LogSamples read_bytes(const UlogWriter& w, const LogSelection& sel = {}) {
  const auto& b = w.bytes();
  return magcal::io::read_ulog_bytes(
      std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(b.data()), b.size()),
      "test.ulg", sel);
}

InputError read_error(const UlogWriter& w, const LogSelection& sel = {}) {
  try {
    read_bytes(w, sel);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError";
  return InputError("", 0, 0, "");
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

constexpr const char* kMagFormat =
    "sensor_mag:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;float "
    "y;float z;float temperature;uint8_t[4] _padding0;";

/// sensor_mag's payload: timestamp, timestamp_sample, device_id, x, y, z, temperature (the
/// trailing padding left out, as PX4's logger does).
std::string mag_payload(std::uint64_t t, std::uint64_t ts, float x, float y, float z) {
  std::string s;
  UlogWriter::u64(&s, t);
  UlogWriter::u64(&s, ts);
  UlogWriter::u32(&s, 0x12345);
  for (const float v : {x, y, z, 25.0f}) UlogWriter::f32(&s, v);
  return s;
}

/// A log with two sensor_mag instances (msg ids 3 and 4) and a vehicle_magnetometer (5).
UlogWriter two_instances() {
  UlogWriter w(1'000'000);
  w.flag_bits()
      .format(kMagFormat)
      .format(
          "vehicle_magnetometer:uint64_t timestamp;uint64_t timestamp_sample;float[3] "
          "magnetometer_ga;")
      .info("char[5] sys_name", "PX4xx")
      .param("CAL_MAG0_XOFF", 0.125f)
      .param("CAL_MAG0_YOFF", -0.25f)
      .param("CAL_MAG0_ZOFF", 0.5f)
      .param_int("CAL_MAG0_ID", 0x12345)
      .add(0, 3, "sensor_mag")
      .add(1, 4, "sensor_mag")
      .add(0, 5, "vehicle_magnetometer");
  for (int i = 0; i < 3; ++i) {
    const auto t = static_cast<std::uint64_t>(1'100'000 + 10'000 * i);
    w.data(3, mag_payload(t + 5, t, 0.1f * i, 0.2f, -0.3f));
    if (i < 2) w.data(4, mag_payload(t + 7, t + 2, 1.0f, 2.0f * i, 3.0f));
    std::string vm;
    UlogWriter::u64(&vm, t + 9);
    UlogWriter::u64(&vm, t);
    for (const float v : {0.4f, 0.5f, 0.5f + static_cast<float>(i)}) UlogWriter::f32(&vm, v);
    w.data(5, vm);
  }
  return w;
}

// pyulog's export of sensor_combined from the PX4 sample flight, rows where the magnetometer
// changed: the reader's samples, runs of the same value merged, are the CSV's rows value for
// value, and each run's first message holds the CSV's accelerometer and gyroscope.
TEST(UlogReader, Px4SampleFlightMatchesPyulogCsv) {
  const LogSamples s = magcal::io::read_ulog(kPx4Dir + "sample_sensor_combined.ulg");
  const auto csv = read_csv(kPx4Dir + "sample_ulg_sensor_combined_mag.csv");
  ASSERT_EQ(csv.size(), 5997u);
  EXPECT_EQ(s.format, InputFormat::kUlog);
  EXPECT_EQ(s.mag.source, "sensor_combined[0]");
  EXPECT_EQ(s.mag_units, "gauss");
  EXPECT_EQ(s.mag_frame, "px4-body");
  EXPECT_TRUE(s.mag_already_corrected);
  ASSERT_EQ(s.mag.values.size(), 6759u);  // one per new magnetometer time stamp
  ASSERT_EQ(s.mag.time_s.size(), s.mag.values.size());
  ASSERT_EQ(s.mag.byte_offsets.size(), s.mag.values.size());
  // The accelerometer and gyroscope of the same messages, by byte offset.
  std::map<std::uint64_t, std::size_t> accel_at, gyro_at;
  for (std::size_t i = 0; i < s.accel.values.size(); ++i) accel_at[s.accel.byte_offsets[i]] = i;
  for (std::size_t i = 0; i < s.gyro.values.size(); ++i) gyro_at[s.gyro.byte_offsets[i]] = i;
  EXPECT_EQ(s.gyro.values.size(), 17070u);  // every message has a new gyroscope sample
  std::size_t row = 0;
  for (std::size_t i = 0; i < s.mag.values.size(); ++i) {
    if (i > 0 && s.mag.values[i] == s.mag.values[i - 1]) continue;
    ASSERT_LT(row, csv.size()) << "more distinct values than the CSV's rows";
    const auto& c = csv[row];
    for (int k = 0; k < 3; ++k) {
      EXPECT_TRUE(same6(c[4 + k], s.mag.values[i][k]))
          << "row " << row << " axis " << k << ": " << c[4 + k] << " vs " << s.mag.values[i][k];
      const std::uint64_t at = s.mag.byte_offsets[i];
      ASSERT_TRUE(gyro_at.count(at));
      EXPECT_TRUE(same6(c[7 + k], s.gyro.values[gyro_at[at]][k])) << "gyro row " << row;
      if (accel_at.count(at))
        EXPECT_TRUE(same6(c[1 + k], s.accel.values[accel_at[at]][k])) << "accel row " << row;
    }
    ++row;
  }
  EXPECT_EQ(row, csv.size());
  // The corrected topic warns, naming the log's offsets (tests/data/px4/SOURCE.md).
  ASSERT_FALSE(s.warnings.empty());
  EXPECT_TRUE(has(s.warnings[0], "sensor_combined[0]")) << s.warnings[0];
  EXPECT_TRUE(has(s.warnings[0], "CAL_MAG0_XOFF = 0.0282473")) << s.warnings[0];
  EXPECT_TRUE(has(s.warnings[0], "CAL_MAG0_YOFF = -0.200208")) << s.warnings[0];
  EXPECT_TRUE(has(s.warnings[0], "CAL_MAG0_ZOFF = -0.136905")) << s.warnings[0];
  // Times: seconds from the header's time stamp, increasing.
  for (std::size_t i = 1; i < s.mag.time_s.size(); ++i)
    ASSERT_GT(s.mag.time_s[i], s.mag.time_s[i - 1]);
  EXPECT_GT(s.mag.time_s.back() - s.mag.time_s.front(), 60.0);  // a 69 s flight
}

// The CubeOrange bench log: vehicle_magnetometer against pyulog's export, sample for sample and
// time for time; without a topic the two sensor_mag instances are ambiguous.
TEST(UlogReader, SmallLogVehicleMagnetometerMatchesPyulogCsv) {
  const std::string path = kPx4Dir + "sample_log_small_mag.ulg";
  LogSelection sel;
  sel.topic = "vehicle_magnetometer";
  const LogSamples s = magcal::io::read_ulog(path, sel);
  const auto csv = read_csv(kPx4Dir + "sample_log_small_vehicle_magnetometer.csv");
  ASSERT_EQ(s.mag.values.size(), csv.size());
  EXPECT_EQ(csv.size(), 319u);
  // The header's start time: the first sample's CSV time stamp less its time_s.
  const double start_us = csv[0][0] - s.mag.time_s[0] * 1e6;
  for (std::size_t i = 0; i < csv.size(); ++i) {
    for (int k = 0; k < 3; ++k)
      EXPECT_TRUE(same6(csv[i][1 + k], s.mag.values[i][k])) << "row " << i << " axis " << k;
    EXPECT_NEAR(start_us + s.mag.time_s[i] * 1e6, csv[i][0], 1.0) << "row " << i;
  }
  EXPECT_TRUE(s.mag_already_corrected);
  const InputError e = [&] {
    try {
      magcal::io::read_ulog(path);
    } catch (const InputError& x) {
      return x;
    }
    return InputError("", 0, 0, "");
  }();
  EXPECT_EQ(e.kind(), InputErrorKind::kAmbiguousSeries);
  EXPECT_TRUE(has(e.what(), "sensor_mag instance 0: 6 samples")) << e.what();
  EXPECT_TRUE(has(e.what(), "sensor_mag instance 1: 6 samples")) << e.what();
  EXPECT_TRUE(has(e.what(), "vehicle_magnetometer instance 0: 319 samples")) << e.what();
}

TEST(UlogReader, MultiInstanceTopicAndInstance) {
  const UlogWriter w = two_instances();
  const InputError e = read_error(w);
  EXPECT_EQ(e.kind(), InputErrorKind::kAmbiguousSeries);
  EXPECT_TRUE(has(e.what(), "test.ulg: 2 instances of topic 'sensor_mag'")) << e.what();
  EXPECT_TRUE(has(e.what(), "sensor_mag instance 0: 3 samples (raw, sensor frame)")) << e.what();
  EXPECT_TRUE(has(e.what(), "sensor_mag instance 1: 2 samples")) << e.what();
  EXPECT_TRUE(has(e.what(), "vehicle_magnetometer instance 0: 3 samples")) << e.what();

  LogSelection one;
  one.instance = 1;
  const LogSamples s = read_bytes(w, one);
  EXPECT_EQ(s.mag.source, "sensor_mag[1]");
  EXPECT_EQ(s.mag_frame, "sensor");
  EXPECT_FALSE(s.mag_already_corrected);
  ASSERT_EQ(s.mag.values.size(), 2u);
  EXPECT_EQ(s.mag.values[1], Eigen::Vector3d(1.0, 2.0, 3.0));
  // timestamp_sample, from the header's start (1 s): 1.1 s + 2 us + 10 ms.
  EXPECT_DOUBLE_EQ(s.mag.time_s[1], 0.110002);
  EXPECT_TRUE(s.warnings.empty());

  LogSelection zero;
  zero.topic = "sensor_mag";
  zero.instance = 0;
  const LogSamples s0 = read_bytes(w, zero);
  ASSERT_EQ(s0.mag.values.size(), 3u);
  EXPECT_EQ(s0.mag.values[2], Eigen::Vector3d(0.2f, 0.2f, -0.3f));

  LogSelection vm;
  vm.topic = "vehicle_magnetometer";
  const LogSamples v = read_bytes(w, vm);
  ASSERT_EQ(v.mag.values.size(), 3u);
  EXPECT_EQ(v.mag.values[2], Eigen::Vector3d(0.4f, 0.5f, 2.5f));
  EXPECT_TRUE(v.mag_already_corrected);
  ASSERT_EQ(v.warnings.size(), 1u);
  EXPECT_TRUE(has(v.warnings[0], "vehicle_magnetometer[0]")) << v.warnings[0];
  EXPECT_TRUE(
      has(v.warnings[0], "CAL_MAG0_XOFF = 0.125, CAL_MAG0_YOFF = -0.25, CAL_MAG0_ZOFF = 0.5"))
      << v.warnings[0];

  LogSelection missing;
  missing.topic = "sensor_mag";
  missing.instance = 7;
  EXPECT_TRUE(has(read_error(w, missing).what(), "no instance 7 of topic 'sensor_mag'"));
  LogSelection unknown;
  unknown.topic = "sensor_baro";
  const InputError u = read_error(w, unknown);
  EXPECT_EQ(u.kind(), InputErrorKind::kAmbiguousSeries);
  EXPECT_TRUE(has(u.what(), "'sensor_baro' is not a magnetometer topic")) << u.what();
}

// One sample per new time stamp; a removed subscription's data is no longer read; nested types
// before the fields shift them; log strings, syncs and dropouts are read past.
TEST(UlogReader, TimestampsNestedTypesAndOtherMessages) {
  UlogWriter w(0);
  w.flag_bits()
      .format("inner:uint16_t a;uint8_t[2] b;")
      .format("sensor_mag:uint64_t timestamp;inner[2] pad;double x;double y;double z;")
      .add(0, 1, "sensor_mag");
  const auto payload = [](std::uint64_t t, double x) {
    std::string s;
    UlogWriter::u64(&s, t);
    s += std::string(8, '\x7F');  // inner[2]: 2 x 4 bytes
    for (const double v : {x, -x, 2 * x}) {
      std::uint64_t u;
      std::memcpy(&u, &v, 8);
      UlogWriter::u64(&s, u);
    }
    return s;
  };
  w.data(1, payload(100, 1.5))
      .data(1, payload(100, 9.0))  // the same time stamp: not a new sample
      .log_string("hello")
      .sync()
      .data(1, payload(200, 2.5))
      .dropout(40)
      .message('R', std::string("\x01\x00", 2))
      .data(1, payload(300, 3.5));  // after R: an unknown msg_id
  const LogSamples s = read_bytes(w);
  ASSERT_EQ(s.mag.values.size(), 2u);
  EXPECT_EQ(s.mag.values[0], Eigen::Vector3d(1.5, -1.5, 3.0));
  EXPECT_EQ(s.mag.values[1], Eigen::Vector3d(2.5, -2.5, 5.0));
  EXPECT_DOUBLE_EQ(s.mag.time_s[1], 200e-6);
  ASSERT_EQ(s.warnings.size(), 2u);
  EXPECT_TRUE(has(s.warnings[0], "1 dropout (40 ms in all)")) << s.warnings[0];
  EXPECT_TRUE(has(s.warnings[1], "skipped 1 data message of a msg_id")) << s.warnings[1];
}

// sensor_combined: the magnetometer's time is timestamp + magnetometer_timestamp_relative, and a
// relative time of 0x7FFFFFFF means no new sample.
TEST(UlogReader, SensorCombinedRelativeTimestamps) {
  UlogWriter w(0);
  w.format(
       "sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;int32_t "
       "accelerometer_timestamp_relative;float[3] accelerometer_m_s2;uint32_t "
       "accelerometer_integral_dt;int32_t magnetometer_timestamp_relative;float[3] "
       "magnetometer_ga;")
      .add(0, 9, "sensor_combined");
  const auto payload = [](std::uint64_t t, std::int32_t mag_rel, float m) {
    std::string s;
    UlogWriter::u64(&s, t);
    for (const float g : {0.01f, 0.02f, 0.03f}) UlogWriter::f32(&s, g);
    UlogWriter::u32(&s, 4000);
    UlogWriter::u32(&s, static_cast<std::uint32_t>(-5));
    for (const float a : {0.5f, -0.25f, -9.75f}) UlogWriter::f32(&s, a);
    UlogWriter::u32(&s, 4000);
    UlogWriter::u32(&s, static_cast<std::uint32_t>(mag_rel));
    for (const float v : {m, 0.25f, 0.5f}) UlogWriter::f32(&s, v);
    return s;
  };
  w.data(9, payload(1000, -300, 0.1f))
      .data(9, payload(2000, -1300, 0.1f))  // the same magnetometer sample (700 us)
      .data(9, payload(3000, 0x7FFFFFFF, 0.7f))
      .data(9, payload(4000, -100, 0.2f));
  const LogSamples s = read_bytes(w);
  ASSERT_EQ(s.mag.values.size(), 2u);
  EXPECT_DOUBLE_EQ(s.mag.time_s[0], 700e-6);
  EXPECT_DOUBLE_EQ(s.mag.time_s[1], 3900e-6);
  EXPECT_EQ(s.mag.values[1], Eigen::Vector3d(0.2f, 0.25, 0.5));
  ASSERT_EQ(s.accel.values.size(), 4u);
  EXPECT_DOUBLE_EQ(s.accel.time_s[0], 995e-6);
  EXPECT_EQ(s.accel.values[0], Eigen::Vector3d(0.5, -0.25, -9.75));
  ASSERT_EQ(s.gyro.values.size(), 4u);
  EXPECT_EQ(s.gyro.values[3], Eigen::Vector3d(0.01f, 0.02f, 0.03f));
  EXPECT_EQ(s.mag.source, "sensor_combined[0]");
  EXPECT_EQ(s.accel.source, "sensor_combined[0]");
  ASSERT_EQ(s.warnings.size(), 1u);
  EXPECT_TRUE(has(s.warnings[0], "the log holds no CAL_MAGn_XOFF/YOFF/ZOFF")) << s.warnings[0];
}

// A log cut off inside a message reads up to the last whole one with a warning at its offset;
// so does a zero-filled tail.
TEST(UlogReader, TruncatedLogsReadToTheLastWholeMessage) {
  const UlogWriter full = two_instances();
  LogSelection vm;
  vm.topic = "vehicle_magnetometer";
  const std::string& b = full.bytes();
  const std::size_t cut = b.size() - 5;  // inside the last vehicle_magnetometer message
  const LogSamples whole = read_bytes(full, vm);
  const std::string shorter = b.substr(0, cut);
  const auto read_str = [&](const std::string& bytes) {
    return magcal::io::read_ulog_bytes(
        std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(bytes.data()),
                                       bytes.size()),
        "cut.ulg", vm);
  };
  const LogSamples s = read_str(shorter);
  ASSERT_EQ(s.mag.values.size(), whole.mag.values.size() - 1);
  const std::size_t last_start = b.size() - (3 + 2 + 28);
  ASSERT_EQ(s.warnings.size(), 2u);  // the corrected topic, then the cut
  EXPECT_TRUE(has(s.warnings[1], "cut.ulg: byte " + std::to_string(last_start) +
                                     ": the log ends inside a 'D' (0x44) message (30 bytes, 25 "
                                     "present); read up to the last whole message"))
      << s.warnings[1];
  // Cut inside a message header.
  EXPECT_TRUE(has(read_str(b.substr(0, last_start + 2)).warnings[1], "inside a message header"));
  // A zero-filled tail.
  const LogSamples z = read_str(b + std::string(4096, '\0'));
  ASSERT_EQ(z.mag.values.size(), whole.mag.values.size());
  EXPECT_TRUE(
      has(z.warnings.back(), "byte " + std::to_string(b.size()) + ": the log ends in zero bytes"))
      << z.warnings.back();
}

// Bad bytes: "FILE: byte OFFSET: what was found; what was expected".
TEST(UlogReader, BadBytesNameTheOffset) {
  {
    UlogWriter w = two_instances();
    const std::size_t at = w.size();
    w.raw(std::string("\x04\x00\x5A\x01\x02\x03\x04", 7));
    const InputError e = read_error(w);
    EXPECT_EQ(e.kind(), InputErrorKind::kBadLog);
    EXPECT_EQ(std::string(e.what()),
              "test.ulg: byte " + std::to_string(at + 2) +
                  ": found message type 'Z' (0x5A); expected one of B F I M P Q A R D L C S O");
  }
  {
    UlogWriter w(0);
    w.format("sensor_mag:uint64_t timestamp;float[3 x;");
    EXPECT_TRUE(has(read_error(w).what(),
                    "test.ulg: byte 16: format 'sensor_mag': field type "
                    "'float[3'; expected 'TYPE[N]'"))
        << read_error(w).what();
  }
  {
    UlogWriter w(0);
    w.format(kMagFormat).add(0, 1, "sensor_mag").data(1, std::string(20, '\0'));
    const InputError e = read_error(w);
    EXPECT_TRUE(has(e.what(),
                    "data message ('D') for sensor_mag[0] with 20 bytes of data; its "
                    "format needs at least 32"))
        << e.what();
  }
  {
    UlogWriter w(0);
    w.add(0, 1, "sensor_mag");
    EXPECT_TRUE(has(read_error(w).what(), "which no format message ('F') defines"));
  }
  {
    UlogWriter w(0);
    w.flag_bits(0x02);
    EXPECT_TRUE(has(read_error(w).what(), "byte 27: incompatible flag bits 02 00"));
  }
  {
    UlogWriter w(0);
    w.format(kMagFormat).message('S', "12345678");
    EXPECT_TRUE(has(read_error(w).what(), "sync message ('S') without its magic bytes"));
  }
  {
    UlogWriter w(0);
    w.format(kMagFormat);
    const InputError e = read_error(w);
    EXPECT_EQ(e.kind(), InputErrorKind::kNoData);
    EXPECT_TRUE(has(e.what(), "no magnetometer samples")) << e.what();
  }
  const std::string not_ulog = "mx,my,mz\n1,2,3\n";
  try {
    magcal::io::read_ulog_bytes(
        std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(not_ulog.data()),
                                       not_ulog.size()),
        "x.csv");
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_TRUE(has(e.what(), "x.csv: byte 0: found no ULog file magic")) << e.what();
  }
}

// Appended data (flag bit 0): a message cut short at the appended offset is dropped and reading
// goes on there.
TEST(UlogReader, AppendedData) {
  UlogWriter w(0);
  // The offset is filled in once known: flag bits are the first message, 43 bytes from byte 16.
  w.flag_bits(0x01, 0).format(kMagFormat).add(0, 2, "sensor_mag");
  w.data(2, mag_payload(10, 10, 1, 2, 3));
  std::string bytes = w.bytes();
  // A message header and part of a body, then the appended section.
  const std::string partial = std::string("\x30\x00\x44\x02\x00", 5);
  bytes += partial;
  const std::uint64_t appended = bytes.size();
  for (int k = 0; k < 8; ++k)
    bytes[16 + 3 + 16 + k] = static_cast<char>((appended >> (8 * k)) & 0xFF);
  UlogWriter tail(0);
  tail.data(2, mag_payload(20, 20, 4, 5, 6));
  bytes += tail.bytes().substr(16);
  const LogSamples s = magcal::io::read_ulog_bytes(
      std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(bytes.data()),
                                     bytes.size()),
      "appended.ulg");
  ASSERT_EQ(s.mag.values.size(), 2u);
  EXPECT_EQ(s.mag.values[1], Eigen::Vector3d(4, 5, 6));
  EXPECT_EQ(s.mag.byte_offsets[1], appended);
}

TEST(DetectFormat, ByContent) {
  using magcal::io::detect_format;
  const auto fmt_of = [](const std::string& s) {
    return detect_format(
        std::span<const unsigned char>(reinterpret_cast<const unsigned char*>(s.data()), s.size()));
  };
  EXPECT_EQ(fmt_of(UlogWriter(5).bytes()), InputFormat::kUlog);
  EXPECT_EQ(fmt_of(std::string("\xA3\x95\x80\x80\x59", 5)), InputFormat::kDataflash);
  EXPECT_EQ(fmt_of(std::string("\xA3\x95\x81", 3)), InputFormat::kDelimitedText);
  EXPECT_EQ(fmt_of("Raw:1,2,3,4,5,6,7,8,9\n"), InputFormat::kSerialCapture);
  EXPECT_EQ(fmt_of("starting sketch\r\nUni:0.1,0.2,9.8,0,0,0,30,-4,12\r\n"),
            InputFormat::kSerialCapture);
  EXPECT_EQ(fmt_of("mx,my,mz\nRaw is not at a line start: Raw:1\n"), InputFormat::kDelimitedText);
  EXPECT_EQ(fmt_of(std::string(5000, 'x') + "\nRaw:1,2,3"), InputFormat::kDelimitedText);
  EXPECT_EQ(fmt_of(""), InputFormat::kDelimitedText);
  EXPECT_EQ(fmt_of("ULog"), InputFormat::kDelimitedText);
  EXPECT_STREQ(magcal::io::to_string(InputFormat::kUlog), "ulog");
}

// The dispatch serves a log as a table: time_s, mag, accel and gyro interpolated to the
// magnetometer's times, --columns and extra columns by name, the axis remap.
TEST(ReadInput, LogAsATable) {
  magcal::test::TempDir dir("read_input");
  UlogWriter w(0);
  w.format(kMagFormat)
      .format("sensor_accel:uint64_t timestamp;uint64_t timestamp_sample;float x;float y;float z;")
      .add(0, 1, "sensor_mag")
      .add(0, 2, "sensor_accel");
  // The accelerometer at 0 us: (0, 0, 0), at 1000 us: (10, -20, 30).
  const auto accel = [](std::uint64_t t, float x, float y, float z) {
    std::string a;
    UlogWriter::u64(&a, t + 1);
    UlogWriter::u64(&a, t);
    for (const float v : {x, y, z}) UlogWriter::f32(&a, v);
    return a;
  };
  w.data(2, accel(0, 0, 0, 0)).data(2, accel(1000, 10, -20, 30));
  w.data(1, mag_payload(300, 250, 0.5f, 0.25f, -1.0f));
  const auto path = dir.write("flight.log", w.bytes());
  EXPECT_EQ(magcal::io::detect_file_format(path.string()), InputFormat::kUlog);

  magcal::io::ReaderOptions ro;
  ro.axes = magcal::io::AxisRemap::parse("y,-x,z");
  ro.extra_columns.resize(2);
  ro.extra_columns[0].names = {"t", "time_s"};
  ro.extra_columns[1].names = {"heading_deg"};
  magcal::io::InputReader r(path.string(), ro);
  EXPECT_EQ(r.format(), InputFormat::kUlog);
  const auto& info = r.info();
  EXPECT_EQ(info.header, (std::vector<std::string>{"time_s", "mag_x", "mag_y", "mag_z", "acc_x",
                                                   "acc_y", "acc_z"}));
  EXPECT_TRUE(info.has_accel);
  ASSERT_TRUE(info.extra_columns[0].column.has_value());
  EXPECT_EQ(*info.extra_columns[0].column, 0u);
  EXPECT_FALSE(info.extra_columns[1].column.has_value());
  magcal::io::Row row;
  ASSERT_TRUE(r.next(row));
  EXPECT_EQ(row.mag, Eigen::Vector3d(0.25, -0.5, -1.0));
  EXPECT_TRUE(row.accel.isApprox(Eigen::Vector3d(2.5, -5, 7.5)));  // a quarter of the way
  EXPECT_DOUBLE_EQ(row.extra[0], 250e-6);
  EXPECT_TRUE(std::isnan(row.extra[1]));
  EXPECT_EQ(row.line, 1u);
  EXPECT_EQ(row.text, "0.00025,0.5,0.25,-1,2.5,-5,7.5");
  EXPECT_FALSE(r.next(row));
  ASSERT_NE(r.log(), nullptr);
  EXPECT_EQ(r.log()->accel.source, "sensor_accel[0]");

  magcal::io::ReaderOptions by_name;
  by_name.columns = "acc_x,acc_y,ACC_Z";
  magcal::io::InputReader r2(path.string(), by_name);
  ASSERT_TRUE(r2.next(row));
  EXPECT_TRUE(row.mag.isApprox(Eigen::Vector3d(2.5, -5, 7.5)));
  magcal::io::ReaderOptions bad;
  bad.columns = "mag_x,mag_y,mag_w";
  try {
    magcal::io::InputReader r3(path.string(), bad);
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.kind(), InputErrorKind::kBadColumns);
    EXPECT_TRUE(has(e.what(), "magnetometer column 'mag_w' is not in this log's table"))
        << e.what();
  }
  // A CSV goes to the text reader.
  const auto csv = dir.write("m.csv", "mx,my,mz\n1,2,3\n");
  magcal::io::InputReader t(csv.string(), {});
  EXPECT_EQ(t.format(), InputFormat::kDelimitedText);
  ASSERT_TRUE(t.next(row));
  EXPECT_EQ(row.mag, Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(t.log(), nullptr);
  // A DataFlash log goes to the DataFlash reader (this one ends inside its first FMT message).
  const auto bin = dir.write("00000042.BIN", std::string("\xA3\x95\x80\x59\x80", 5));
  try {
    magcal::io::InputReader d(bin.string(), {});
    ADD_FAILURE();
  } catch (const InputError& e) {
    EXPECT_EQ(e.kind(), InputErrorKind::kNoData);
    EXPECT_TRUE(has(e.what(), "found no MAG message in 5 bytes")) << e.what();
  }
}

}  // namespace
