#include "input_hints.hpp"

#include <fmt/format.h>

#include <stdexcept>

#include "advice.hpp"
#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

std::string_view flag_hint(io::InputErrorKind kind) {
  using K = io::InputErrorKind;
  switch (kind) {
    case K::kBadRow:
      return " (pass `--skip-bad-rows`)";
    case K::kColumnsUnknown:
      return " (pass them with --columns A,B,C)";
    case K::kAmbiguousColumn:
      return " (pass them with --columns A,B,C)";
    case K::kBadColumns:
      return " (in --columns)";
    case K::kBadAccelColumns:
      return " (in --accel-columns)";
    case K::kAmbiguousSeries:
      return "\n  choose one with `--topic NAME --instance N`";
    case K::kBadLog:
    case K::kUnsupportedFormat:
    case K::kOther:
    case K::kCannotOpen:
    case K::kReadFailed:
    case K::kNotText:
    case K::kDecimalComma:
    case K::kNoData:
    case K::kMissingExtraColumn:
      break;
  }
  return {};
}

std::string input_error_message(const io::InputError& e) {
  std::string s = e.what();
  if (!e.likely_columns().empty())
    s += fmt::format(" (pass {})", suggestion(fmt::format("{} {}", option_name(Opt::kColumns),
                                                          e.likely_columns())));
  else
    s += flag_hint(e.kind());
  return s;
}

io::AxisRemap parse_axes(std::string_view source, std::string_view spec) {
  try {
    return io::AxisRemap::parse(spec);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: {}", source, e.what()));
  }
}

void check_column_list(std::string_view flag, std::string_view spec) {
  if (spec.empty()) return;
  try {
    (void)io::parse_column_list(spec);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(fmt::format("{}: {}", flag, e.what()));
  }
}

}  // namespace magcal::cli
