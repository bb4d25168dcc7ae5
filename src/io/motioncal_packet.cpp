// The MotionCal calibration packet (include/magcal/io/motioncal_packet.hpp).
#include "magcal/io/motioncal_packet.hpp"

#include <bit>
#include <limits>

namespace magcal::io {
namespace {

// Writes `value` as a little-endian binary32 at `out` (independent of the host's byte order).
std::uint8_t* put_float_le(std::uint8_t* out, double value) {
  static_assert(sizeof(float) == 4 && std::numeric_limits<float>::is_iec559);
  const auto bits = std::bit_cast<std::uint32_t>(static_cast<float>(value));
  for (int i = 0; i < 4; ++i) {
    *out++ = static_cast<std::uint8_t>(bits >> (8 * i));
  }
  return out;
}

}  // namespace

std::uint16_t crc16_a001(std::span<const std::uint8_t> bytes) {
  std::uint16_t crc = 0xFFFF;
  for (const std::uint8_t byte : bytes) {
    crc ^= byte;
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 1U) != 0 ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001U)
                            : static_cast<std::uint16_t>(crc >> 1);
    }
  }
  return crc;
}

std::array<std::uint8_t, kMotionCalPacketBytes> motioncal_packet(
    const core::Calibration<double>& cal, double ut_per_unit) {
  std::array<std::uint8_t, kMotionCalPacketBytes> packet{};
  packet[0] = 117;
  packet[1] = 84;
  std::uint8_t* p = packet.data() + 2;
  for (int i = 0; i < 6; ++i) {
    p = put_float_le(p, 0.0);  // accelerometer and gyroscope offsets: not magcal's to set
  }
  for (int i = 0; i < 3; ++i) {
    p = put_float_le(p, cal.hard_iron[i] * ut_per_unit);
  }
  p = put_float_le(p, cal.field_strength * ut_per_unit);
  const auto& w = cal.soft_iron;
  for (const double value : {w(0, 0), w(1, 1), w(2, 2), w(0, 1), w(0, 2), w(1, 2)}) {
    p = put_float_le(p, value);
  }
  const std::uint16_t crc = crc16_a001(std::span<const std::uint8_t>(packet.data(), 66));
  packet[66] = static_cast<std::uint8_t>(crc & 0xFFU);
  packet[67] = static_cast<std::uint8_t>(crc >> 8);
  return packet;
}

}  // namespace magcal::io
