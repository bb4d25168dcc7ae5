// Uses only magcal::core, as firmware would: fits an ellipsoid to synthetic samples of known hard
// and soft iron, and evaluates WMM2025 at a point of the model's published test values (the
// committed coefficient tables). Prints what it finds; exits 1 when any figure is off.
#include <cmath>
#include <cstdio>

#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/geomag.hpp"

namespace {

int failures = 0;

void check(const char* what, double value, double expected, double tolerance) {
  const bool ok = std::fabs(value - expected) <= tolerance;
  std::printf("%-34s %14.6f  expected %14.6f +- %g  %s\n", what, value, expected, tolerance,
              ok ? "ok" : "WRONG");
  if (!ok) ++failures;
}

}  // namespace

int main() {
  using magcal::core::Matrix3;
  using magcal::core::Vector3;

  // raw = b + A f: hard iron b, symmetric positive-definite soft iron A, |f| = 48 (uT), directions
  // on a golden-angle spiral over the whole sphere. No noise: the algebraic fit is exact.
  const Vector3<double> b(20.0, -12.0, 35.0);
  Matrix3<double> a;
  a << 1.10, 0.05, -0.02,  //
      0.05, 0.92, 0.03,    //
      -0.02, 0.03, 1.01;
  constexpr int kSamples = 500;
  Vector3<double> samples[kSamples];
  for (int i = 0; i < kSamples; ++i) {
    const double z = -1.0 + (2.0 * i + 1.0) / kSamples;
    const double t = 2.399963229728653 * i;
    const double r = std::sqrt(1.0 - z * z);
    samples[i] = b + a * (48.0 * Vector3<double>(r * std::cos(t), r * std::sin(t), z));
  }
  const auto fit = magcal::core::fit_ellipsoid<double>(samples);
  if (!magcal::core::usable(fit.status)) {
    std::printf("fit_ellipsoid refused: %s\n", magcal::core::to_string(fit.status));
    return 1;
  }
  const auto& cal = fit.calibration;
  check("hard iron x", cal.hard_iron.x(), b.x(), 1e-6);
  check("hard iron y", cal.hard_iron.y(), b.y(), 1e-6);
  check("hard iron z", cal.hard_iron.z(), b.z(), 1e-6);
  // W undoes A up to scale: W A = s I.
  const Matrix3<double> wa = cal.soft_iron * a;
  const double s = wa(0, 0);
  check("max |W A / s - I|", (wa / s - Matrix3<double>::Identity()).cwiseAbs().maxCoeff(), 0.0,
        1e-6);
  check("det W", cal.soft_iron.determinant(), 1.0, 1e-9);
  // Every calibrated sample has the same norm.
  double lo = 1e300, hi = 0.0;
  for (const auto& x : samples) {
    const double n = cal.apply(x).norm();
    lo = std::fmin(lo, n);
    hi = std::fmax(hi, n);
  }
  check("spread of |m_cal| / mean", (hi - lo) / (0.5 * (hi + lo)), 0.0, 1e-6);

  // The WMM2025 report's test value table: 2025.0, 0 km, 80 N, 0 E, printed to 0.1 nT (tolerance:
  // half a unit plus 1 % of it, as in tests/core/test_geomag.cpp)..
  magcal::core::FieldResult field;
  const auto status = magcal::core::evaluate_field(magcal::core::GeomagModel::kWmm2025,
                                                   {80.0, 0.0, 0.0}, 2025.0, &field);
  if (status != magcal::core::GeomagStatus::kOk) {
    std::printf("evaluate_field failed\n");
    return 1;
  }
  check("WMM2025 X (nT)", field.value.x_nt, 6521.6, 0.0505);
  check("WMM2025 Y (nT)", field.value.y_nt, 145.9, 0.0505);
  check("WMM2025 Z (nT)", field.value.z_nt, 54791.5, 0.0505);
  check("WMM2025 F (nT)", field.value.f_nt, 55178.5, 0.0505);

  std::printf("%s\n", failures == 0 ? "consumer_subdir: ok" : "consumer_subdir: FAILED");
  return failures == 0 ? 0 : 1;
}
