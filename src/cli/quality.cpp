#include "quality.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "magcal/core/crb.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/core/robust_scale.hpp"

namespace magcal::cli {

namespace {

// The verdict's thresholds (docs/quality.md): {good if at most / at least, acceptable if ...}.
constexpr double kHeadingGoodDeg = 0.5, kHeadingAcceptableDeg = 2.0;
constexpr double kCoverageGood = 50, kCoverageAcceptable = 25;
constexpr double kAngleCoverageGood = 90, kAngleCoverageAcceptable = 50;
constexpr double kResidualGood = 2, kResidualAcceptable = 5;
constexpr double kRejectedGood = 1, kRejectedAcceptable = 10;
// Refusal: fewer samples than this, for every method (an ellipsoid has 9 parameters; no method's
// figures mean anything below it).
constexpr std::size_t kMinSamples = 10;
// Refusal: a predicted hard-iron 1-sigma above this share of F.
constexpr double kMaxHardIronSigmaOfField = 0.10;

// Level 0 (good), 1 (acceptable) or 2 (poor) of a figure that should be small, or large.
int at_most(double v, double good, double acceptable) {
  return v <= good ? 0 : v <= acceptable ? 1 : 2;
}
int at_least(double v, double good, double acceptable) {
  return v >= good ? 0 : v >= acceptable ? 1 : 2;
}

const char* rating_of(int level) {
  return level == 0 ? "good" : level == 1 ? "acceptable" : "poor";
}

}  // namespace

GeometryCheck check_geometry(std::span<const Eigen::Vector3d> samples, const MethodRun& run) {
  GeometryCheck g;
  g.geometry = core::sample_geometry<double>(samples);
  double sigma = INFINITY;
  if (core::usable(run.status) && run.uncertainty && run.uncertainty->noise_sigma > 0)
    sigma = std::min(sigma, run.uncertainty->noise_sigma);
  // The noise of the surface fits, from at most 20,000 evenly spaced samples (plenty for a
  // standard deviation, and it keeps this check a small share of a million-row fit).
  std::vector<Eigen::Vector3d> thin;
  std::span<const Eigen::Vector3d> few = samples;
  if (samples.size() > 20000) {
    const std::size_t stride = samples.size() / 20000 + 1;
    for (std::size_t i = 0; i < samples.size(); i += stride) thin.push_back(samples[i]);
    few = thin;
  }
  const auto e = core::fit_ellipsoid<double>(few);
  if (core::usable(e.status))
    sigma = std::min(sigma, core::robust_sigma<double>(few, e.calibration));
  const auto c = run.circle ? *run.circle : core::fit_circle<double>(few);
  if (core::usable(c.status)) sigma = std::min(sigma, c.residual_rms);
  g.noise_sigma = std::isfinite(sigma) ? sigma : 0.0;
  g.kind = core::classify_geometry(g.geometry, g.noise_sigma);
  return g;
}

std::string geometry_refusal(const GeometryCheck& g) {
  const auto& s = g.geometry.spread;
  switch (g.kind) {
    case core::GeometryKind::kIdentical:
      return fmt::format(
          "the samples are all nearly identical (spread {:.3g} against a noise of {:.3g}): the "
          "device was hardly turned. Record while turning it through all orientations (a figure-8 "
          "reaching all eight octants)",
          s(0), g.noise_sigma);
    case core::GeometryKind::kCollinear:
      return fmt::format(
          "the samples vary along one line only (spreads {:.3g}, {:.3g}, {:.3g} against a noise "
          "of {:.3g}): no surface can be fitted. Turn the device through all orientations",
          s(0), s(1), s(2), g.noise_sigma);
    case core::GeometryKind::kPlanar:
      return fmt::format(
          "the samples lie in one plane (thickness {:.3g} against a noise of {:.3g}, in-plane "
          "spread {:.3g}): the device only turned about one axis (yaw only, as in a level "
          "flight or drive), so a 3-D calibration is not determined. The data support a 2-D "
          "hard-iron estimate if they go round most of a circle: fit with --model offset-2d "
          "(valid while the device stays level), or record again tilting the device through all "
          "orientations",
          s(2), g.noise_sigma, s(0));
    case core::GeometryKind::kVolume:
      return "";
  }
  return "";
}

std::string conditioning_refusal(const MethodRun& run) {
  if (!core::usable(run.status) || run.circle) return "";
  if (run.method != "ml" || !run.uncertainty) return "";
  const auto& u = *run.uncertainty;
  if (!u.valid)
    return "the fit is singular at its solution: the data cannot fix every parameter of the "
           "model. Record with more orientations, or fit a smaller --model (offset)";
  const double worst = u.hard_iron_sigma.maxCoeff();
  const double field =
      run.fitted_field_strength > 0 ? run.fitted_field_strength : run.calibration.field_strength;
  if (!(worst <= kMaxHardIronSigmaOfField * field))
    return fmt::format(
        "the fit is ill-conditioned: the predicted 1-sigma of the hard iron is {:.3g}, {:.0f} % "
        "of the field {:.3g} (at most {:.0f} % is accepted): the samples cover too little of the "
        "sphere to fix the calibration. Record again turning the device through all "
        "orientations",
        worst, 100 * worst / field, field, 100 * kMaxHardIronSigmaOfField);
  return "";
}

Outliers find_outliers(std::span<const Eigen::Vector3d> samples, const MethodRun& run,
                       std::size_t first_row, std::span<const std::size_t> rows) {
  Outliers o;
  if (!(run.rejection_threshold > 0) || !core::usable(run.status)) return o;
  o.rejected.resize(samples.size());
  std::vector<std::size_t> rejected_rows;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const bool r =
        std::fabs(core::geometric_residual(run.calibration, samples[i])) > run.rejection_threshold;
    o.rejected[i] = r;
    if (r) rejected_rows.push_back(rows.empty() ? first_row + i : rows[i]);
  }
  o.count = rejected_rows.size();
  std::sort(rejected_rows.begin(), rejected_rows.end());  // a --max-samples selection is unordered
  // A disturbed stretch has accepted samples in it where the disturbed field happens to cross
  // the calibrated sphere: gaps up to 0.5 % of the recording (at least 5 rows) are merged.
  const std::size_t span_rows =
      rows.empty() ? samples.size() : *std::max_element(rows.begin(), rows.end());
  const std::size_t merge_gap = std::max<std::size_t>(5, span_rows / 200);
  for (const std::size_t row : rejected_rows) {
    if (!o.ranges.empty() && row <= o.ranges.back().second + merge_gap + 1)
      o.ranges.back().second = row;
    else
      o.ranges.emplace_back(row, row);
  }
  return o;
}

std::optional<double> predicted_heading_sigma_deg(const MethodRun& run, double dip_deg) {
  if (!run.uncertainty || !run.uncertainty->valid || run.circle) return std::nullopt;
  core::CramerRaoBound<double> cov;
  cov.status = core::FitStatus::kConverged;
  cov.model = run.uncertainty->model;
  cov.parameters = run.uncertainty->parameters;
  cov.covariance = run.uncertainty->covariance;
  // The covariance is of the fit with det(W) = 1 and its own F, before any rescaling.
  core::Calibration<double> c = run.calibration;
  if (run.fitted_field_strength > 0) c = c.rescaled_to(run.fitted_field_strength);
  const double h = core::heading_rms_bound_deg(cov, c, dip_deg);
  if (!std::isfinite(h)) return std::nullopt;
  return h;
}

Verdict judge(const Assessment& a, const MethodRun& run, const VerdictInputs& in,
              std::size_t samples) {
  Verdict v;
  int level = 0;
  auto add = [&](int l, std::string reason) {
    level = std::max(level, l);
    v.reasons.push_back(fmt::format("{}: {}", rating_of(l), reason));
  };
  if (a.fell_back_to_2d)
    add(2,
        "the samples lie in one plane, so only a 2-D hard-iron estimate (offset-2d) was fitted; "
        "it holds only while the device stays level. Tilt the device through all orientations "
        "for a 3-D calibration, or pass --model offset-2d if it never tilts");
  if (a.heading_sigma_deg) {
    const double h = *a.heading_sigma_deg;
    const int l = at_most(h, kHeadingGoodDeg, kHeadingAcceptableDeg);
    if (l > 0)
      add(l, fmt::format("predicted heading error {:.2f} deg RMS at dip {:.0f} deg (good <= {}, "
                         "acceptable <= {}): record more samples over more orientations",
                         h, a.dip_deg, kHeadingGoodDeg, kHeadingAcceptableDeg));
  }
  if (in.angle_coverage_percent) {
    const double c = *in.angle_coverage_percent;
    const int l = at_least(c, kAngleCoverageGood, kAngleCoverageAcceptable);
    if (l > 0)
      add(l, fmt::format("the turn covers {:.0f} % of the circle (good >= {:.0f} %, acceptable "
                         ">= {:.0f} %): turn the device through a full circle",
                         c, kAngleCoverageGood, kAngleCoverageAcceptable));
  } else if (in.coverage_percent) {
    const double c = *in.coverage_percent;
    const int l = at_least(c, kCoverageGood, kCoverageAcceptable);
    if (l > 0)
      add(l, fmt::format("coverage {:.0f} % of the sphere of directions (good >= {:.0f} %, "
                         "acceptable >= {:.0f} %): see the missing directions above",
                         c, kCoverageGood, kCoverageAcceptable));
  }
  {
    const double r = in.residual_std_percent;
    const int l = at_most(r, kResidualGood, kResidualAcceptable);
    if (l > 0)
      add(l, fmt::format("residual std {:.2f} % of F (good <= {:.0f} %, acceptable <= {:.0f} "
                         "%): a noisy sensor, a model too small for the soft iron (try --model "
                         "full), or a disturbed recording",
                         r, kResidualGood, kResidualAcceptable));
  }
  if (a.outliers.count > 0 && samples > 0) {
    const double p = 100.0 * static_cast<double>(a.outliers.count) / static_cast<double>(samples);
    const int l = at_most(p, kRejectedGood, kRejectedAcceptable);
    if (l > 0)
      add(l, fmt::format("{} samples ({:.1f} %) rejected as disturbed (good <= {:.0f} %, "
                         "acceptable <= {:.0f} %): keep magnets, motors and steel away while "
                         "recording",
                         a.outliers.count, p, kRejectedGood, kRejectedAcceptable));
  }
  if (run.status == core::FitStatus::kMaxIterations)
    add(1, "the fit stopped at its iteration limit before converging");
  v.rating = rating_of(level);
  if (v.reasons.empty()) v.reasons.push_back("good: every criterion is met");
  return v;
}

CheckedFit fit_checked(std::span<const Eigen::Vector3d> samples, const std::string& method,
                       const FitSettings& settings, bool magnetometer, const std::string& display,
                       const MethodRun* streamed) {
  CheckedFit f;
  f.run = streamed ? *streamed : run_method(method, samples, settings);
  Assessment& as = f.assess;
  as.geometry = check_geometry(samples, f.run);
  const core::GeometryKind kind = as.geometry.kind;
  const bool wants_2d = method == "ml" && settings.model == "offset-2d";
  if (kind == core::GeometryKind::kPlanar && method == "ml" && settings.model == "auto" &&
      magnetometer) {
    FitSettings s2 = settings;
    s2.model = "offset-2d";
    MethodRun planar = run_method("ml", samples, s2);
    // Only a turn through at least half the circle fixes its centre; a short arc is refused.
    // The in-plane spreads of a full turn are R / sqrt(2) each, of a half turn R / 3.2 across it:
    // samples that spread much less than the radius are a blob or a short arc, not a circle.
    if (core::usable(planar.status) && planar.circle &&
        planar.circle->angle_coverage_percent >= kAngleCoverageAcceptable &&
        planar.circle->radius <= 3.5 * as.geometry.geometry.spread(1)) {
      f.warning = fmt::format(
          "{}: the samples lie in one plane; --model auto fell back to offset-2d, a 2-D "
          "hard-iron estimate valid only while the device stays level (verdict poor)",
          display);
      f.run = planar;
      as.fell_back_to_2d = true;
    }
  }
  const bool planar_ok = kind == core::GeometryKind::kPlanar && (wants_2d || as.fell_back_to_2d);
  if (f.run.status == core::FitStatus::kTooFewSamples || samples.size() < kMinSamples) {
    f.run.status = core::FitStatus::kTooFewSamples;
    f.refusal_kind = core::to_string(f.run.status);
    f.refusal = refusal_reason(f.run, samples.size());
  } else if (kind != core::GeometryKind::kVolume && !planar_ok) {
    f.refusal_kind = core::to_string(kind);
    f.refusal = geometry_refusal(as.geometry);
  } else if (!core::usable(f.run.status)) {
    f.refusal_kind = core::to_string(f.run.status);
    f.refusal = refusal_reason(f.run, samples.size());
  } else if (std::string why = conditioning_refusal(f.run); !why.empty()) {
    f.refusal_kind = "ill_conditioned";
    f.refusal = std::move(why);
  }
  return f;
}

void assess_quality(CheckedFit* fit, std::span<const Eigen::Vector3d> samples,
                    std::size_t first_row, double dip_deg, double residual_std_percent,
                    std::optional<double> coverage_percent, bool magnetometer,
                    std::span<const std::size_t> rows) {
  Assessment& as = fit->assess;
  const MethodRun& run = fit->run;
  as.dip_deg = dip_deg;
  as.outliers = find_outliers(samples, run, first_row, rows);
  if (magnetometer) as.heading_sigma_deg = predicted_heading_sigma_deg(run, dip_deg);
  VerdictInputs in;
  in.residual_std_percent = residual_std_percent;
  if (as.outliers.count > 0) {
    // Judge the fit on the samples it kept; the rejected ones are judged by their share.
    core::ResidualAccumulator<double> kept(run.calibration);
    for (std::size_t i = 0; i < samples.size(); ++i)
      if (!as.outliers.rejected[i]) kept.update(samples[i]);
    in.residual_std_percent = kept.result().std_percent;
  }
  in.coverage_percent = coverage_percent;
  if (run.circle) {
    in.coverage_percent.reset();
    in.angle_coverage_percent = run.circle->angle_coverage_percent;
  }
  as.verdict = judge(as, run, in, samples.size());
}

nlohmann::json quality_json(const Assessment& a, const MethodRun& run) {
  nlohmann::json q = nlohmann::json::object();
  const auto& g = a.geometry;
  q["geometry"] = {{"kind", core::to_string(g.kind)},
                   {"spread", {g.geometry.spread(0), g.geometry.spread(1), g.geometry.spread(2)}},
                   {"noise_sigma", g.noise_sigma}};
  if (run.method == "ml" && !run.circle) {
    nlohmann::json o = {{"loss", core::to_string(run.loss)}, {"rejected", a.outliers.count}};
    if (run.rejection_threshold > 0) {
      o["scale"] = run.loss_scale;
      o["threshold"] = run.rejection_threshold;
      nlohmann::json ranges = nlohmann::json::array();
      constexpr std::size_t kMaxRanges = 100;
      for (std::size_t i = 0; i < a.outliers.ranges.size() && i < kMaxRanges; ++i)
        ranges.push_back({a.outliers.ranges[i].first, a.outliers.ranges[i].second});
      o["row_ranges"] = ranges;
      if (a.outliers.ranges.size() > kMaxRanges) o["row_ranges_truncated"] = true;
    }
    q["outliers"] = o;
  }
  if (run.uncertainty && run.uncertainty->valid) {
    const auto& u = *run.uncertainty;
    // b and W's sigmas refer to the fit before --field-strength rescaling; W's scale with it.
    const double k = run.fitted_field_strength > 0
                         ? run.calibration.field_strength / run.fitted_field_strength
                         : 1.0;
    nlohmann::json w = nlohmann::json::array();
    for (int r = 0; r < 3; ++r)
      w.push_back(
          {k * u.soft_iron_sigma(r, 0), k * u.soft_iron_sigma(r, 1), k * u.soft_iron_sigma(r, 2)});
    q["uncertainty"] = {
        {"b_sigma", {u.hard_iron_sigma.x(), u.hard_iron_sigma.y(), u.hard_iron_sigma.z()}},
        {"W_sigma", w},
        {"noise_sigma", u.noise_sigma},
        {"dip_deg", a.dip_deg}};
    if (a.heading_sigma_deg) q["uncertainty"]["heading_sigma_deg"] = *a.heading_sigma_deg;
  }
  q["verdict"] = {{"rating", a.verdict.rating}, {"reasons", a.verdict.reasons}};
  return q;
}

}  // namespace magcal::cli
