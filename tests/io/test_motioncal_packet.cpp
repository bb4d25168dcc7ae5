// The MotionCal calibration packet against its published layout: a decoder written here from
// the layout (MotionCal's send_calibration, the receiver in Adafruit_Sensor_Calibration), not
// from magcal's encoder, and the CRC against the published CRC-16/MODBUS check value.
#include "magcal/io/motioncal_packet.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cstdint>
#include <cstring>
#include <string_view>

#include "../support/motioncal_decode.hpp"

namespace {

using magcal::io::crc16_a001;
using magcal::io::kMotionCalPacketBytes;
using magcal::io::motioncal_packet;

using Decoded = magcal::test::MotionCalDecoded;

Decoded decode(const std::array<std::uint8_t, kMotionCalPacketBytes>& p) {
  return magcal::test::decode_motioncal(p.data());
}

TEST(MotionCalPacket, CrcMatchesPublishedCheckValue) {
  // CRC-16/MODBUS (poly 0x8005 reflected = 0xA001, init 0xFFFF, no xorout): check 0x4B37.
  constexpr std::string_view kCheck = "123456789";
  std::array<std::uint8_t, 9> bytes{};
  std::memcpy(bytes.data(), kCheck.data(), kCheck.size());
  EXPECT_EQ(crc16_a001(bytes), 0x4B37);
  EXPECT_EQ(crc16_a001({}), 0xFFFF);
}

TEST(MotionCalPacket, LayoutSignatureAndCrc) {
  magcal::core::Calibration<double> cal;
  cal.hard_iron = {123.0, -456.5, 789.25};  // counts
  cal.soft_iron << 1.02, 0.03, -0.01, 0.03, 0.97, 0.02, -0.01, 0.02, 1.01;
  cal.field_strength = 480.0;
  cal.model = magcal::core::ModelKind::kFull;
  const auto p = motioncal_packet(cal, 0.1);
  ASSERT_EQ(p.size(), 68U);
  EXPECT_EQ(p[0], 117);
  EXPECT_EQ(p[1], 84);
  EXPECT_EQ(crc16_a001(p), 0) << "CRC over all 68 bytes";
  const std::uint16_t crc = crc16_a001(std::span<const std::uint8_t>(p.data(), 66));
  EXPECT_EQ(p[66], crc & 0xFF);
  EXPECT_EQ(p[67], crc >> 8);

  const Decoded d = decode(p);
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(d.accel[i], 0.0F);
    EXPECT_EQ(d.gyro[i], 0.0F);
    EXPECT_EQ(d.v_ut[i], static_cast<float>(cal.hard_iron[i] * 0.1));
    for (int j = 0; j < 3; ++j) {
      EXPECT_EQ(d.w[i][j], static_cast<float>(cal.soft_iron(i, j))) << i << "," << j;
    }
  }
  EXPECT_EQ(d.b_ut, 48.0F);
}

TEST(MotionCalPacket, ReceiverFormulaReproducesCalibrationInMicrotesla) {
  magcal::core::Calibration<double> cal;
  cal.hard_iron = {35.0, -12.0, 80.0};  // gauss * 1000 (mG)
  cal.soft_iron << 1.10, -0.04, 0.02, -0.04, 0.92, 0.05, 0.02, 0.05, 0.99;
  cal.field_strength = 500.0;
  const double ut_per_mg = 0.1;
  const Decoded d = decode(motioncal_packet(cal, ut_per_mg));
  const double raws_mg[3][3] = {{400, 100, -200}, {-300, 250, 120}, {10, -480, 60}};
  for (const auto& r : raws_mg) {
    // The receiver: m = raw_uT - V; m_cal = S m (float in the receiver; double here).
    double m[3];
    for (int i = 0; i < 3; ++i) {
      m[i] = r[i] * ut_per_mg - d.v_ut[i];
    }
    const Eigen::Vector3d expected = cal.apply(Eigen::Vector3d(r[0], r[1], r[2])) * ut_per_mg;
    for (int i = 0; i < 3; ++i) {
      const double got = d.w[i][0] * m[0] + d.w[i][1] * m[1] + d.w[i][2] * m[2];
      // float storage: relative 2^-24 per value, on terms of size ~F.
      EXPECT_NEAR(got, expected[i], 1e-5 * cal.field_strength * ut_per_mg);
    }
  }
}

}  // namespace
