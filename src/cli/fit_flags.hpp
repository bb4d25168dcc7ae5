// The fitting flags of `magcal fit` and `magcal report`, turned into the pipeline's typed options,
// and the pipeline's errors and refusals turned into messages that name those flags.
#pragma once

#include <CLI/CLI.hpp>
#include <optional>
#include <string>
#include <vector>

#include "advice.hpp"
#include "magcal/pipeline/calibrate.hpp"

namespace magcal::cli {

struct FitFlags {
  std::string method = "ml";
  std::string model = "auto";
  std::string robust = "auto";
  std::optional<double> field_strength;
  bool fix_radius = false;
  int max_iterations = 0;
  double tolerance = 0;
  double forgetting_factor = 1.0;

  /// The typed options (the names were checked by CLI11 against the pipeline's own).
  pipeline::FitOptions options() const;
};

/// Registers -m, --model, -F and the fitters' tuning options (--fix-radius, --max-iterations,
/// --tolerance, --forgetting-factor) into *fit, in the --help order (fit, batch).
void add_fit_flags(CLI::App* cmd, FitFlags* fit);

/// Every method name, in the order `--compare` prints them.
std::vector<std::string> method_names();

/// "--field-strength must be within (0, 1000000000], got VALUE": fit's and simulate's message.
std::string field_strength_message(double value);

/// The options error in the CLI's words: the flags that clash.
std::string flag_message(const pipeline::OptionsError& e);

/// The refusal's message with the options of `command` that get further, where the pipeline found
/// any (its remedy); `method` is the method asked for.
std::string refusal_message(const pipeline::Refusal& r, Command command, pipeline::Method method);

/// Reason i of the verdict with its remedy as `command`'s options, where there is one.
std::string reason_message(const pipeline::Verdict& v, std::size_t i, Command command,
                           pipeline::Method method);

}  // namespace magcal::cli
