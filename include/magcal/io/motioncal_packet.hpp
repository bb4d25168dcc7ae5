// magcal/io/motioncal_packet.hpp - the calibration packet MotionCal sends to a board, and that
// Adafruit's and PJRC's calibration libraries check and store (68 bytes).
//
// Layout (all multi-byte values little-endian; floats are IEEE 754 binary32):
//
//     offset  bytes  content
//          0      2  signature 117, 84 (0x75 0x54)
//          2     12  accelerometer offsets x, y, z (float; magcal writes 0)
//         14     12  gyroscope offsets x, y, z (float; magcal writes 0)
//         26     12  V = hard-iron offset b, in uT (float x 3)
//         38      4  B = field strength F, in uT (float)
//         42     24  inverse soft iron W00, W11, W22, W01, W02, W12 (float; W symmetric)
//         66      2  CRC-16 of bytes 0..65, low byte first
//
// The CRC is the reflected CRC-16 with polynomial 0xA001 and initial value 0xFFFF, no final XOR
// (the receiver runs it over all 68 bytes and checks for 0). The receiver applies
// m_cal = W (m_raw - V) to readings in uT: magcal's model, with b and F converted to uT and W
// (dimensionless) unchanged.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "magcal/core/calibration.hpp"

namespace magcal::io {

inline constexpr std::size_t kMotionCalPacketBytes = 68;

/// The 68-byte packet Adafruit's and PJRC's calibration libraries store (MotionCal's current
/// send_calibration): bytes 117, 84; little-endian floats: 3 accelerometer and 3 gyroscope
/// offsets (zero), V = b in uT (3), B = F in uT (1), inverse soft iron W00, W11, W22, W01, W02,
/// W12 (6); CRC-16 (reflected polynomial 0xA001, initial 0xFFFF) over bytes 0-65, low byte first.
/// `ut_per_unit`: microtesla per unit of the calibration's input (e.g. 0.1 for Raw: counts).
/// W's off-diagonal entries are taken from its upper triangle (W is symmetric). Values are
/// rounded to float; a value beyond float's range becomes infinity (the caller checks ranges).
std::array<std::uint8_t, kMotionCalPacketBytes> motioncal_packet(
    const core::Calibration<double>& cal, double ut_per_unit);

/// CRC-16, reflected polynomial 0xA001, initial value 0xFFFF, no final XOR (often called
/// CRC-16/MODBUS). Appending the result low byte first makes the CRC of the whole 0.
std::uint16_t crc16_a001(std::span<const std::uint8_t> bytes);

}  // namespace magcal::io
