// magcal live: writing the calibration to the board as MotionCal's 68-byte packet
// (io::motioncal_packet) and the Cal1:/Cal2: values the board should echo back.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "magcal/core/calibration.hpp"
#include "magcal/io/motioncal_packet.hpp"

namespace magcal::cli {

/// Microtesla per unit: nT 1e-3, uT 1, mT 1e3, T 1e6, gauss 100, mG 0.1; nullopt for counts or an
/// unknown unit ("").
std::optional<double> ut_per_unit(const std::string& units);

struct DeviceWrite {
  std::array<std::uint8_t, io::kMotionCalPacketBytes> packet{};
  /// What the board prints back after storing it, as sent (float): Cal1 = accelerometer and
  /// gyroscope offsets (0), V (uT), B (uT); Cal2 = the inverse soft iron, row-major.
  std::vector<double> cal1, cal2;
};

DeviceWrite device_write(const core::Calibration<double>& cal, double ut_per_unit);

}  // namespace magcal::cli
