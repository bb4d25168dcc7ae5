// size_example.cpp - the linked examples whose flash and RAM docs/embedded.md reports
// (arm-none-eabi-size), one source compiled with the parts each example links
// (MAGCAL_SIZE_CALIBRATOR, _ML, _HEADING, _GEOMAG; tests/target/CMakeLists.txt):
//   none       the startup alone (vector table, reset handler, semihosting exit): the baseline;
//   CALIBRATOR the on-device calibrator: add_sample, step, the calibration applied, save/restore;
//   ML         the desktop's ML fit (fit_ml, full soft iron) over the calibrator's buffer;
//   HEADING    tilt-compensated heading;
//   GEOMAG     the geomagnetic model (evaluate_field, with the coefficient tables it links).
// The sensor is a volatile array (a driver's registers would be read the same way), so that
// nothing is folded at compile time. No printing: the figures are the library's, not stdio's.
#include <cstdint>

#include "magcal/core/calibrator.hpp"
#include "target_support.h"
#if MAGCAL_SIZE_ML
#include "magcal/core/ml_fit.hpp"
#endif
#if MAGCAL_SIZE_HEADING
#include "magcal/core/heading.hpp"
#endif
#if MAGCAL_SIZE_GEOMAG
#include "magcal/core/geomag.hpp"
#endif

namespace {

namespace core = magcal::core;
volatile float g_sensor[6];  // magnetometer x, y, z; accelerometer x, y, z
volatile float g_output[4];  // what the "application" reads

#if MAGCAL_SIZE_CALIBRATOR
core::Calibrator g_calibrator;
std::uint8_t g_state[core::Calibrator::kStateBytes];
#endif
#if MAGCAL_SIZE_ML
core::BufferedSample g_buffer[core::Calibrator::kSlots];
core::Vector3<float> g_points[core::Calibrator::kSlots];
#endif

[[maybe_unused]] core::Vector3<float> read(int at) {
  const float x = g_sensor[at], y = g_sensor[at + 1], z = g_sensor[at + 2];
  return core::Vector3<float>(x, y, z);
}

}  // namespace

int main() {
#if MAGCAL_SIZE_CALIBRATOR
  g_calibrator.reset(core::CalibratorSettings{});
  if (g_calibrator.restore(g_state, sizeof g_state) != core::Calibrator::RestoreStatus::kOk) {
    g_output[3] = 1.0f;
  }
  for (std::uint32_t i = 0; i < 1000; ++i) {
    const core::Vector3<float> m_raw = read(0);
    g_calibrator.add_sample(m_raw, i * 10u);
    g_calibrator.step();
    const core::Vector3<float> m_cal = g_calibrator.apply(m_raw);
    g_output[0] = m_cal.x();
    g_output[1] = g_calibrator.disturbed() ? 1.0f : 0.0f;
#if MAGCAL_SIZE_HEADING
    g_output[2] = static_cast<float>(core::tilt_compensated_heading(m_cal, read(3)).heading_deg);
#endif
  }
  g_calibrator.save(g_state, sizeof g_state);
#endif
#if MAGCAL_SIZE_ML
  const int n = g_calibrator.export_buffer(g_buffer, core::Calibrator::kSlots);
  for (int i = 0; i < n; ++i) g_points[i] = g_buffer[i].m_raw;
  const auto ml = core::fit_ml(std::span<const core::Vector3<float>>(g_points, n));
  g_output[3] = ml.calibration.hard_iron.x();
#endif
#if MAGCAL_SIZE_GEOMAG
  core::FieldResult field;
  if (core::evaluate_field(
          core::GeomagModel::kWmm2025,
          {static_cast<double>(g_sensor[0]), static_cast<double>(g_sensor[1]), 0.0}, 2026.0,
          &field) == core::GeomagStatus::kOk) {
    g_output[2] = static_cast<float>(field.value.declination_deg);
  }
#endif
  return g_output[3] > 0.0f ? 1 : 0;
}
