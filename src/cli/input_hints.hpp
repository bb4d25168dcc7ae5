// The command line's words for the reader's errors: the io tier's messages name no flag, so the
// commands add the flag that fixes an InputError (by its kind), and put the flag's name in front
// of a malformed option value's message.
#pragma once

#include <array>
#include <string>
#include <string_view>

#include "magcal/io/axis_remap.hpp"
#include "magcal/io/input_error.hpp"

namespace magcal::cli {

/// The flag hint appended to an InputError of this kind, e.g. " (pass --skip-bad-rows)"; "" when
/// no flag helps (the file cannot be opened, is not text, has no data rows, ...).
std::string_view flag_hint(io::InputErrorKind kind);

/// What a command prints for an InputError: what() followed by flag_hint(kind()).
std::string input_error_message(const io::InputError& e);

/// io::AxisRemap::parse, with a std::invalid_argument's message prefixed by `source` (the flag,
/// e.g. "--axes", or where the value came from) and ": ".
io::AxisRemap parse_axes(std::string_view source, std::string_view spec);

/// Checks a column list given with `flag` (--columns, --accel-columns) before the reader sees it:
/// throws std::invalid_argument ("--columns: expected three comma-separated ...") when malformed;
/// "" is fine (not given).
void check_column_list(std::string_view flag, std::string_view spec);

}  // namespace magcal::cli
