#include "fit_flags.hpp"

#include <fmt/format.h>

#include "shared_options.hpp"

namespace magcal::cli {

pipeline::FitOptions FitFlags::options() const {
  pipeline::FitOptions o;
  o.method = pipeline::parse_method(method).value_or(pipeline::Method::kMl);
  pipeline::parse_model(model, &o.model);
  o.robust = pipeline::parse_robust(robust).value_or(core::RobustLoss::kAuto);
  o.field_strength = field_strength;
  o.fix_radius = fix_radius;
  o.max_iterations = max_iterations;
  o.tolerance = tolerance;
  o.forgetting_factor = forgetting_factor;
  return o;
}

void add_fit_flags(CLI::App* cmd, FitFlags* fit) {
  add_method_option(cmd, &fit->method, "Fitting method");
  add_model_option(cmd, &fit->model);
  add_field_strength_option(cmd, &fit->field_strength,
                            "Scale W so that |m_cal| = F (e.g. 50 for uT, 1 for unit vectors); "
                            "default:\ndet(W) = 1 and F in the input's units");
  cmd->add_flag("--fix-radius", fit->fix_radius,
                "sphere-newton: hold the radius at --field-strength instead of fitting it");
  cmd->add_option("--max-iterations", fit->max_iterations,
                  "Iteration limit of sphere-newton and ml (default 50 and 100)")
      ->check(whole_number_within(0, pipeline::kMaxIterationsLimit, "0: the method's default"));
  cmd->add_option("--tolerance", fit->tolerance,
                  "Stop when the update norm falls below this (normalised units, about the\n"
                  "field radius = 1; default 1e-10)");
  cmd->add_option("--forgetting-factor", fit->forgetting_factor,
                  "ellipsoid-rls: lambda in (0, 1]; below 1 older samples are forgotten")
      ->capture_default_str();
}

std::vector<std::string> method_names() {
  std::vector<std::string> names;
  for (const auto m : pipeline::kAllMethods) names.emplace_back(pipeline::to_string(m));
  return names;
}

std::string field_strength_message(double value) {
  return fmt::format("--field-strength must be within (0, {}], got {}", core::kMaxFieldStrength,
                     value);
}

std::string flag_message(const pipeline::OptionsError& e) {
  using P = pipeline::OptionsError::Problem;
  switch (e.problem()) {
    case P::kFixRadiusWithoutFieldStrength:
      return "--fix-radius needs --field-strength F (the radius to hold)";
    case P::kForgettingFactorOutOfRange:
      return fmt::format("--forgetting-factor must be in (0, 1], got {}", e.value());
    case P::kFieldStrengthNotPositive:
    case P::kFieldStrengthTooLarge:
      return field_strength_message(e.value());
    case P::kMaxIterationsOutOfRange:
      return fmt::format(
          "--max-iterations must be within [0, {}] (0: the method's default), got {}",
          pipeline::kMaxIterationsLimit, e.value());
    case P::kToleranceOutOfRange:
      return fmt::format("--tolerance must be within [0, {}] (0: the default, 1e-10), got {}",
                         pipeline::kMaxTolerance, e.value());
  }
  return e.what();
}

std::string refusal_message(const pipeline::Refusal& r, Command command, pipeline::Method method) {
  return r.message + remedy_hint(r.remedy, command, method);
}

std::string reason_message(const pipeline::Verdict& v, std::size_t i, Command command,
                           pipeline::Method method) {
  if (i >= v.reasons.size()) return "";
  if (i >= v.findings.size()) return v.reasons[i];
  return v.reasons[i] + remedy_hint(v.findings[i].remedy, command, method);
}

}  // namespace magcal::cli
