#include "shared_options.hpp"

#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <memory>
#include <utility>

#include "fit_flags.hpp"
#include "geomag_options.hpp"

namespace magcal::cli {

namespace {

constexpr const char* kOldSpellings = "Old spellings";

class OldSpellingsHidden : public CLI::Formatter {
 public:
  std::string make_group(std::string group, bool is_positional,
                         std::vector<const CLI::Option*> opts) const override {
    if (group == kOldSpellings) return {};
    return CLI::Formatter::make_group(std::move(group), is_positional, std::move(opts));
  }
  // CLI11 ends every group but the last with a blank line; the hidden group is the last.
  std::string make_help(const CLI::App* app, std::string name,
                        CLI::AppFormatMode mode) const override {
    std::string out = CLI::Formatter::make_help(app, std::move(name), mode);
    while (out.size() >= 3 && out.compare(out.size() - 3, 3, "\n\n\n") == 0) out.pop_back();
    return out;
  }
  // The "Excludes:" list without the old spellings (it comes last).
  std::string make_option_opts(const CLI::Option* opt) const override {
    std::string out = CLI::Formatter::make_option_opts(opt);
    const std::string label = " " + get_label("Excludes") + ":";
    const auto at = out.find(label);
    if (at == std::string::npos) return out;
    out.erase(at);
    std::string names;
    for (const CLI::Option* other : opt->get_excludes())
      if (other->get_group() != kOldSpellings) names += " " + other->get_name();
    if (!names.empty()) out += label + names;
    return out;
  }
};

}  // namespace

void hide_old_spellings(CLI::App* cmd) {
  static const auto formatter = std::make_shared<OldSpellingsHidden>();
  cmd->formatter(formatter);
}

std::string to_string(const Interval& r) {
  return fmt::format("{}{}, {}{}", r.lo_open ? "(" : "[", r.lo, r.hi, r.hi_open ? ")" : "]");
}

std::string check_number(const std::string& text, const Interval& r, const std::string& what) {
  double v = 0;
  // from_chars takes no leading '+'; strtod (and CLI11) do.
  const std::size_t skip = !text.empty() && text[0] == '+' ? 1 : 0;
  const char* b = text.data() + skip;
  const char* e = b + text.size();
  const auto res = std::from_chars(b, e, v);
  const bool number =
      text.size() > skip && res.ec == std::errc() && res.ptr == e && std::isfinite(v);
  const bool inside =
      number && (r.lo_open ? v > r.lo : v >= r.lo) && (r.hi_open ? v < r.hi : v <= r.hi);
  if (inside) return {};
  return fmt::format("expected a number within {}{}, got '{}'", to_string(r),
                     what.empty() ? "" : " (" + what + ")", text);
}

CLI::Validator number_within(const Interval& range, const std::string& what) {
  return CLI::Validator(
      [range, what](std::string& text) { return check_number(text, range, what); },
      to_string(range));
}

CLI::Validator whole_number_within(std::uint64_t lo, std::uint64_t hi, const std::string& what) {
  return CLI::Validator(
      [lo, hi, what](std::string& text) -> std::string {
        std::uint64_t v = 0;
        const char* b = text.data();
        const char* e = b + text.size();
        const auto res = std::from_chars(b, e, v);
        const bool digits =
            !text.empty() && text.find_first_not_of("0123456789") == std::string::npos;
        if (digits && res.ec == std::errc() && res.ptr == e && v >= lo && v <= hi) return {};
        return fmt::format("expected a whole number within [{}, {}]{}, got '{}'", lo, hi,
                           what.empty() ? "" : " (" + what + ")", text);
      },
      fmt::format("[{}, {}]", lo, hi));
}

const std::vector<std::string>& unit_names() {
  static const std::vector<std::string> names = {"nT", "uT", "mT", "T", "gauss", "mG", "counts"};
  return names;
}

// --max-samples: 0 (keep all) or at least 100, one sample per direction cell.
namespace {
CLI::Validator max_samples_validator() {
  return CLI::Validator(
      [](std::string& text) -> std::string {
        const std::string digits =
            whole_number_within(0, SIZE_MAX, "")(text);  // "" when a whole number
        if (digits.empty() &&
            (text.find_first_not_of('0') == std::string::npos || std::stoull(text) >= 100))
          return {};
        return fmt::format(
            "expected 0 (keep all) or a whole number of at least 100 (one sample per direction "
            "cell), got '{}'",
            text);
      },
      "N");
}
}  // namespace

void add_max_samples_option(CLI::App* cmd, std::size_t* max_samples, const std::string& help) {
  cmd->add_option("--max-samples", *max_samples, help)->check(max_samples_validator());
}

void add_quiet_flag(CLI::App* cmd, bool* quiet) {
  cmd->add_flag("-q,--quiet", *quiet,
                "No notices on standard error (warnings and errors still print)");
}

void add_method_option(CLI::App* cmd, std::string* method, const std::string& help) {
  cmd->add_option("-m,--method", *method, help)
      ->check(CLI::IsMember(method_names()))
      ->capture_default_str();
}

void add_model_option(CLI::App* cmd, std::string* model) {
  cmd->add_option(
         "--model", *model,
         "Calibration model (ml): auto (smallest model the data support, by BIC; planar\n"
         "data fall back to offset-2d), offset (W = I), diagonal, full (symmetric 3x3),\n"
         "offset-2d (circle fit in the rotation plane, for a device that only turns level)")
      ->check(CLI::IsMember({"auto", "offset", "diagonal", "full", "offset-2d"}))
      ->capture_default_str();
}

void add_units_option(CLI::App* cmd, std::string* units, const std::string& help) {
  cmd->add_option("--units", *units, help)->check(CLI::IsMember(unit_names()));
}

void add_counts_per_gauss_option(CLI::App* cmd, std::optional<double>* counts_per_gauss,
                                 const std::string& help) {
  cmd->add_option("--counts-per-gauss", *counts_per_gauss, help)
      ->check(number_within({0, 1e9, true, false}, "raw counts per gauss"));
}

const CLI::Validator& dip_validator() {
  static const CLI::Validator v = number_within({-90, 90}, "degrees, positive down");
  return v;
}

void add_declination_option(CLI::App* cmd, std::optional<double>* declination_deg,
                            const std::string& help) {
  cmd->add_option("--declination", *declination_deg, help)
      ->check(number_within({-180, 180}, "degrees, east positive"));
}

void add_place_options(CLI::App* cmd, const PlaceOptions& p, const std::string& location_help,
                       bool old_model_alias) {
  const CLI::Validator location([](std::string& text) { return location_problem(text); },
                                "LAT,LON[,ALT_KM]");
  cmd->add_option("--location", *p.location, location_help)->check(location);
  const CLI::Validator date([](std::string& text) { return date_problem(text); }, "YYYY-MM-DD");
  cmd->add_option("--date", *p.date,
                  "YYYY-MM-DD (00:00 of that day), or a decimal year such as 2027.5")
      ->check(date);
  std::vector<std::string> names;
  for (const auto& [name, model] : geomag_models()) names.push_back(name);
  const CLI::Validator model = CLI::IsMember(names);
  CLI::Option* o = cmd->add_option("--geomag-model", *p.geomag_model,
                                   "Geomagnetic model: wmm2025, wmm2020 or igrf14")
                       ->check(model)
                       ->capture_default_str();
  if (old_model_alias) add_hidden_alias(cmd, "--model", p.geomag_model, o, &model);
}

}  // namespace magcal::cli
