// Writes ArduPilot DataFlash logs for the tests: FMT messages and the messages they define,
// packed from the published field types (not with magcal's reader), and a synthetic log of two
// compasses with a known raw field and a known old calibration applied as ArduPilot applies it.
#pragma once

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "magcal/core/calibration.hpp"
#include "synthetic.hpp"

namespace magcal::test {

/// Writes DataFlash bytes: FMT messages and messages of the types they define, packed from the
/// published field types.
class BinWriter {
 public:
  /// An FMT message; `length` -1 is the format's own (another value writes a malformed FMT).
  void fmt(int type, const std::string& name, const std::string& format, const std::string& columns,
           int length = -1) {
    if (length < 0) {
      length = 3;
      for (const char c : format) length += size(c);
    }
    formats_[type] = format;
    std::string body;
    body += static_cast<char>(type);
    body += static_cast<char>(length);
    body += padded(name, 4) + padded(format, 16) + padded(columns, 64);
    put(128, body);
  }
  /// A message of `type`; numbers for numeric fields, `texts` in order for n/N/Z fields.
  std::size_t msg(int type, const std::vector<double>& values,
                  const std::vector<std::string>& texts = {}) {
    const std::string& f = formats_.at(type);
    std::string body;
    std::size_t vi = 0, ti = 0;
    for (const char c : f) {
      if (c == 'n' || c == 'N' || c == 'Z') {
        body += padded(texts.at(ti++), static_cast<std::size_t>(size(c)));
      } else if (c == 'a') {
        body += std::string(64, '\x11');
      } else {
        body += pack(c, values.at(vi++));
      }
    }
    EXPECT_EQ(vi, values.size());
    return put(type, body);
  }
  void raw(const std::string& bytes) { bytes_ += bytes; }
  const std::string& bytes() const { return bytes_; }

  static int size(char c) {
    switch (c) {
      case 'b':
      case 'B':
      case 'M':
        return 1;
      case 'h':
      case 'H':
      case 'c':
      case 'C':
        return 2;
      case 'i':
      case 'I':
      case 'f':
      case 'n':
      case 'e':
      case 'E':
      case 'L':
        return 4;
      case 'd':
      case 'q':
      case 'Q':
        return 8;
      case 'N':
        return 16;
      case 'Z':
      case 'a':
        return 64;
    }
    ADD_FAILURE() << "type " << c;
    return 0;
  }

 private:
  template <typename T>
  static std::string bytes_of(T v) {
    std::string s(sizeof v, '\0');
    std::memcpy(s.data(), &v, sizeof v);
    return s;
  }
  static std::string pack(char c, double v) {
    switch (c) {
      // Integer fields are written as ArduPilot's casts write them: truncated toward zero.
      case 'b':
        return bytes_of(static_cast<std::int8_t>(v));
      case 'B':
      case 'M':
        return bytes_of(static_cast<std::uint8_t>(v));
      case 'h':
        return bytes_of(static_cast<std::int16_t>(v));
      case 'H':
        return bytes_of(static_cast<std::uint16_t>(v));
      case 'i':
        return bytes_of(static_cast<std::int32_t>(v));
      case 'I':
        return bytes_of(static_cast<std::uint32_t>(v));
      case 'f':
        return bytes_of(static_cast<float>(v));
      case 'd':
        return bytes_of(v);
      case 'q':
        return bytes_of(static_cast<std::int64_t>(v));
      case 'Q':
        return bytes_of(static_cast<std::uint64_t>(v));
      case 'c':
        return bytes_of(static_cast<std::int16_t>(std::lround(v * 100)));
      case 'C':
        return bytes_of(static_cast<std::uint16_t>(std::lround(v * 100)));
      case 'e':
        return bytes_of(static_cast<std::int32_t>(std::lround(v * 100)));
      case 'E':
        return bytes_of(static_cast<std::uint32_t>(std::lround(v * 100)));
      case 'L':
        return bytes_of(static_cast<std::int32_t>(std::lround(v * 1e7)));
    }
    ADD_FAILURE() << "type " << c;
    return {};
  }
  static std::string padded(const std::string& s, std::size_t n) {
    std::string out = s.substr(0, n);
    out.resize(n, '\0');
    return out;
  }
  std::size_t put(int type, const std::string& body) {
    const std::size_t at = bytes_.size();
    bytes_ += "\xA3\x95";
    bytes_ += static_cast<char>(type);
    bytes_ += body;
    return at;
  }
  std::map<int, std::string> formats_;
  std::string bytes_;
};

constexpr int kParm = 64, kMag = 65, kAtt = 66;  // the synthetic log's message types

/// ArduPilot's old calibration of one compass state.
struct OldCal {
  Eigen::Vector3d ofs, dia, odi, mot;
  double scale;
  Eigen::Matrix3d matrix() const {
    Eigen::Matrix3d m;
    m << dia.x(), odi.x(), odi.y(), odi.x(), dia.y(), odi.z(), odi.y(), odi.z(), dia.z();
    return m;
  }
  /// ArduPilot's correct_field, from its documentation: offsets added, the scale factor, the
  /// soft-iron matrix, then the motor compensation added.
  Eigen::Vector3d apply(const Eigen::Vector3d& raw, const Eigen::Vector3d& motor) const {
    return matrix() * (scale * (raw + ofs)) + motor;
  }
  void write(BinWriter& w, const std::string& sfx) const {
    const char* axes[] = {"_X", "_Y", "_Z"};
    for (int k = 0; k < 3; ++k) {
      w.msg(kParm, {1e6, ofs[k]}, {"COMPASS_OFS" + sfx + axes[k]});
      w.msg(kParm, {1e6, dia[k]}, {"COMPASS_DIA" + sfx + axes[k]});
      w.msg(kParm, {1e6, odi[k]}, {"COMPASS_ODI" + sfx + axes[k]});
      w.msg(kParm, {1e6, mot[k]}, {"COMPASS_MOT" + sfx + axes[k]});
    }
    w.msg(kParm, {1e6, scale}, {"COMPASS_SCALE" + sfx});
  }
};

struct SyntheticDataflash {
  std::string bytes;
  std::vector<Eigen::Vector3d> raw[2];  // the uncorrected field of MAG instance 0 and 1
  std::vector<std::size_t> mag_offsets;
  magcal::core::Calibration<double> truth;   // of instance 0
  magcal::core::Calibration<double> truth2;  // of instance 1
};

/// A log of two compasses (MAG I=0 and I=1) sampling a known raw field, corrected by old
/// calibrations the way ArduPilot does and logged with MagX/Y/Z of type `mag_type` ('f', or
/// 'h' as ArduPilot logs them). Instance 0 is the compass of state 1 (COMPASS_PRIO1_ID =
/// COMPASS_DEV_ID2), so its parameters are COMPASS_*2; COMPASS_OFS2_X changes half way.
inline SyntheticDataflash make_dataflash_log(char mag_type, int n) {
  SyntheticDataflash s;
  std::mt19937_64 rng(42);
  s.truth = magcal::test::random_truth(rng, magcal::core::ModelKind::kFull, 500, 0.6, 1.3);
  s.truth2 = magcal::test::random_truth(rng, magcal::core::ModelKind::kFull, 480, 0.3, 1.2);
  std::normal_distribution<double> noise(0.0, 0.3);
  OldCal state0{{-120, 80, 40}, {1.05, 0.97, 1.02}, {0.02, -0.03, 0.01}, {3, -2, 5}, 1.1};
  OldCal state1{{35.5, -210.25, 99.75}, {0.93, 1.08, 1.01}, {-0.04, 0.015, 0.03}, {-4, 6, 1}, 0.9};
  BinWriter w;
  w.fmt(128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns");
  w.fmt(kParm, "PARM", "QNf", "TimeUS,Name,Value");
  const std::string mt(3, mag_type);
  w.fmt(kMag, "MAG", "QB" + mt + "hhhhhhBI",
        "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S");
  w.fmt(kAtt, "ATT", "QccccCCCCB",
        "TimeUS,DesRoll,Roll,DesPitch,Pitch,DesYaw,Yaw,ErrRP,ErrYaw,AEKF");
  state0.write(w, "");
  w.msg(kParm, {1e6, 111}, {"COMPASS_DEV_ID"});
  w.msg(kParm, {1e6, 222}, {"COMPASS_DEV_ID2"});
  w.msg(kParm, {1e6, 222}, {"COMPASS_PRIO1_ID"});
  w.msg(kParm, {1e6, 111}, {"COMPASS_PRIO2_ID"});
  w.msg(kParm, {1e6, 2}, {"COMPASS_MOTCT"});
  for (int k = 0; k < n; ++k) {
    const double t = 2e6 + 1e5 * k;
    if (k == 3) state1.write(w, "2");  // parameters after the first samples, as ArduPilot does
    if (k == n / 2) {
      state1.ofs.x() = -12.5;
      w.msg(kParm, {t, state1.ofs.x()}, {"COMPASS_OFS2_X"});
    }
    const OldCal* cal[2] = {&state1, &state0};
    const magcal::core::Calibration<double>* truth[2] = {&s.truth, &s.truth2};
    for (int i = 0; i < 2; ++i) {
      const Eigen::Vector3d d = magcal::test::random_direction(rng);
      const Eigen::Vector3d r = magcal::test::raw_sample(*truth[i], d) +
                                Eigen::Vector3d(noise(rng), noise(rng), noise(rng));
      // The current of the motors (COMPASS_MOTCT 2) times COMPASS_MOT, logged in whole mG.
      const double amps = 10 + 5 * std::sin(0.1 * k);
      const Eigen::Vector3d motor = (cal[i]->mot * amps).cast<int>().cast<double>();
      const Eigen::Vector3d c = cal[i]->apply(r, motor);
      s.raw[i].push_back(r);
      const std::size_t at =
          w.msg(kMag, {t, double(i), c.x(), c.y(), c.z(), cal[i]->ofs.x(), cal[i]->ofs.y(),
                       cal[i]->ofs.z(), motor.x(), motor.y(), motor.z(), 1, t});
      if (i == 0) s.mag_offsets.push_back(at);
    }
    w.msg(kAtt, {t, 0, 1.5, 0, -2.25, 0, 10.0 + k, 0, 0, 0});
  }
  s.bytes = w.bytes();
  return s;
}

}  // namespace magcal::test
