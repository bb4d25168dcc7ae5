// Step 1 of the pipeline: the named methods on samples in memory, in one MethodRun shape.
#include <fmt/format.h>

#include <cmath>
#include <vector>

#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/io/thread_runner.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "quality.hpp"

namespace magcal::pipeline {

using core::FitStatus;
using core::ModelKind;

namespace {

// The ML summary's figures in the run.
void take_ml(const core::MlFitSummary<double>& r, MethodRun* run) {
  run->calibration = r.calibration;
  run->status = r.status;
  run->iterations = r.iterations;
  run->stop_reason = r.stop_reason;
  run->loss = r.loss;
  run->loss_scale = r.loss_scale;
  run->rejection_threshold = r.rejection_threshold;
  if (core::usable(r.status)) run->uncertainty = r.uncertainty;
}

MethodRun run_circle(std::span<const Eigen::Vector3d> samples) {
  MethodRun run;
  run.method = Method::kMl;
  const auto c = core::fit_circle<double>(samples);
  run.status = c.status;
  run.iterations = c.iterations;
  run.stop_reason = c.stop_reason;
  if (core::usable(c.status)) {
    run.calibration = c.calibration;
    run.circle = c;
    run.note =
        "offset-2d: circle fit in the rotation plane; valid for heading only while the device "
        "turns in that plane (the offset along its normal includes the vertical field)";
  }
  return run;
}

// Inputs of at least 4 times this many samples are fitted first on a subset of about this size.
constexpr std::size_t kStartSubset = 32768;

// Why `auto` chose its model, with every model's criterion.
std::string selection_note(const MethodRun::ModelSelection& sel) {
  std::string parts;
  for (int m = 0; m < 3; ++m) {
    const char* name = core::to_string(static_cast<ModelKind>(m));
    parts += parts.empty() ? "" : ", ";
    if (sel.bic[m])
      parts += fmt::format("{} {:.1f}", name, *sel.bic[m]);
    else
      parts += fmt::format("{} failed ({})", name, core::to_string(sel.status[m]));
  }
  return fmt::format(
      "model auto chose {}: lowest Bayesian information criterion N ln(RSS/N) + k ln N, RSS the "
      "sum of squared geometric residuals ({})",
      core::to_string(sel.chosen), parts);
}

MethodRun run_ml(std::span<const Eigen::Vector3d> samples, const FitOptions& s) {
  if (s.model == ModelKind::kOffset2d) return run_circle(samples);
  const io::ThreadRunner threads(s.tasks);
  core::MlFitOptions<double> o;
  o.runner = threads.get();
  if (s.max_iterations > 0) o.max_iterations = s.max_iterations;
  if (s.tolerance > 0) o.step_tolerance = s.tolerance;
  o.loss = s.robust;
  // Large inputs: the start, the robust decision and the first iterations on every k-th sample,
  // the last iterations on all of them (MlFitOptions::start_samples): the same minimum in about
  // two passes over the samples instead of ten or more.
  std::vector<Eigen::Vector3d> subset;
  if (samples.size() >= 4 * kStartSubset) {
    const std::size_t stride = samples.size() / kStartSubset;
    subset.reserve(samples.size() / stride + 1);
    for (std::size_t i = 0; i < samples.size(); i += stride) subset.push_back(samples[i]);
    o.start_samples = subset;
  }
  MethodRun run;
  run.method = Method::kMl;
  if (s.model) {
    o.model = *s.model;
    take_ml(core::fit_ml(samples, o), &run);
    return run;
  }
  const auto sel = core::fit_ml_auto(samples, o);
  if (!sel.ok) {
    // Report the failure of the largest model that could not be fitted, or the smallest's.
    run.status = sel.fits[0].status;
    for (const auto& f : sel.fits)
      if (!core::usable(f.status)) run.status = f.status;
    return run;
  }
  take_ml(sel.best(), &run);
  MethodRun::ModelSelection ms;
  ms.chosen = sel.chosen;
  for (int m = 0; m < 3; ++m) {
    ms.status[m] = sel.fits[m].status;
    if (core::usable(sel.fits[m].status)) ms.bic[m] = sel.bic[m];
  }
  run.note = selection_note(ms);
  run.model_selection = ms;
  return run;
}

MethodRun run_sphere(std::span<const Eigen::Vector3d> samples, const FitOptions& s) {
  core::SphereFitOptions<double> o;
  if (s.max_iterations > 0) o.max_iterations = s.max_iterations;
  if (s.tolerance > 0) o.step_tolerance = s.tolerance;
  if (s.fix_radius) {
    o.fix_radius = true;
    o.radius = *s.field_strength;
  }
  const auto r = core::fit_sphere_newton(samples, o);
  MethodRun run;
  run.method = Method::kSphereNewton;
  run.calibration = r.calibration;
  run.status = r.status;
  run.iterations = r.iterations;
  run.stop_reason = r.stop_reason;
  return run;
}

MethodRun run_ellipsoid(std::span<const Eigen::Vector3d> samples) {
  const auto r = core::fit_ellipsoid(samples);
  MethodRun run;
  run.method = Method::kEllipsoid;
  run.calibration = r.calibration;
  run.status = r.status;
  if (r.solution == core::EllipsoidSolution::kLiGriffiths) {
    run.used_li_griffiths = true;
    run.note =
        "the unit-norm algebraic fit was not an ellipsoid; used the Li-Griffiths "
        "ellipsoid-specific constraint";
  }
  return run;
}

// The fitted F, then FitOptions::field_strength.
MethodRun finish(MethodRun run, const FitOptions& s) {
  run.fitted_field_strength = run.calibration.field_strength;
  if (core::usable(run.status) && s.field_strength &&
      !(s.fix_radius && run.method == Method::kSphereNewton))
    run.calibration = run.calibration.rescaled_to(*s.field_strength);
  return run;
}

}  // namespace

void validate(const FitOptions& s) {
  if (s.field_strength && !(*s.field_strength > 0 && std::isfinite(*s.field_strength)))
    throw OptionsError(
        OptionsError::Problem::kFieldStrengthNotPositive,
        fmt::format("the field strength must be a positive number, got {}", *s.field_strength),
        *s.field_strength);
  if (s.field_strength && *s.field_strength > core::kMaxFieldStrength)
    throw OptionsError(OptionsError::Problem::kFieldStrengthTooLarge,
                       fmt::format("the field strength must be at most {}, got {}",
                                   core::kMaxFieldStrength, *s.field_strength),
                       *s.field_strength);
  if (s.fix_radius && s.method == Method::kSphereNewton && !s.field_strength)
    throw OptionsError(OptionsError::Problem::kFixRadiusWithoutFieldStrength,
                       "a fixed radius needs a field strength F (the radius to hold)");
  if (!(s.forgetting_factor > 0 && s.forgetting_factor <= 1))
    throw OptionsError(
        OptionsError::Problem::kForgettingFactorOutOfRange,
        fmt::format("the forgetting factor must be in (0, 1], got {}", s.forgetting_factor),
        s.forgetting_factor);
  if (!(s.max_iterations >= 0 && s.max_iterations <= kMaxIterationsLimit))
    throw OptionsError(OptionsError::Problem::kMaxIterationsOutOfRange,
                       fmt::format("the iteration limit must be within [0, {}] (0: the default), "
                                   "got {}",
                                   kMaxIterationsLimit, s.max_iterations),
                       s.max_iterations);
  if (!(s.tolerance >= 0 && s.tolerance <= kMaxTolerance))
    throw OptionsError(OptionsError::Problem::kToleranceOutOfRange,
                       fmt::format("the tolerance must be within [0, {}] (0: the default), got {}",
                                   kMaxTolerance, s.tolerance),
                       s.tolerance);
}

MethodRun run_method(std::span<const Eigen::Vector3d> samples, const FitOptions& s) {
  validate(s);
  // Squares of such samples overflow or underflow: no method's figures would mean anything
  // (calibrate() refuses them first as out_of_range; this covers direct callers, e.g. --compare).
  if (scale_refusal(samples).kind == RefusalKind::kOutOfRange) {
    MethodRun run;
    run.method = s.method;
    run.status = FitStatus::kNonFinite;
    return run;
  }
  switch (s.method) {
    case Method::kMl:
      return finish(run_ml(samples, s), s);
    case Method::kMinMax:
    case Method::kEllipsoidRls: {
      StreamingFit fit(s);
      for (const auto& x : samples) fit.update(x);
      return fit.result();
    }
    case Method::kSphereNewton:
      return finish(run_sphere(samples, s), s);
    case Method::kEllipsoid:
      return finish(run_ellipsoid(samples), s);
  }
  return {};
}

StreamingFit::StreamingFit(const FitOptions& options)
    : options_(options), active_(is_streaming(options.method)), rls_([&] {
        core::EllipsoidRls<double>::Settings r;
        r.forgetting_factor = options.forgetting_factor;
        return r;
      }()) {
  validate(options);
}

void StreamingFit::update(const Eigen::Vector3d& x) {
  if (options_.method == Method::kMinMax)
    minmax_.update(x);
  else if (options_.method == Method::kEllipsoidRls)
    rls_.update(x);
}

MethodRun StreamingFit::result() const {
  MethodRun run;
  run.method = options_.method;
  if (options_.method == Method::kMinMax) {
    const auto r = minmax_.result();
    run.calibration = r.calibration;
    run.status = r.status;
  } else if (options_.method == Method::kEllipsoidRls) {
    const auto r = rls_.result();
    run.calibration = r.calibration;
    run.status = r.status;
  }
  return finish(std::move(run), options_);
}

}  // namespace magcal::pipeline
