// The ArduPilot DataFlash reader against real logs (checked with a decoder written here from the
// published message format, not with the reader), and against logs this test writes with a known
// raw field and a known old calibration applied by ArduPilot's documented formula.
#include "magcal/io/dataflash_reader.hpp"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "../support/dataflash_writer.hpp"
#include "../support/files.hpp"
#include "../support/synthetic.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/io/input_error.hpp"

namespace {

using magcal::io::DataflashLog;
using magcal::io::DataflashOptions;
using magcal::io::InputError;
using magcal::io::InputErrorKind;
using magcal::io::read_dataflash;
using magcal::test::BinWriter;
using magcal::test::make_dataflash_log;
using magcal::test::SyntheticDataflash;

std::string data_file(const std::string& name) {
  return std::string(MAGCAL_TEST_DATA_DIR) + "/dataflash/" + name;
}

// ---------------------------------------------------------------------------------------------
// An independent decoder (the DataFlash format as ArduPilot documents it: messages of 0xA3 0x95
// TYPE and the fields of the type's FMT; FMT itself is type 128, 89 bytes, "BBnNZ").

struct Message {
  std::string name;
  std::size_t offset = 0;
  std::map<std::string, double> num;
  std::map<std::string, std::string> text;
};

struct Decoded {
  std::vector<Message> messages;
  std::size_t tail = 0;  // bytes left over at the end
};

Decoded decode(const std::string& bytes) {
  struct Fmt {
    int length;
    std::string name, format;
    std::vector<std::string> columns;
  };
  std::map<int, Fmt> fmts;
  fmts[128] = {89, "FMT", "BBnNZ", {"Type", "Length", "Name", "Format", "Columns"}};
  const auto* d = reinterpret_cast<const unsigned char*>(bytes.data());
  auto str = [&](std::size_t at, std::size_t n) {
    std::string s(bytes.substr(at, n));
    return s.substr(0, s.find('\0'));
  };
  Decoded out;
  std::size_t i = 0;
  while (i + 3 <= bytes.size()) {
    EXPECT_EQ(d[i], 0xA3);
    EXPECT_EQ(d[i + 1], 0x95);
    const Fmt& f = fmts.at(d[i + 2]);
    if (i + static_cast<std::size_t>(f.length) > bytes.size()) break;
    Message m;
    m.name = f.name;
    m.offset = i;
    std::size_t p = i + 3;
    for (std::size_t k = 0; k < f.format.size(); ++k) {
      const std::string& c = f.columns[k];
      auto get = [&](auto v) {
        std::memcpy(&v, d + p, sizeof v);
        p += sizeof v;
        return static_cast<double>(v);
      };
      switch (f.format[k]) {
        case 'b':
          m.num[c] = get(std::int8_t{});
          break;
        case 'B':
        case 'M':
          m.num[c] = get(std::uint8_t{});
          break;
        case 'h':
          m.num[c] = get(std::int16_t{});
          break;
        case 'H':
          m.num[c] = get(std::uint16_t{});
          break;
        case 'i':
          m.num[c] = get(std::int32_t{});
          break;
        case 'I':
          m.num[c] = get(std::uint32_t{});
          break;
        case 'f':
          m.num[c] = get(float{});
          break;
        case 'd':
          m.num[c] = get(double{});
          break;
        case 'q':
          m.num[c] = get(std::int64_t{});
          break;
        case 'Q':
          m.num[c] = get(std::uint64_t{});
          break;
        case 'c':
          m.num[c] = get(std::int16_t{}) / 100;
          break;
        case 'C':
          m.num[c] = get(std::uint16_t{}) / 100;
          break;
        case 'e':
          m.num[c] = get(std::int32_t{}) / 100;
          break;
        case 'E':
          m.num[c] = get(std::uint32_t{}) / 100;
          break;
        case 'L':
          m.num[c] = get(std::int32_t{}) * 1e-7;
          break;
        case 'n':
          m.text[c] = str(p, 4);
          p += 4;
          break;
        case 'N':
          m.text[c] = str(p, 16);
          p += 16;
          break;
        case 'Z':
          m.text[c] = str(p, 64);
          p += 64;
          break;
        case 'a':
          p += 64;
          break;
        default:
          ADD_FAILURE() << "type " << f.format[k];
          return out;
      }
    }
    if (m.name == "FMT") {
      Fmt g{static_cast<int>(m.num["Length"]), m.text["Name"], m.text["Format"], {}};
      std::string cols = m.text["Columns"];
      for (std::size_t s = 0, e; s <= cols.size(); s = e + 1) {
        e = cols.find(',', s);
        if (e == std::string::npos) e = cols.size();
        g.columns.push_back(cols.substr(s, e - s));
      }
      fmts[static_cast<int>(m.num["Type"])] = g;
    }
    out.messages.push_back(std::move(m));
    i += static_cast<std::size_t>(f.length);
  }
  out.tail = bytes.size() - i;
  return out;
}

std::map<std::string, double> params_of(const Decoded& d) {
  std::map<std::string, double> p;
  for (const auto& m : d.messages)
    if (m.name == "PARM") p[m.text.at("Name")] = m.num.at("Value");
  return p;
}

std::vector<const Message*> mags_of(const Decoded& d, int instance) {
  std::vector<const Message*> v;
  for (const auto& m : d.messages)
    if (m.name == "MAG" && m.num.at("I") == instance) v.push_back(&m);
  return v;
}

Eigen::Vector3d xyz(const Message& m, const char* x, const char* y, const char* z) {
  return {m.num.at(x), m.num.at(y), m.num.at(z)};
}

std::size_t count(const Decoded& d, const std::string& name) {
  std::size_t n = 0;
  for (const auto& m : d.messages) n += m.name == name;
  return n;
}

bool has_warning(const DataflashLog& log, const std::string& part) {
  for (const auto& w : log.samples.warnings)
    if (w.find(part) != std::string::npos) return true;
  return false;
}

// ---------------------------------------------------------------------------------------------
// Real logs.

TEST(DataflashReader, BenchLogCountsValuesAndParametersMatchAnIndependentDecode) {
  const std::string path = data_file("ardusub_log_tools_small.BIN");
  const Decoded d = decode(magcal::test::slurp(path));
  EXPECT_EQ(d.tail, 0u);
  const auto params = params_of(d);
  DataflashOptions keep;
  keep.autopilot_corrected = true;
  const DataflashLog log = read_dataflash(path, keep);
  // The counts the source's notes give, and the independent decode's.
  EXPECT_EQ(log.message_counts.at("MAG"), 474u);
  EXPECT_EQ(log.message_counts.at("IMU"), 594u);
  EXPECT_EQ(log.message_counts.at("ATT"), 237u);
  EXPECT_EQ(log.message_counts.at("PARM"), 876u);
  EXPECT_EQ(log.message_counts.at("FMT"), 152u);
  for (const auto& [name, n] : log.message_counts) EXPECT_EQ(n, count(d, name)) << name;
  EXPECT_EQ(log.mag_instances, (std::map<int, std::size_t>{{0, 237}, {1, 237}}));
  EXPECT_EQ(log.bytes_skipped, 0u);
  EXPECT_FALSE(log.truncated);
  EXPECT_EQ(log.bytes_read, 294039u);
  EXPECT_EQ(log.parameters, params);
  EXPECT_EQ(log.parameters.at("AHRS_ORIENTATION"), 16);

  const auto mag0 = mags_of(d, 0);
  ASSERT_EQ(log.samples.mag.values.size(), mag0.size());
  EXPECT_EQ(log.samples.mag.source, "MAG[0]");
  EXPECT_EQ(log.samples.mag_units, "mG");
  EXPECT_EQ(log.samples.mag_frame, "ardupilot-body");
  EXPECT_TRUE(log.samples.mag_already_corrected);
  // The first sample as the notes give it, then every sample as the independent decode has it.
  EXPECT_EQ(log.samples.mag.values.front(), Eigen::Vector3d(-140, 63, 900));
  for (std::size_t k = 0; k < mag0.size(); ++k) {
    EXPECT_EQ(log.samples.mag.values[k], xyz(*mag0[k], "MagX", "MagY", "MagZ")) << k;
    EXPECT_EQ(log.samples.mag.byte_offsets[k], mag0[k]->offset);
  }
  // Times: seconds from the first time stamp of the log, increasing.
  for (std::size_t k = 1; k < mag0.size(); ++k)
    EXPECT_NEAR(log.samples.mag.time_s[k] - log.samples.mag.time_s[k - 1],
                (mag0[k]->num.at("TimeUS") - mag0[k - 1]->num.at("TimeUS")) * 1e-6, 1e-9);

  // IMU: accelerometer m/s^2 (about g at rest), gyroscope rad/s; ATT in degrees.
  std::vector<const Message*> imu, att;
  for (const auto& m : d.messages) {
    if (m.name == "IMU") imu.push_back(&m);
    if (m.name == "ATT") att.push_back(&m);
  }
  ASSERT_EQ(log.samples.accel.values.size(), imu.size());
  ASSERT_EQ(log.samples.gyro.values.size(), imu.size());
  EXPECT_EQ(log.samples.accel.values.back(), xyz(*imu.back(), "AccX", "AccY", "AccZ"));
  EXPECT_EQ(log.samples.gyro.values.front(), xyz(*imu.front(), "GyrX", "GyrY", "GyrZ"));
  EXPECT_NEAR(log.samples.accel.values.front().norm(), 9.8, 0.1);
  ASSERT_EQ(log.samples.attitude.values.size(), att.size());
  EXPECT_EQ(log.samples.attitude.values.back(), xyz(*att.back(), "Roll", "Pitch", "Yaw"));
  EXPECT_NEAR(log.samples.attitude.values.front().z(), 213.9, 0.15);  // yaw, from the notes

  // By default the offsets are taken out: raw = logged - COMPASS_OFS (DIA 1, ODI 0, SCALE 0).
  const DataflashLog raw = read_dataflash(path);
  EXPECT_FALSE(raw.samples.mag_already_corrected);
  const Eigen::Vector3d ofs(params.at("COMPASS_OFS_X"), params.at("COMPASS_OFS_Y"),
                            params.at("COMPASS_OFS_Z"));
  for (std::size_t k = 0; k < mag0.size(); ++k)
    EXPECT_LT((raw.samples.mag.values[k] - (xyz(*mag0[k], "MagX", "MagY", "MagZ") - ofs)).norm(),
              1e-9);
  EXPECT_TRUE(has_warning(raw, "COMPASS_OFS_X/Y/Z = (-40.3284, 251.292, 363.938)"));
  EXPECT_TRUE(has_warning(raw, "AHRS_ORIENTATION = 16"));
  EXPECT_TRUE(has_warning(raw, "also holds instance 1"));

  // Instance 1, with its own parameters (COMPASS_PRIO2_ID = COMPASS_DEV_ID2).
  DataflashOptions one;
  one.instance = 1;
  const DataflashLog second = read_dataflash(path, one);
  const auto mag1 = mags_of(d, 1);
  ASSERT_EQ(second.samples.mag.values.size(), mag1.size());
  const Eigen::Vector3d ofs2(params.at("COMPASS_OFS2_X"), params.at("COMPASS_OFS2_Y"),
                             params.at("COMPASS_OFS2_Z"));
  EXPECT_EQ(xyz(*mag1[0], "MagX", "MagY", "MagZ"), Eigen::Vector3d(-52, 86, 1048));
  EXPECT_LT((second.samples.mag.values[0] - (Eigen::Vector3d(-52, 86, 1048) - ofs2)).norm(), 1e-9);
  EXPECT_EQ(second.samples.mag.source, "MAG[1]");
}

TEST(DataflashReader, YawCircleUndoesOffsetsSoftIronAndScale) {
  const std::string path = data_file("flightdata_pilot_0004.BIN");
  const Decoded d = decode(magcal::test::slurp(path));
  EXPECT_EQ(d.tail, 3u);  // a header without its body: the log was cut
  const auto p = params_of(d);
  const DataflashLog log = read_dataflash(path);
  EXPECT_TRUE(log.truncated);
  EXPECT_TRUE(has_warning(log, "byte 1429501: the log ends inside a message of type"));
  EXPECT_EQ(log.bytes_skipped, 0u);
  EXPECT_EQ(log.message_counts.at("MAG"), 979u);
  EXPECT_EQ(log.message_counts.at("ATT"), 2375u);
  EXPECT_EQ(log.message_counts.at("PARM"), 1084u);
  EXPECT_EQ(log.message_counts.at("FMT"), 161u);
  EXPECT_TRUE(log.samples.accel.values.empty());
  EXPECT_EQ(log.samples.attitude.values.size(), 2375u);

  // ArduPilot's correction, written here from its documented behaviour: field = M * (scale *
  // (raw + OFS)) + motor, M the symmetric matrix of DIA (diagonal) and ODI (off-diagonal).
  // Re-applying it to what the reader undid must give back the logged field.
  Eigen::Matrix3d m;
  m << p.at("COMPASS_DIA_X"), p.at("COMPASS_ODI_X"), p.at("COMPASS_ODI_Y"),  //
      p.at("COMPASS_ODI_X"), p.at("COMPASS_DIA_Y"), p.at("COMPASS_ODI_Z"),   //
      p.at("COMPASS_ODI_Y"), p.at("COMPASS_ODI_Z"), p.at("COMPASS_DIA_Z");
  const Eigen::Vector3d ofs(p.at("COMPASS_OFS_X"), p.at("COMPASS_OFS_Y"), p.at("COMPASS_OFS_Z"));
  const double scale = p.at("COMPASS_SCALE");
  EXPECT_NEAR(scale, 1.12899, 1e-5);
  const auto mags = mags_of(d, 0);
  ASSERT_EQ(log.samples.mag.values.size(), mags.size());
  EXPECT_EQ(xyz(*mags[0], "MagX", "MagY", "MagZ"), Eigen::Vector3d(235, 43, 449));
  for (std::size_t k = 0; k < mags.size(); ++k) {
    const Eigen::Vector3d redo =
        m * (scale * (log.samples.mag.values[k] + ofs)) + xyz(*mags[k], "MOX", "MOY", "MOZ");
    EXPECT_LT((redo - xyz(*mags[k], "MagX", "MagY", "MagZ")).norm(), 1e-9) << k;
  }
  EXPECT_TRUE(has_warning(log, "COMPASS_SCALE = 1.12899"));
  EXPECT_TRUE(has_warning(log, "after COMPASS_ORIENT = 8"));
  ASSERT_TRUE(log.correction);
  EXPECT_LT((log.correction->matrix() - m).norm(), 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Logs written by the test.

double max_rel_err(const std::vector<Eigen::Vector3d>& got,
                   const std::vector<Eigen::Vector3d>& want) {
  EXPECT_EQ(got.size(), want.size());
  double e = 0;
  for (std::size_t k = 0; k < got.size() && k < want.size(); ++k)
    e = std::max(e, (got[k] - want[k]).norm() / want[k].norm());
  return e;
}

TEST(DataflashReader, UndoesAKnownOldCalibrationToTheRawFieldAndTheFitRecoversTheTruth) {
  magcal::test::TempDir dir("dataflash");
  const SyntheticDataflash s = make_dataflash_log('f', 400);
  const std::string path = magcal::test::write_file(dir.path("00000042.BIN"), s.bytes).string();
  const DataflashLog log = read_dataflash(path);
  EXPECT_EQ(log.samples.format, magcal::io::InputFormat::kDataflash);
  EXPECT_LT(max_rel_err(log.samples.mag.values, s.raw[0]), 1e-6);
  EXPECT_EQ(log.samples.mag.byte_offsets.front(), s.mag_offsets.front());
  EXPECT_TRUE(has_warning(log, "COMPASS_OFS2_X/Y/Z = (35.5, -210.25, 99.75)"));
  EXPECT_TRUE(has_warning(log, "changed 1 times"));
  EXPECT_EQ(log.samples.attitude.values.at(2), Eigen::Vector3d(1.5, -2.25, 12));
  EXPECT_NEAR(log.samples.mag.time_s.at(1) - log.samples.mag.time_s.at(0), 0.1, 1e-12);
  DataflashOptions other;
  other.instance = 1;
  EXPECT_LT(max_rel_err(read_dataflash(path, other).samples.mag.values, s.raw[1]), 1e-6);

  // The fit of the undone samples is the truth's (noise 0.3 mG in a 500 mG field).
  const auto fit = magcal::core::fit_ml<double>(log.samples.mag.values);
  ASSERT_EQ(fit.status, magcal::core::FitStatus::kConverged);
  EXPECT_LT((fit.calibration.hard_iron - s.truth.hard_iron).norm(), 0.3);
  EXPECT_LT(magcal::test::rel_err(fit.calibration.soft_iron, s.truth.soft_iron), 2e-3);
  EXPECT_NEAR(fit.calibration.field_strength, 500, 0.5);

  // Kept as logged, the values are the corrected ones.
  DataflashOptions keep;
  keep.autopilot_corrected = true;
  const DataflashLog corrected = read_dataflash(path, keep);
  EXPECT_TRUE(corrected.samples.mag_already_corrected);
  EXPECT_GT(max_rel_err(corrected.samples.mag.values, s.raw[0]), 0.05);
}

TEST(DataflashReader, WholeMilligaussAsArduPilotLogsThemUndoWithinTheirQuantisation) {
  magcal::test::TempDir dir("dataflash");
  const SyntheticDataflash s = make_dataflash_log('h', 200);
  const DataflashLog log =
      read_dataflash(magcal::test::write_file(dir.path("a.BIN"), s.bytes).string());
  ASSERT_EQ(log.samples.mag.values.size(), s.raw[0].size());
  // MagX/Y/Z truncated to whole mG: less than 1 mG each, times |M^-1| / SCALE (about 1.2).
  for (std::size_t k = 0; k < s.raw[0].size(); ++k)
    EXPECT_LT((log.samples.mag.values[k] - s.raw[0][k]).cwiseAbs().maxCoeff(), 2.0) << k;
}

TEST(DataflashReader, TruncatedLogReadsItsWholeMessagesWithAWarning) {
  magcal::test::TempDir dir("dataflash");
  const SyntheticDataflash s = make_dataflash_log('f', 50);
  const DataflashLog whole =
      read_dataflash(magcal::test::write_file(dir.path("w.BIN"), s.bytes).string());
  // Cut inside the last MAG message of instance 0 (and before the rest of the log).
  const std::size_t cut = s.mag_offsets.back() + 10;
  const DataflashLog log =
      read_dataflash(magcal::test::write_file(dir.path("t.BIN"), s.bytes.substr(0, cut)).string());
  EXPECT_TRUE(log.truncated);
  EXPECT_TRUE(has_warning(log, "byte " + std::to_string(s.mag_offsets.back()) +
                                   ": the log ends inside a message of type MAG (10 of its"));
  ASSERT_EQ(log.samples.mag.values.size(), 49u);
  for (std::size_t k = 0; k < 49; ++k)
    EXPECT_EQ(log.samples.mag.values[k], whole.samples.mag.values[k]);
}

TEST(DataflashReader, GarbageBetweenMessagesIsSkippedToTheNextHeaderAndCounted) {
  magcal::test::TempDir dir("dataflash");
  const SyntheticDataflash s = make_dataflash_log('f', 50);
  const DataflashLog clean =
      read_dataflash(magcal::test::write_file(dir.path("c.BIN"), s.bytes).string());
  // Three kinds of damage at message boundaries: plain junk with a lone 0xA3, a header of an
  // undefined type, and a header of the MAG type whose body is cut short by the next message.
  const std::string junk1 = std::string("\x00\x01\xA3\x00\x7F", 5) + std::string(20, '\x55');
  const std::string junk2("\xA3\x95\xEE\x01\x02\x03", 6);
  const std::string junk3 = std::string("\xA3\x95\x41", 3) + std::string(11, '\x33');
  std::string bytes = s.bytes;
  bytes.insert(s.mag_offsets[40], junk3);
  bytes.insert(s.mag_offsets[20], junk2);
  bytes.insert(s.mag_offsets[10], junk1);
  const DataflashLog log =
      read_dataflash(magcal::test::write_file(dir.path("g.BIN"), bytes).string());
  EXPECT_EQ(log.bytes_skipped, junk1.size() + junk2.size() + junk3.size());
  EXPECT_TRUE(has_warning(log, "skipped 45 bytes in 3 places (the first at byte " +
                                   std::to_string(s.mag_offsets[10]) + ")"));
  EXPECT_EQ(log.samples.mag.values, clean.samples.mag.values);
  // A small read buffer gives the same result (headers straddle the refills).
  DataflashOptions small;
  small.buffer_size = 512;
  const DataflashLog chunked =
      read_dataflash(magcal::test::write_file(dir.path("g.BIN"), bytes).string(), small);
  EXPECT_EQ(chunked.samples.mag.values, clean.samples.mag.values);
  EXPECT_EQ(chunked.bytes_skipped, log.bytes_skipped);
}

TEST(DataflashReader, EveryFieldTypeDecodes) {
  // MAG, MAG2 and MAG3 (the per-instance names of older logs), ACC, GYR and ATT with 16 numeric
  // types between them, and two messages of all 20 types in between (a wrong size of any of them
  // would lose the messages after it).
  BinWriter w;
  w.fmt(1, "ALL1", "bBhHiIfdnN", "a,b,c,d,e,f,g,h,i,j");
  w.fmt(8, "ALL2", "ZcCeELMqQa", "k,l,m,n,o,p,q,r,s,t");
  w.fmt(2, "MAG", "Qbhi", "TimeUS,MagX,MagY,MagZ");
  w.fmt(3, "MAG2", "QBHI", "TimeUS,MagX,MagY,MagZ");
  w.fmt(4, "MAG3", "QcCe", "TimeUS,MagX,MagY,MagZ");
  w.fmt(5, "ACC", "QBELM", "TimeUS,I,AccX,AccY,AccZ");
  w.fmt(6, "GYR", "QBqQd", "TimeUS,I,GyrX,GyrY,GyrZ");
  w.fmt(7, "ATT", "Qfff", "TimeUS,Roll,Pitch,Yaw");
  for (int k = 0; k < 3; ++k) {
    w.msg(1, {-1, 2, -3, 4, -5, 6, 7.5, 8.25}, {"abcd", "n16"});
    w.msg(8, {-12, 13, 14, 15, 1.5, 7, -8, 9}, {"z64"});
    w.msg(2, {1e6 + k, -100, -30000, -2000000000});
    w.msg(3, {1e6 + k, 200, 60000, 4000000000});
    w.msg(4, {1e6 + k, -123.45, 600.5, -21474836.47});
    w.msg(5, {1e6 + k, 0, 42949672.95, -179.9999999, 250});
    w.msg(6, {1e6 + k, 0, -9.0e15, 1.8e19, -1.0 / 3});
    w.msg(7, {1e6 + k, 0.5f, -45.25f, 359.75f});
  }
  magcal::test::TempDir dir("dataflash");
  const std::string path = magcal::test::write_file(dir.path("all.BIN"), w.bytes()).string();
  DataflashOptions o;
  o.autopilot_corrected = true;
  std::map<int, Eigen::Vector3d> expected = {{0, {-100, -30000, -2000000000}},
                                             {1, {200, 60000, 4000000000}},
                                             {2, {-123.45, 600.5, -21474836.47}}};
  for (const auto& [i, v] : expected) {
    o.instance = i;
    const DataflashLog log = read_dataflash(path, o);
    ASSERT_EQ(log.samples.mag.values.size(), 3u) << i;
    EXPECT_LT((log.samples.mag.values[2] - v).norm(), 1e-6 * v.norm()) << i;
    EXPECT_EQ(log.message_counts.at("ALL1"), 3u);
    EXPECT_EQ(log.message_counts.at("ALL2"), 3u);
    EXPECT_EQ(log.bytes_skipped, 0u);
    ASSERT_EQ(log.samples.accel.values.size(), 3u);
    EXPECT_NEAR(log.samples.accel.values[1].x(), 42949672.95, 1e-6);
    EXPECT_NEAR(log.samples.accel.values[1].y(), -179.9999999, 1e-9);
    EXPECT_EQ(log.samples.accel.values[1].z(), 250);
    ASSERT_EQ(log.samples.gyro.values.size(), 3u);
    EXPECT_EQ(log.samples.gyro.values[0].x(), -9.0e15);
    EXPECT_EQ(log.samples.gyro.values[0].y(), 1.8e19);
    EXPECT_EQ(log.samples.gyro.values[0].z(), -1.0 / 3);
    EXPECT_EQ(log.samples.attitude.values[0], Eigen::Vector3d(0.5, -45.25, 359.75));
    EXPECT_EQ(log.samples.mag.source, "MAG[" + std::to_string(i) + "]");
  }
}

InputError read_error(const std::string& path, const DataflashOptions& o = {}) {
  try {
    (void)read_dataflash(path, o);
  } catch (const InputError& e) {
    return e;
  }
  ADD_FAILURE() << "no InputError for " << path;
  return InputError(path, 0, 0, "none");
}

TEST(DataflashReader, BadInputGivesTheByteOffsetWhatWasFoundAndWhatWasExpected) {
  magcal::test::TempDir dir("dataflash");
  const auto file = [&](const std::string& name, const std::string& bytes) {
    return magcal::test::write_file(dir.path(name), bytes).string();
  };
  const std::string text = file("t.BIN", "mx,my,mz\n1,2,3\n");
  InputError e = read_error(text);
  EXPECT_EQ(e.kind(), InputErrorKind::kBadLog);
  EXPECT_EQ(std::string(e.what()).rfind(text + ": byte 0: found 0x6D 0x78 0x2C, expected the "
                                               "DataFlash message header 0xA3 0x95",
                                        0),
            0u)
      << e.what();
  e = read_error(file("e.BIN", ""));
  EXPECT_NE(std::string(e.what()).find("byte 0: found an empty file"), std::string::npos);
  EXPECT_EQ(read_error(dir.path("missing.BIN")).kind(), InputErrorKind::kCannotOpen);

  BinWriter bad_type;
  bad_type.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
  bad_type.fmt(9, "MAG", "QBx", "TimeUS,I,MagX", 13);
  e = read_error(file("x.BIN", bad_type.bytes()));
  EXPECT_NE(std::string(e.what()).find(": byte 89: found the type character 'x' (field 3) in the "
                                       "format 'QBx' of the MAG message, expected one of"),
            std::string::npos)
      << e.what();

  BinWriter bad_length;
  bad_length.fmt(9, "MAG", "QBfff", "TimeUS,I,MagX,MagY,MagZ", 30);
  e = read_error(file("l.BIN", bad_length.bytes()));
  EXPECT_NE(std::string(e.what()).find(": byte 0: found the MAG message defined with a length of "
                                       "30 bytes, expected 24 (3 header bytes and the fields of "
                                       "its format 'QBfff')"),
            std::string::npos)
      << e.what();

  BinWriter no_mag;
  no_mag.fmt(7, "ATT", "Qfff", "TimeUS,Roll,Pitch,Yaw");
  no_mag.msg(7, {1, 2, 3, 4});
  e = read_error(file("n.BIN", no_mag.bytes()));
  EXPECT_EQ(e.kind(), InputErrorKind::kNoData);
  EXPECT_NE(std::string(e.what()).find("found no MAG message in 112 bytes (ATT 1, FMT 1)"),
            std::string::npos)
      << e.what();

  BinWriter no_x;
  no_x.fmt(2, "MAG", "Qfff", "TimeUS,X,Y,Z");
  e = read_error(file("c.BIN", no_x.bytes()));
  EXPECT_NE(std::string(e.what()).find("byte 0: found the MAG format with the columns "
                                       "'TimeUS,X,Y,Z', expected MagX, MagY and MagZ"),
            std::string::npos)
      << e.what();

  const SyntheticDataflash s = make_dataflash_log('f', 5);
  DataflashOptions seven;
  seven.instance = 7;
  e = read_error(file("s.BIN", s.bytes), seven);
  EXPECT_EQ(e.kind(), InputErrorKind::kAmbiguousSeries);
  EXPECT_NE(std::string(e.what()).find("found no MAG instance 7, expected one the log holds: 0 (5 "
                                       "messages), 1 (5 messages)"),
            std::string::npos)
      << e.what();
}

}  // namespace
