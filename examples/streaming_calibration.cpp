// Firmware-style use of magcal::core: feed samples one at a time to the seed's recursive
// least-squares calibrator (no heap, no exceptions), then correct a reading and compute its norm.
//
// Here the "sensor" is simulated: a level device turning through all orientations in a field of
// 48 uT with a hard-iron offset of (20, -12, 35) uT and an axis-aligned soft iron. The example
// prints the recovered offset and exits non-zero if it is off by more than 0.5 uT.
#include <cmath>
#include <cstdio>

#include "magcal/core/ellipsoid_rls.hpp"

int main() {
  using magcal::core::Vector3;
  const Vector3<float> hard_iron(20.0f, -12.0f, 35.0f);
  const Vector3<float> scale(1.1f, 0.9f, 1.0f);  // the sensor's per-axis gain
  magcal::core::EllipsoidRls<float> rls;
  for (int i = 0; i < 2000; ++i) {
    // A spiral over the sphere of directions (golden-angle steps).
    const float z = -1.0f + (2.0f * static_cast<float>(i) + 1.0f) / 2000.0f;
    const float t = 2.3999632f * static_cast<float>(i);
    const float r = std::sqrt(1.0f - z * z);
    const Vector3<float> field_ut = 48.0f * Vector3<float>(r * std::cos(t), r * std::sin(t), z);
    rls.update(hard_iron + scale.cwiseProduct(field_ut));
  }
  const auto result = rls.result();
  if (!magcal::core::usable(result.status)) {
    std::printf("calibration refused: %s\n", magcal::core::to_string(result.status));
    return 1;
  }
  const auto cal = result.calibration.rescaled_to(48.0f);
  const Vector3<float> b = cal.hard_iron;
  std::printf("hard iron (uT): %.3f %.3f %.3f\n", static_cast<double>(b.x()),
              static_cast<double>(b.y()), static_cast<double>(b.z()));
  const Vector3<float> reading = hard_iron + scale.cwiseProduct(Vector3<float>(48.0f, 0, 0));
  std::printf("|m_cal| of a reading: %.3f uT (expected 48)\n",
              static_cast<double>(cal.apply(reading).norm()));
  return (b - hard_iron).norm() < 0.5f ? 0 : 1;
}
