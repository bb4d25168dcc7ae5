// A MotionCal calibration packet decoded from its published layout (MotionCal's
// send_calibration; Adafruit_Sensor_Calibration's receiver): written here from the layout, not
// from magcal's encoder, so that the tests check the encoder against it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>

namespace magcal::test {

/// What a receiver stores: 16 little-endian floats after the 2-byte signature, the soft iron
/// rebuilt symmetric from W00, W11, W22, W01, W02, W12.
struct MotionCalDecoded {
  std::uint8_t signature[2];
  float accel[3], gyro[3], v_ut[3], b_ut;
  float w[3][3];
};

/// Little-endian binary32 at byte `offset`, assembled byte by byte (host order independent).
inline float le_float_at(const std::uint8_t* p, std::size_t offset) {
  std::uint32_t bits = 0;
  for (std::size_t i = 0; i < 4; ++i) bits |= static_cast<std::uint32_t>(p[offset + i]) << (8 * i);
  float f = 0;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

/// Decodes the 68 bytes at `p` (the caller checks the size and the CRC).
inline MotionCalDecoded decode_motioncal(const std::uint8_t* p) {
  float f[16];
  for (std::size_t i = 0; i < 16; ++i) f[i] = le_float_at(p, 2 + 4 * i);
  MotionCalDecoded d{};
  d.signature[0] = p[0];
  d.signature[1] = p[1];
  for (int i = 0; i < 3; ++i) {
    d.accel[i] = f[i];
    d.gyro[i] = f[3 + i];
    d.v_ut[i] = f[6 + i];
  }
  d.b_ut = f[9];
  d.w[0][0] = f[10];
  d.w[1][1] = f[11];
  d.w[2][2] = f[12];
  d.w[0][1] = d.w[1][0] = f[13];
  d.w[0][2] = d.w[2][0] = f[14];
  d.w[1][2] = d.w[2][1] = f[15];
  return d;
}

}  // namespace magcal::test
