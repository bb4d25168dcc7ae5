// Numerics over scales: the same recording in unit scale, in raw counts with a large offset (1e6
// counts, field 100 counts), in tesla (field 1e-6) and in nanotesla (field 1e5) must give every
// method the same relative accuracy. The four data sets are one set of field directions and noise
// deviates, scaled and shifted, so their relative errors may differ only by rounding.
#include <gtest/gtest.h>

#include <span>
#include <string>
#include <vector>

#include "../support/synthetic.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace magcal::test {
namespace {

using Samples = std::vector<Eigen::Vector3d>;

struct Scale {
  const char* name;
  double field;       // F, input units
  double offset_abs;  // |b|, input units
};

// Unit scale has |b| = 3 F, a common ratio for a board with a battery nearby.
constexpr Scale kUnit{"unit", 1.0, 3.0};
constexpr Scale kScales[] = {
    {"counts, offset 1e6, field 100", 100.0, 1e6},
    {"tesla, field 1e-6", 1e-6, 3e-6},
    {"nanotesla, field 1e5", 1e5, 3e5},
};

struct Fit {
  core::Calibration<double> calibration;
  core::FitStatus status;
};

Fit run(const std::string& method, const Samples& s) {
  const std::span<const Eigen::Vector3d> span(s);
  if (method == "minmax") {
    core::MinMaxCalibrator<double> mm;
    for (const auto& x : s) mm.update(x);
    const auto r = mm.result();
    return {r.calibration, r.status};
  }
  if (method == "sphere-newton") {
    const auto r = core::fit_sphere_newton(span, core::SphereFitOptions<double>{});
    return {r.calibration, r.status};
  }
  if (method == "ellipsoid-rls") {
    core::EllipsoidRls<double> rls;
    for (const auto& x : s) rls.update(x);
    const auto r = rls.result();
    return {r.calibration, r.status};
  }
  if (method == "ellipsoid") {
    const auto r = core::fit_ellipsoid(span);
    return {r.calibration, r.status};
  }
  core::MlFitOptions<double> o;
  o.model = ModelKind::kFull;
  const auto r = core::fit_ml(span, o);
  return {r.calibration, r.status};
}

/// The truth model each method estimates: the offset-only methods get W = I.
ModelKind model_of(const std::string& method) {
  if (method == "minmax" || method == "sphere-newton") return ModelKind::kOffset;
  if (method == "ellipsoid-rls") return ModelKind::kDiagonal;
  return ModelKind::kFull;
}

struct Errors {
  double b, w, f;  // |b - b_true| / F, |W - W_true| / |W_true|, |F - F_true| / F_true
};

/// A recording in unit scale (F = 1, b = 3 b_dir) and its calibration truth; `shift` is the
/// unit-scale offset direction, reused at every scale.
struct Recording {
  core::Calibration<double> truth;  // unit scale
  Eigen::Vector3d offset_direction;
  Samples unit;  // x = b + W^-1 d + noise, F = 1
};

Recording make_recording(ModelKind kind, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  Recording r;
  r.truth = random_truth(rng, kind, kUnit.field, kUnit.offset_abs, 1.5);
  r.offset_direction = r.truth.hard_iron.normalized();
  r.unit = make_samples(r.truth, 600, 0.01, rng);  // noise 1 % of F per axis
  return r;
}

/// The recording at another scale: field F and |b| = offset_abs in the same direction.
Samples rescale(const Recording& r, const Scale& s, core::Calibration<double>* truth) {
  *truth = r.truth;
  truth->field_strength = s.field;
  truth->hard_iron = s.offset_abs * r.offset_direction;
  Samples out;
  out.reserve(r.unit.size());
  for (const auto& x : r.unit) out.push_back(truth->hard_iron + s.field * (x - r.truth.hard_iron));
  return out;
}

Errors errors(const Fit& fit, const core::Calibration<double>& truth) {
  const auto& c = fit.calibration;
  return {hard_iron_err(c, truth), rel_err(c.soft_iron, truth.soft_iron),
          std::abs(c.field_strength - truth.field_strength) / truth.field_strength};
}

class NumericScales : public testing::TestWithParam<std::string> {};

TEST_P(NumericScales, SameRelativeAccuracyAtEveryScale) {
  const std::string method = GetParam();
  const Recording rec = make_recording(model_of(method), 20240601);
  const Fit unit = run(method, rec.unit);
  ASSERT_TRUE(core::usable(unit.status)) << method << ": " << core::to_string(unit.status);
  const Errors e0 = errors(unit, rec.truth);
  // The method works at unit scale (1 % noise, 600 tumbling samples). minmax takes the extreme
  // samples, so its error is of the order of the noise.
  EXPECT_LT(e0.b, 0.02) << method;
  EXPECT_LT(e0.w, 0.02) << method;
  EXPECT_LT(e0.f, 0.02) << method;

  for (const Scale& s : kScales) {
    SCOPED_TRACE(method + " at " + s.name);
    core::Calibration<double> truth;
    const Samples data = rescale(rec, s, &truth);
    const Fit fit = run(method, data);
    ASSERT_TRUE(core::usable(fit.status)) << core::to_string(fit.status);
    const Errors e = errors(fit, truth);
    // Rounding of the shifted data costs about 1e-16 |b| / F = 1e-12 relative at 1e6 counts.
    const auto close = [](double a, double b) { return std::abs(a - b) <= 1e-6 * b + 1e-9; };
    EXPECT_TRUE(close(e.b, e0.b)) << "hard iron error " << e.b << " (unit scale " << e0.b << ")";
    EXPECT_TRUE(close(e.w, e0.w)) << "soft iron error " << e.w << " (unit scale " << e0.w << ")";
    EXPECT_TRUE(close(e.f, e0.f)) << "field error " << e.f << " (unit scale " << e0.f << ")";
  }
}

INSTANTIATE_TEST_SUITE_P(EveryMethod, NumericScales,
                         testing::Values("minmax", "sphere-newton", "ellipsoid-rls", "ellipsoid",
                                         "ml"),
                         [](const testing::TestParamInfo<std::string>& info) {
                           std::string n = info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

}  // namespace
}  // namespace magcal::test
