#include "live_device.hpp"

namespace magcal::cli {

std::optional<double> ut_per_unit(const std::string& units) {
  if (units == "nT") return 1e-3;
  if (units == "uT") return 1.0;
  if (units == "mT") return 1e3;
  if (units == "T") return 1e6;
  if (units == "gauss") return 100.0;
  if (units == "mG") return 0.1;
  return std::nullopt;
}

DeviceWrite device_write(const core::Calibration<double>& cal, double ut) {
  DeviceWrite d;
  d.packet = io::motioncal_packet(cal, ut);
  const auto f = [](double v) { return static_cast<double>(static_cast<float>(v)); };
  d.cal1 = {0, 0, 0, 0, 0, 0};
  for (int i = 0; i < 3; ++i) d.cal1.push_back(f(cal.hard_iron[i] * ut));
  d.cal1.push_back(f(cal.field_strength * ut));
  // The packet carries W's upper triangle; the board's matrix is symmetric.
  const auto& w = cal.soft_iron;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) d.cal2.push_back(f(i <= j ? w(i, j) : w(j, i)));
  return d;
}

}  // namespace magcal::cli
