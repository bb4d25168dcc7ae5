// host_reference.cpp - the host's double reference for the on-target run (core_on_target.cpp):
// recomputes every result on the same inputs (cases.hpp) in double and checks that the target's
// float results lie within the stated tolerances, the target's double results (the geomagnetic
// model) within rounding, the orientation filter's final quaternion within rounding of the host's
// run of the same float code (and near the true orientation), and that the instruction counter
// reads 30,002 instructions as such.
//
//   host_reference core TARGET_OUTPUT_FILE          (core_on_target's output)
//   host_reference calibrator TARGET_OUTPUT_FILE    (calibrator_on_target's output)
//
// Prints a line per compared result with the largest difference seen and its tolerance; exits 1
// when any result is missing, differs beyond its tolerance, or the target did not finish.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include "cases.hpp"
#include "magcal/core/calibrator.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/geomag.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace {

namespace core = magcal::core;
namespace target = magcal::target;
using V3 = core::Vector3<double>;

// Tolerances. The target computes in float (24-bit significand, eps = 1.2e-7) on samples of
// magnitude |b| + F = 190; the host in double on the same float-rounded samples. A fit's
// rounding error is then a few hundred eps of the data's magnitude at most (normalised sums over
// 300 samples, a 4x4 to 10x10 solve of condition ~100): 2e-4 of F (0.01 uT of 50 uT, 1/25 of
// the sensor noise of the case) for b and F, 2e-4 for the dimensionless W.
constexpr double kFitTolerance = 2e-4;
// Heading: both compute in double from identical float inputs (heading.hpp promotes them), so
// they differ by the libraries' last bits only (newlib's and glibc's atan2, sin, cos).
constexpr double kHeadingToleranceDeg = 1e-9;
// The geomagnetic model in double on both (software double on the Cortex-M4F): last bits.
constexpr double kGeomagToleranceNt = 1e-6;
constexpr double kGeomagToleranceDeg = 1e-9;

// The calibrator: the host runs the same float code on the same stream; only the compilers'
// contraction of a * b + c and the libraries' last bits differ, so its calibration is the target's
// to the fits' rounding (as kFitTolerance). Against the host's double ML fit of the same model on
// the buffer the calibrator's last accepted fit used (the desktop's answer to the same data): the
// calibrator's float Levenberg-Marquardt ends at the same minimum, to the same rounding.
constexpr double kCalibratorTolerance = 2e-4;
constexpr double kCalibratorVsMlTolerance = 2e-4;

// The orientation filter: the host runs the same float code on the same samples; the compilers'
// contraction of a * b + c (the target fuses into vfma, x86-64 without -march does not) and the
// libraries' last bits of sqrtf, atan2f, sinf, cosf differ by an ulp or so per update; over 500
// updates these add up to a few 1e-6 in the quaternion's components, the filter's corrections
// pulling both back towards the same measurements. 1e-4 (0.01 degree) leaves room and is far
// below the filter's error against the truth (kAhrsTruthToleranceDeg). The same decisions (heading
// initialised, field undisturbed) are required.
constexpr double kAhrsTolerance = 1e-4;
// Against the true orientation of the case (cases.hpp): after 5 s of rotation with a gyroscope
// bias of 0.3 deg/s and sensor noise, the filter's attitude and heading are within a degree or two.
constexpr double kAhrsTruthToleranceDeg = 3.0;

int g_failures = 0;

std::map<std::string, std::vector<std::string>> read_output(const char* path) {
  std::map<std::string, std::vector<std::string>> lines;
  std::ifstream in(path);
  if (!in) {
    std::printf("host_reference: cannot open %s\n", path);
    std::exit(1);
  }
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::string key;
    ss >> key;
    if (key == "instructions" || key == "stack" || key == "status") {
      std::string sub;
      ss >> sub;
      key += " " + sub;
    }
    std::vector<std::string> fields;
    std::string f;
    while (ss >> f) fields.push_back(f);
    lines[key] = fields;
  }
  return lines;
}

std::vector<double> numbers(const std::map<std::string, std::vector<std::string>>& out,
                            const std::string& key, std::size_t count) {
  const auto it = out.find(key);
  if (it == out.end() || it->second.size() != count) {
    std::printf("FAIL %-16s missing from the target's output, or not %zu values\n", key.c_str(),
                count);
    ++g_failures;
    return {};
  }
  std::vector<double> v;
  for (const std::string& s : it->second) v.push_back(std::strtod(s.c_str(), nullptr));
  return v;
}

// Compares values[i] with expected[i], |difference| <= tolerance[i].
void compare(const char* key, const std::vector<double>& got, const std::vector<double>& expected,
             const std::vector<double>& tolerance, const char* unit) {
  if (got.size() != expected.size()) return;  // reported by numbers()
  double worst = 0, worst_ratio = 0;
  std::size_t at = 0;
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double d = std::fabs(got[i] - expected[i]);
    if (!(d / tolerance[i] <= worst_ratio)) {
      worst_ratio = d / tolerance[i];
      worst = d;
      at = i;
    }
  }
  const bool ok = worst_ratio <= 1.0;
  std::printf("%s %-16s max |target - host| %.3g %s (value %zu), tolerance %.3g\n",
              ok ? "ok  " : "FAIL", key, worst, unit, at, tolerance[at]);
  if (!ok) {
    std::printf("     target %.9g, host %.9g\n", got[at], expected[at]);
    ++g_failures;
  }
}

void compare_calibration(const std::map<std::string, std::vector<std::string>>& out,
                         const char* key, const core::Calibration<double>& c,
                         core::FitStatus status) {
  if (!core::usable(status)) {
    std::printf("FAIL %-16s the host's fit failed: %s\n", key, core::to_string(status));
    ++g_failures;
    return;
  }
  const auto status_line = out.find(std::string("status ") + key);
  if (status_line != out.end() &&
      (status_line->second.empty() || status_line->second[0] != core::to_string(status))) {
    std::printf("FAIL %-16s status on the target %s, on the host %s\n", key,
                status_line->second.empty() ? "?" : status_line->second[0].c_str(),
                core::to_string(status));
    ++g_failures;
  }
  std::vector<double> expected, tolerance;
  const double f = c.field_strength;
  for (int i = 0; i < 3; ++i)
    expected.push_back(c.hard_iron[i]), tolerance.push_back(kFitTolerance * f);
  for (int i = 0; i < 9; ++i) {
    expected.push_back(c.soft_iron(i / 3, i % 3));
    tolerance.push_back(kFitTolerance);
  }
  expected.push_back(f);
  tolerance.push_back(kFitTolerance * f);
  compare(key, numbers(out, key, 13), expected, tolerance, "(b, F: uT; W)");
}

using Output = std::map<std::string, std::vector<std::string>>;

// The instruction and stack figures of the target's output.
void print_costs(const Output& out) {
  for (const auto& [key, fields] : out) {
    if (key.rfind("instructions ", 0) == 0 && !fields.empty()) {
      const auto stack = out.find("stack " + key.substr(13));
      std::printf("     %-24s %12s instructions, stack %s bytes\n", key.substr(13).c_str(),
                  fields[0].c_str(),
                  stack != out.end() && !stack->second.empty() ? stack->second[0].c_str() : "?");
    }
  }
}

void check_core(const Output& out) {
  // The counter: 30,002 instructions of a known loop (ticks minus the empty measurement's).
  const std::vector<double> counter = numbers(out, "counter_check", 3);
  if (counter.size() == 3) {
    const double instructions = (counter[1] - counter[2]) * 5.0 / 8.0;
    const bool ok = std::fabs(instructions - counter[0]) <= 8.0;
    std::printf(
        "%s counter          %.0f ticks for %.0f instructions: %.1f instructions at 5/8 "
        "instruction per tick\n",
        ok ? "ok  " : "FAIL", counter[1] - counter[2], counter[0], instructions);
    if (!ok) ++g_failures;
  }

  std::array<V3, target::kSamples> samples_array;
  target::make_samples(samples_array.data(), target::kSamples);
  const std::span<const V3> samples(samples_array.data(), samples_array.size());

  core::MinMaxCalibrator<double> minmax;
  for (const V3& s : samples) minmax.update(s);
  const auto mm = minmax.result();
  compare_calibration(out, "minmax", mm.calibration, mm.status);

  const auto sphere = core::fit_sphere_newton(samples);
  compare_calibration(out, "sphere_fit", sphere.calibration, sphere.status);

  core::EllipsoidRls<double> rls;
  for (const V3& s : samples) rls.update(s);
  const auto r = rls.result();
  compare_calibration(out, "rls", r.calibration, r.status);

  const auto ellipsoid = core::fit_ellipsoid(samples);
  compare_calibration(out, "ellipsoid_fit", ellipsoid.calibration, ellipsoid.status);

  const auto ml = core::fit_ml(samples);
  compare_calibration(out, "ml_fit", ml.calibration, ml.status);
  core::MlFitOptions<double> robust;
  robust.loss = core::RobustLoss::kCauchy;
  const auto ml_cauchy = core::fit_ml(samples, robust);
  compare_calibration(out, "ml_fit_cauchy", ml_cauchy.calibration, ml_cauchy.status);

  for (int i = 0; i < target::kPoses; ++i) {
    V3 m_body, f_body;
    target::make_pose(target::kPosesDeg[i], &m_body, &f_body);
    const core::Heading h = core::tilt_compensated_heading(m_body, f_body);
    const std::string key = "heading" + std::to_string(i);
    compare(key.c_str(), numbers(out, key, 5),
            {h.heading_deg, h.dip_deg, h.attitude.roll_deg, h.attitude.pitch_deg,
             h.reliable ? 1.0 : 0.0},
            std::vector<double>(5, kHeadingToleranceDeg), "deg");
  }

  for (int i = 0; i < target::kGeomagPoints; ++i) {
    const target::GeomagPoint& p = target::kGeomagPointsDeg[i];
    core::FieldResult g;
    const core::GeomagStatus status = core::evaluate_field(
        core::GeomagModel::kWmm2025, {p.latitude_deg, p.longitude_deg, p.height_km}, p.year, &g);
    const std::string key = "geomag" + std::to_string(i);
    compare(key.c_str(), numbers(out, key, 8),
            {static_cast<double>(status), g.value.x_nt, g.value.y_nt, g.value.z_nt, g.value.f_nt,
             g.value.declination_deg, g.value.inclination_deg, g.rate_per_year.declination_deg},
            {0.5, kGeomagToleranceNt, kGeomagToleranceNt, kGeomagToleranceNt, kGeomagToleranceNt,
             kGeomagToleranceDeg, kGeomagToleranceDeg, kGeomagToleranceDeg},
            "(nT; deg)");
  }
}

void check_ahrs(const Output& out) {
  core::OrientationFilter<float> filter;
  target::AhrsStream stream;
  for (int i = 0; i < target::kAhrsUpdates; ++i) {
    core::Vector3<float> gyro, accel, mag;
    stream.next(&gyro, &accel, &mag);
    const float dt = static_cast<float>(target::kAhrsDt);
    filter.update_gyro(gyro, dt);
    filter.update_accel(accel, dt);
    filter.update_mag(mag, dt);
  }
  const Eigen::Quaternionf q = filter.orientation();
  const std::vector<double> got = numbers(out, "ahrs", 6);
  compare("ahrs", got,
          {q.w(), q.x(), q.y(), q.z(), filter.heading_initialised() ? 1.0 : 0.0,
           filter.mag_disturbed() ? 1.0 : 0.0},
          {kAhrsTolerance, kAhrsTolerance, kAhrsTolerance, kAhrsTolerance, 0.5, 0.5}, "");
  // The angle between the target's orientation and the truth, and the host's.
  const double* t = stream.truth();
  const Eigen::Quaterniond truth(t[0], t[1], t[2], t[3]);
  auto angle_deg = [&](const Eigen::Quaterniond& a) {
    return 2.0 * std::acos(std::min(1.0, std::fabs(a.normalized().dot(truth)))) * 57.29577951308232;
  };
  const double host_deg = angle_deg(q.cast<double>());
  double target_deg = 180.0;
  if (got.size() == 6) target_deg = angle_deg(Eigen::Quaterniond(got[0], got[1], got[2], got[3]));
  const bool ok = target_deg <= kAhrsTruthToleranceDeg && host_deg <= kAhrsTruthToleranceDeg;
  std::printf(
      "%s ahrs_vs_truth    angle to the true orientation: target %.3g deg, host %.3g deg, "
      "tolerance %.3g\n",
      ok ? "ok  " : "FAIL", target_deg, host_deg, kAhrsTruthToleranceDeg);
  if (!ok) ++g_failures;
}

void check_calibrator(const Output& out) {
  core::Calibrator calibrator;
  target::TumbleStream stream(target::kStreamSeed);
  for (int i = 0; i < target::kStreamSamples; ++i) {
    calibrator.add_sample(stream.next<float>(), static_cast<std::uint32_t>(i) * 10u);
    calibrator.step();
  }
  if (!calibrator.has_calibration()) {
    std::printf("FAIL calibrator       the host's calibrator accepted no calibration\n");
    ++g_failures;
    return;
  }
  const core::CalibratorQuality& q = calibrator.quality();
  const std::vector<double> quality = numbers(out, "quality", 6);
  if (quality.size() == 6) {
    const bool ok = quality[0] == 1 && quality[1] == static_cast<double>(q.model);
    std::printf(
        "%s calibrator model  target %s (%g fits, %g accepted), host %s (%u fits, %u "
        "accepted)\n",
        ok ? "ok  " : "FAIL",
        quality[0] == 1 ? core::to_string(static_cast<core::ModelKind>(quality[1])) : "none",
        quality[2], quality[3], core::to_string(q.model), q.fits, q.accepted);
    if (!ok) ++g_failures;
  }
  const core::Calibration<float>& c = calibrator.calibration();
  core::Calibration<double> host;
  host.hard_iron = c.hard_iron.cast<double>();
  host.soft_iron = c.soft_iron.cast<double>();
  host.field_strength = static_cast<double>(c.field_strength);
  host.model = c.model;
  const std::vector<double> got = numbers(out, "calibrator", 13);
  std::vector<double> expected, tolerance;
  auto add_calibration = [&](const core::Calibration<double>& cal, double relative) {
    expected.clear();
    tolerance.clear();
    for (int i = 0; i < 3; ++i) {
      expected.push_back(cal.hard_iron[i]);
      tolerance.push_back(relative * cal.field_strength);
    }
    for (int i = 0; i < 9; ++i) {
      expected.push_back(cal.soft_iron(i / 3, i % 3));
      tolerance.push_back(relative);
    }
    expected.push_back(cal.field_strength);
    tolerance.push_back(relative * cal.field_strength);
  };
  add_calibration(host, kCalibratorTolerance);
  compare("calibrator", got, expected, tolerance, "(b, F: uT; W)");

  // The buffer of the target's last accepted fit, fitted on the host in double by ml with the
  // calibrator's model.
  const std::vector<double> buffered = numbers(out, "buffered", 1);
  if (buffered.size() != 1) return;
  std::vector<V3> points;
  for (int i = 0; i < static_cast<int>(buffered[0]); ++i) {
    const std::vector<double> p = numbers(out, "buffer" + std::to_string(i), 3);
    if (p.size() == 3) points.emplace_back(p[0], p[1], p[2]);
  }
  core::MlFitOptions<double> options;
  options.model = quality.size() == 6 ? static_cast<core::ModelKind>(quality[1]) : q.model;
  options.loss = core::RobustLoss::kAuto;
  const auto ml = core::fit_ml(std::span<const V3>(points), options);
  if (!core::usable(ml.status)) {
    std::printf("FAIL calibrator_ml   the host's ml fit of the target's buffer failed: %s\n",
                core::to_string(ml.status));
    ++g_failures;
    return;
  }
  add_calibration(ml.calibration, kCalibratorVsMlTolerance);
  compare("calibrator_vs_ml", got, expected, tolerance, "(b, F: uT; W)");
  std::printf("     ml on the target's %zu buffered samples: b 1-sigma %.3g %.3g %.3g uT\n",
              points.size(), ml.uncertainty.hard_iron_sigma[0], ml.uncertainty.hard_iron_sigma[1],
              ml.uncertainty.hard_iron_sigma[2]);
}

}  // namespace

int main(int argc, char** argv) {
  const std::string mode = argc == 3 ? argv[1] : "";
  if (mode != "core" && mode != "calibrator") {
    std::printf("usage: host_reference core|calibrator TARGET_OUTPUT_FILE\n");
    return 2;
  }
  const Output out = read_output(argv[2]);
  if (out.find("done") == out.end()) {
    std::printf("FAIL the target program did not finish (no \"done\" line)\n");
    ++g_failures;
  }
  if (mode == "core") {
    check_core(out);
    check_ahrs(out);
  } else {
    check_calibrator(out);
  }
  print_costs(out);
  if (g_failures != 0) {
    std::printf("host_reference: %d failed\n", g_failures);
    return 1;
  }
  std::printf("host_reference: every target result within its tolerance of the host's\n");
  return 0;
}
