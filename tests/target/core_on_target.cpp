// core_on_target.cpp - magcal::core on the Cortex-M4F (QEMU mps2-an386): every seed method, the
// ML fit and heading in float, the geomagnetic model in double (software floating point on this
// FPU), the orientation filter in float (one update of the three sensors at a time), on the inputs
// of cases.hpp. Prints one line per result ("key value..."), which
// host_reference compares with the host's double results, and the instructions each call took
// ("instructions key count", counted under -icount shift=6, target_support.h) and the stack it
// used ("stack key bytes").
#include <array>
#include <cstdint>

#include "cases.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/geomag.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "target_support.h"

namespace {

namespace core = magcal::core;
namespace target = magcal::target;
using V3 = core::Vector3<float>;

std::array<V3, target::kSamples> g_samples;

// Ticks of an empty measurement, subtracted from every count.
std::uint32_t g_overhead_ticks = 0;

// Instructions of f(), and the stack it used below the caller's frame (painted first).
struct Cost {
  std::uint32_t instructions;
  std::uint32_t stack_bytes;
};
template <typename F>
Cost measure(F&& f) {
  target_stack_paint();
  const std::uint32_t base = target_stack_depth();
  const std::uint32_t t0 = target_counter_ticks();
  f();
  const std::uint32_t t1 = target_counter_ticks();
  const std::uint32_t ticks = t1 - t0 - g_overhead_ticks;
  return {target_ticks_to_instructions(ticks), target_stack_used() - base};
}

void print_cost(const char* key, const Cost& cost) {
  target_printf("instructions %s %lu\n", key, static_cast<unsigned long>(cost.instructions));
  target_printf("stack %s %lu\n", key, static_cast<unsigned long>(cost.stack_bytes));
}

// "key v0 v1 ...": floats with 9 significant digits (exact), doubles with 17.
void print_values(const char* key, const double* values, int count, int digits) {
  char line[256];
  int at = snprintf(line, sizeof line, "%s", key);
  for (int i = 0; i < count && at < static_cast<int>(sizeof line); ++i) {
    at += snprintf(line + at, sizeof line - static_cast<unsigned>(at), " %.*g", digits, values[i]);
  }
  target_printf("%s\n", line);
}

// b, then W row-major, then F (13 values).
void print_calibration(const char* key, const core::Calibration<float>& c) {
  double v[13];
  for (int i = 0; i < 3; ++i) v[i] = static_cast<double>(c.hard_iron[i]);
  for (int i = 0; i < 9; ++i) v[3 + i] = static_cast<double>(c.soft_iron(i / 3, i % 3));
  v[12] = static_cast<double>(c.field_strength);
  print_values(key, v, 13, 9);
}

// The counter against a loop of known length: 10,000 iterations of add, cmp, bne (30,000
// instructions) plus the two that set it up.
void check_counter() {
  const std::uint32_t t0 = target_counter_ticks();
  __asm volatile(
      "movw r3, #10000\n\t"
      "mov r2, #0\n"
      "1:\n\t"
      "add r2, r2, #1\n\t"
      "cmp r2, r3\n\t"
      "bne 1b" ::
          : "r2", "r3", "cc");
  const std::uint32_t t1 = target_counter_ticks();
  target_printf("counter_check 30002 %lu %lu\n", static_cast<unsigned long>(t1 - t0),
                static_cast<unsigned long>(g_overhead_ticks));
}

}  // namespace

int main() {
  target_counter_start();
  {
    const std::uint32_t t0 = target_counter_ticks();
    const std::uint32_t t1 = target_counter_ticks();
    g_overhead_ticks = t1 - t0;
  }
  check_counter();
  target::make_samples(g_samples.data(), target::kSamples);
  const std::span<const V3> samples(g_samples.data(), g_samples.size());

  {  // min/max: one update, then all
    core::MinMaxCalibrator<float> minmax;
    print_cost("minmax_update", measure([&] { minmax.update(g_samples[0]); }));
    for (int i = 1; i < target::kSamples; ++i) minmax.update(g_samples[i]);
    print_calibration("minmax", minmax.result().calibration);
  }
  {  // sphere fit (Gauss-Newton)
    core::SphereFitSummary<float> s;
    print_cost("sphere_fit", measure([&] { s = core::fit_sphere_newton(samples); }));
    target_printf("status sphere_fit %s\n", core::to_string(s.status));
    print_calibration("sphere_fit", s.calibration);
  }
  {  // ellipsoid RLS: the worst single update after the 16 held for normalisation, and the 17th
     // (which replays them)
    core::EllipsoidRls<float> rls;
    Cost worst{0, 0}, replay{0, 0};
    for (int i = 0; i < target::kSamples; ++i) {
      const Cost c = measure([&] { rls.update(g_samples[i]); });
      if (i == core::EllipsoidRls<float>::kPendingSamples - 1) {
        replay = c;
      } else if (c.instructions > worst.instructions) {
        worst = c;
      }
    }
    print_cost("rls_update", worst);
    print_cost("rls_update_start", replay);
    core::EllipsoidRls<float>::Result r;
    print_cost("rls_result", measure([&] { r = rls.result(); }));
    target_printf("status rls %s\n", core::to_string(r.status));
    print_calibration("rls", r.calibration);
  }
  {  // algebraic ellipsoid fit
    core::EllipsoidFitSummary<float> e;
    print_cost("ellipsoid_fit", measure([&] { e = core::fit_ellipsoid(samples); }));
    target_printf("status ellipsoid_fit %s\n", core::to_string(e.status));
    print_calibration("ellipsoid_fit", e.calibration);
  }
  {  // ML fit, full soft iron, least squares and the robust (Cauchy) loss
    core::MlFitSummary<float> m;
    print_cost("ml_fit", measure([&] { m = core::fit_ml(samples); }));
    target_printf("status ml_fit %s %d\n", core::to_string(m.status), m.iterations);
    print_calibration("ml_fit", m.calibration);
    core::MlFitOptions<float> robust;
    robust.loss = core::RobustLoss::kCauchy;
    print_cost("ml_fit_cauchy", measure([&] { m = core::fit_ml(samples, robust); }));
    target_printf("status ml_fit_cauchy %s %d\n", core::to_string(m.status), m.iterations);
    print_calibration("ml_fit_cauchy", m.calibration);
  }
  for (int i = 0; i < target::kPoses; ++i) {  // tilt-compensated heading
    V3 m_body, f_body;
    target::make_pose(target::kPosesDeg[i], &m_body, &f_body);
    core::Heading h;
    const Cost c = measure([&] { h = core::tilt_compensated_heading(m_body, f_body); });
    if (i == 1) print_cost("heading", c);
    const double v[5] = {h.heading_deg, h.dip_deg, h.attitude.roll_deg, h.attitude.pitch_deg,
                         h.reliable ? 1.0 : 0.0};
    char key[16];
    snprintf(key, sizeof key, "heading%d", i);
    print_values(key, v, 5, 17);
  }
  for (int i = 0; i < target::kGeomagPoints; ++i) {  // the geomagnetic model, in double
    const target::GeomagPoint& p = target::kGeomagPointsDeg[i];
    core::FieldResult r;
    core::GeomagStatus status = core::GeomagStatus::kBadInput;
    const Cost c = measure([&] {
      status = core::evaluate_field(core::GeomagModel::kWmm2025,
                                    {p.latitude_deg, p.longitude_deg, p.height_km}, p.year, &r);
    });
    if (i == 3) print_cost("geomag", c);
    const double v[8] = {static_cast<double>(status),
                         r.value.x_nt,
                         r.value.y_nt,
                         r.value.z_nt,
                         r.value.f_nt,
                         r.value.declination_deg,
                         r.value.inclination_deg,
                         r.rate_per_year.declination_deg};
    char key[16];
    snprintf(key, sizeof key, "geomag%d", i);
    print_values(key, v, 8, 17);
  }
  {  // the orientation filter (float): update_gyro, update_accel, update_mag as one update
    core::OrientationFilter<float> filter;
    target::AhrsStream stream;
    Cost first{0, 0}, worst{0, 0};
    std::uint64_t total = 0;
    for (int i = 0; i < target::kAhrsUpdates; ++i) {
      V3 gyro, accel, mag;
      stream.next(&gyro, &accel, &mag);
      const float dt = static_cast<float>(target::kAhrsDt);
      const Cost c = measure([&] {
        filter.update_gyro(gyro, dt);
        filter.update_accel(accel, dt);
        filter.update_mag(mag, dt);
      });
      if (i == 0) {
        first = c;  // initialises the tilt and the heading: reported apart
        continue;
      }
      total += c.instructions;
      if (c.instructions > worst.instructions) worst.instructions = c.instructions;
      if (c.stack_bytes > worst.stack_bytes) worst.stack_bytes = c.stack_bytes;
    }
    print_cost("ahrs_update", worst);
    print_cost("ahrs_update_mean",
               {static_cast<std::uint32_t>(total / (target::kAhrsUpdates - 1)), worst.stack_bytes});
    print_cost("ahrs_update_first", first);
    const Eigen::Quaternionf q = filter.orientation();
    const double v[6] = {q.w(),
                         q.x(),
                         q.y(),
                         q.z(),
                         filter.heading_initialised() ? 1.0 : 0.0,
                         filter.mag_disturbed() ? 1.0 : 0.0};
    print_values("ahrs", v, 6, 9);
  }
  target_write("done\n");
  return 0;
}
