// The options several subcommands share, defined once: one name per idea, the same help text
// and the same validator wherever an option exists (docs/cli.md lists the vocabulary and the old
// spellings). An old spelling is a hidden alias: left out of --help, validated like the new name,
// and not to be given together with it.
//
// Numbers are checked when the command line is parsed (a usage error, exit 2, before anything is
// read or written) except where a library checks them itself: the fitting options by
// pipeline::validate (fit_flags.hpp), the simulation's by io::simulate.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace magcal::cli {

/// An interval of numbers, for a validator and its message ("[-90, 90]", "(0, 1]").
struct Interval {
  double lo = 0, hi = 0;
  bool lo_open = false, hi_open = false;
};

/// "[lo, hi]" with the brackets of the open ends.
std::string to_string(const Interval& range);

/// The message for `text` when it is not a finite number within `range` ("expected a number
/// within [-90, 90] (degrees), got 'nan'"); "" when it is one. `what` says what the number is.
std::string check_number(const std::string& text, const Interval& range, const std::string& what);

/// A CLI11 validator of check_number (CLI11 puts the option's name in front of the message).
CLI::Validator number_within(const Interval& range, const std::string& what);

/// A validator for a whole number in digits (no sign, no exponent, no point) within [lo, hi].
CLI::Validator whole_number_within(std::uint64_t lo, std::uint64_t hi, const std::string& what);

/// The units a sample file's numbers may be in (--units): nT, uT, mT, T, gauss, mG, counts.
const std::vector<std::string>& unit_names();

/// -q, --quiet: no notices on standard error (warnings and errors still print).
/// --max-samples N: 0 (keep all) or at least 100 (one sample per direction cell), as in fit.
void add_max_samples_option(CLI::App* cmd, std::size_t* max_samples, const std::string& help);
void add_quiet_flag(CLI::App* cmd, bool* quiet);

/// -m, --method: the fitting method, checked against the pipeline's names.
void add_method_option(CLI::App* cmd, std::string* method, const std::string& help);

/// --model: the calibration model (auto, offset, diagonal, full, offset-2d).
void add_model_option(CLI::App* cmd, std::string* model);

/// --units: what the raw samples are in, one of unit_names().
void add_units_option(CLI::App* cmd, std::string* units, const std::string& help);

/// --counts-per-gauss N: the sensor's raw counts per gauss (with --units counts), (0, 1e9].
void add_counts_per_gauss_option(CLI::App* cmd, std::optional<double>* counts_per_gauss,
                                 const std::string& help);

/// --dip D: the inclination in degrees, within [-90, 90]; `old_name` (e.g. "--dip-deg") adds a
/// hidden alias.
template <typename T>
CLI::Option* add_dip_option(CLI::App* cmd, T* dip_deg, const std::string& help,
                            const std::string& old_name = "");

/// -F, --field-strength F (checked by the library that uses it: pipeline::validate for the fit,
/// io::simulate for a simulation); `old_name` (e.g. "--field") adds a hidden alias.
template <typename T>
CLI::Option* add_field_strength_option(CLI::App* cmd, T* field_strength, const std::string& help,
                                       const std::string& old_name = "");

/// --declination DEG: magnetic declination, east positive, within [-180, 180].
void add_declination_option(CLI::App* cmd, std::optional<double>* declination_deg,
                            const std::string& help);

/// Where and when, for the geomagnetic model: --location LAT,LON[,ALT_KM], --date, and the model,
/// --geomag-model. `old_model_alias`: also the hidden --model (heading's and field's old name for
/// the geomagnetic model).
struct PlaceOptions {
  std::string* location;
  std::string* date;
  std::string* geomag_model;
};
void add_place_options(CLI::App* cmd, const PlaceOptions& p, const std::string& location_help,
                       bool old_model_alias);

/// Leaves the options of the group "Old spellings" out of cmd's --help. (CLI11's hidden group,
/// "", would also drop the option's name from its error messages.)
void hide_old_spellings(CLI::App* cmd);

/// Registers the hidden alias `name` of `primary`: the same variable, validator `check` (when
/// given), excluded with `primary`.
template <typename T>
CLI::Option* add_hidden_alias(CLI::App* cmd, const std::string& name, T* variable,
                              CLI::Option* primary, const CLI::Validator* check = nullptr) {
  CLI::Option* alias = cmd->add_option(name, *variable, "Old spelling of " + primary->get_name());
  alias->group("Old spellings");
  hide_old_spellings(cmd);
  if (check) alias->check(*check);
  alias->excludes(primary);
  return alias;
}

/// The validator of --dip.
const CLI::Validator& dip_validator();

template <typename T>
CLI::Option* add_dip_option(CLI::App* cmd, T* dip_deg, const std::string& help,
                            const std::string& old_name) {
  CLI::Option* o = cmd->add_option("--dip", *dip_deg, help)->check(dip_validator());
  if (!old_name.empty()) add_hidden_alias(cmd, old_name, dip_deg, o, &dip_validator());
  return o;
}

template <typename T>
CLI::Option* add_field_strength_option(CLI::App* cmd, T* field_strength, const std::string& help,
                                       const std::string& old_name) {
  CLI::Option* o = cmd->add_option("-F,--field-strength", *field_strength, help);
  if (!old_name.empty()) add_hidden_alias(cmd, old_name, field_strength, o);
  return o;
}

}  // namespace magcal::cli
