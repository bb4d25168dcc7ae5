#include "methods.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/io/thread_runner.hpp"

namespace magcal::cli {

using core::FitStatus;
using core::ModelKind;

const std::vector<std::string>& method_names() {
  static const std::vector<std::string> names = {"minmax", "sphere-newton", "ellipsoid-rls",
                                                 "ellipsoid", "ml"};
  return names;
}

namespace {

core::RobustLoss parse_robust(const std::string& r) {
  if (r == "auto") return core::RobustLoss::kAuto;
  if (r == "none") return core::RobustLoss::kNone;
  if (r == "huber") return core::RobustLoss::kHuber;
  if (r == "cauchy") return core::RobustLoss::kCauchy;
  throw std::invalid_argument(
      fmt::format("unknown robust loss '{}': expected auto, none, huber or cauchy", r));
}

// The ML summary's figures in the run.
void take_ml(const core::MlFitSummary<double>& r, MethodRun* run) {
  run->calibration = r.calibration;
  run->status = r.status;
  run->iterations = r.iterations;
  run->loss = r.loss;
  run->loss_scale = r.loss_scale;
  run->rejection_threshold = r.rejection_threshold;
  if (core::usable(r.status)) run->uncertainty = r.uncertainty;
}

MethodRun run_circle(std::span<const Eigen::Vector3d> samples) {
  MethodRun run;
  run.method = "ml";
  const auto c = core::fit_circle<double>(samples);
  run.status = c.status;
  run.iterations = c.iterations;
  if (core::usable(c.status)) {
    run.calibration = c.calibration;
    run.circle = c;
    run.extra["plane"] = {{"normal", {c.normal.x(), c.normal.y(), c.normal.z()}},
                          {"angle_coverage_percent", c.angle_coverage_percent},
                          {"out_of_plane_rms", c.out_of_plane_rms}};
    run.note =
        "offset-2d: circle fit in the rotation plane; valid for heading only while the device "
        "turns in that plane (the offset along its normal includes the vertical field)";
  }
  return run;
}

// Inputs of at least 4 times this many samples are fitted first on a subset of about this size.
constexpr std::size_t kStartSubset = 32768;

ModelKind parse_model(const std::string& m) {
  if (m == "offset") return ModelKind::kOffset;
  if (m == "diagonal") return ModelKind::kDiagonal;
  if (m == "full") return ModelKind::kFull;
  throw std::invalid_argument(
      fmt::format("unknown model '{}': expected auto, offset, diagonal, full or offset-2d", m));
}

MethodRun run_ml(std::span<const Eigen::Vector3d> samples, const FitSettings& s) {
  const io::ThreadRunner threads;
  core::MlFitOptions<double> o;
  o.runner = threads.get();
  if (s.max_iterations > 0) o.max_iterations = s.max_iterations;
  if (s.tolerance > 0) o.step_tolerance = s.tolerance;
  o.loss = parse_robust(s.robust);
  if (s.model == "offset-2d") return run_circle(samples);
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
  run.method = "ml";
  if (s.model != "auto") {
    o.model = parse_model(s.model);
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
  nlohmann::json bic = nlohmann::json::object();
  std::string parts;
  for (int m = 0; m < 3; ++m) {
    const char* name = core::to_string(static_cast<ModelKind>(m));
    if (core::usable(sel.fits[m].status)) {
      bic[name] = sel.bic[m];
      parts += fmt::format("{}{} {:.1f}", parts.empty() ? "" : ", ", name, sel.bic[m]);
    } else {
      bic[name] = nullptr;
      parts += fmt::format("{}{} failed ({})", parts.empty() ? "" : ", ", name,
                           core::to_string(sel.fits[m].status));
    }
  }
  run.note = fmt::format(
      "model auto chose {}: lowest Bayesian information criterion N ln(RSS/N) + k ln N, RSS the "
      "sum of squared geometric residuals ({})",
      core::to_string(sel.chosen), parts);
  run.extra["model_selection"] = {
      {"criterion", "bic"}, {"bic", bic}, {"chosen", core::to_string(sel.chosen)}};
  return run;
}

}  // namespace

namespace {

// The fitted F, then --field-strength.
MethodRun finish(MethodRun run, const FitSettings& s) {
  run.fitted_field_strength = run.calibration.field_strength;
  if (core::usable(run.status) && s.field_strength &&
      !(s.fix_radius && run.method == "sphere-newton"))
    run.calibration = run.calibration.rescaled_to(*s.field_strength);
  return run;
}

}  // namespace

MethodRun run_method(const std::string& method, std::span<const Eigen::Vector3d> samples,
                     const FitSettings& s) {
  MethodRun run;
  run.method = method;
  if (method == "ml") {
    run = run_ml(samples, s);
  } else if (method == "minmax" || method == "ellipsoid-rls") {
    StreamingFit fit(method, s);
    for (const auto& x : samples) fit.update(x);
    return fit.result();
  } else if (method == "sphere-newton") {
    core::SphereFitOptions<double> o;
    if (s.max_iterations > 0) o.max_iterations = s.max_iterations;
    if (s.tolerance > 0) o.step_tolerance = s.tolerance;
    if (s.fix_radius) {
      if (!s.field_strength)
        throw std::invalid_argument("--fix-radius needs --field-strength F (the radius to hold)");
      o.fix_radius = true;
      o.radius = *s.field_strength;
    }
    const auto r = core::fit_sphere_newton(samples, o);
    run.calibration = r.calibration;
    run.status = r.status;
    run.iterations = r.iterations;
  } else if (method == "ellipsoid") {
    const auto r = core::fit_ellipsoid(samples);
    run.calibration = r.calibration;
    run.status = r.status;
    if (r.solution == core::EllipsoidSolution::kLiGriffiths)
      run.note =
          "the unit-norm algebraic fit was not an ellipsoid; used the Li-Griffiths "
          "ellipsoid-specific constraint";
  } else {
    throw std::invalid_argument(fmt::format(
        "unknown method '{}': expected one of minmax, sphere-newton, ellipsoid-rls, ellipsoid, ml",
        method));
  }
  return finish(std::move(run), s);
}

StreamingFit::StreamingFit(const std::string& method, const FitSettings& settings)
    : method_(method),
      settings_(settings),
      active_(method == "minmax" || method == "ellipsoid-rls"),
      rls_([&] {
        core::EllipsoidRls<double>::Settings r;
        r.forgetting_factor = settings.forgetting_factor;
        return r;
      }()) {}

void StreamingFit::update(const Eigen::Vector3d& x) {
  if (method_ == "minmax")
    minmax_.update(x);
  else if (method_ == "ellipsoid-rls")
    rls_.update(x);
}

MethodRun StreamingFit::result() const {
  MethodRun run;
  run.method = method_;
  if (method_ == "minmax") {
    const auto r = minmax_.result();
    run.calibration = r.calibration;
    run.status = r.status;
  } else {
    const auto r = rls_.result();
    run.calibration = r.calibration;
    run.status = r.status;
  }
  return finish(std::move(run), settings_);
}

std::string refusal_reason(const MethodRun& run, std::size_t samples) {
  switch (run.status) {
    case FitStatus::kTooFewSamples:
      return fmt::format(
          "only {} usable samples: method {} needs more (at least 10 for an ellipsoid). Record "
          "a few hundred samples while turning the device through all orientations.",
          samples, run.method);
    case FitStatus::kDegenerate:
      return fmt::format(
          "the samples cannot determine a {} calibration: they are (nearly) identical, lie on a "
          "line, or lie in one plane (only yaw). Turn the device through all orientations "
          "(a figure-8 reaching all eight octants) and record again.",
          run.method);
    case FitStatus::kNotAnEllipsoid:
      return "the fitted surface is not an ellipsoid (the data do not fit a hard/soft-iron "
             "model: too noisy, too little of the sphere covered, or disturbed by a moving "
             "magnet). Record again with full coverage, away from magnets and motors.";
    case FitStatus::kNonFinite:
      return "a sample or an intermediate value is not a finite number.";
    default:
      return "";
  }
}

}  // namespace magcal::cli
