// magcal/io/input_error.hpp - the one error type the desktop-tier readers throw for bad input.
//
// what() is the complete user-facing message, in the compiler-style form
//
//     FILE:LINE:COL: message
//
// with ":COL" left out when the column is 0 (not applicable) and ":LINE" left out when the line is
// 0 (the message is about the whole file). The message says what was found, what was expected and
// what the user can do about it, in the library's terms: it names no command-line flag. kind()
// says which sort of problem it is, so that a front end can add its own hint (the flag to pass).
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>

namespace magcal::io {

/// What an InputError is about (docs/formats.md, "Error messages").
enum class InputErrorKind {
  kOther,               ///< not classified (the constructor without a kind: e.g. a caller's check)
  kCannotOpen,          ///< the file cannot be opened
  kReadFailed,          ///< reading failed part way (an I/O error)
  kNotText,             ///< binary data, UTF-16 text, line ends of CR alone, a line over 64 MiB
  kDecimalComma,        ///< numbers written with a decimal comma (1,5), and no data rows besides
  kNoData,              ///< no data rows: an empty file, only comments, no line of 3 numbers
  kColumnsUnknown,      ///< the magnetometer columns are not found: the header names none, or a
                        ///< file without a header does not have exactly 3 columns
  kAmbiguousColumn,     ///< a magnetometer column chosen by name whose name the header has twice
  kBadColumns,          ///< ReaderOptions::columns does not fit the file (an unknown name, a number
                        ///< out of range, names in a file without a header)
  kBadAccelColumns,     ///< the same for ReaderOptions::accel_columns
  kMissingExtraColumn,  ///< a required ReaderOptions::extra_columns entry is not in the file
  kBadRow,              ///< a data row: too few fields, or a field that is not a finite number
  kBadLog,              ///< a binary log (ULog, DataFlash) that is malformed at a byte offset
  kAmbiguousSeries,     ///< a log holds several magnetometer series (topics or instances) and
                        ///< none was chosen, or the one chosen is not in the log (LogSelection)
  kUnsupportedFormat,   ///< a format detected by content that this build cannot read
};

/// "cannot_open", "bad_row", ... (the enumerator's name in snake case, without the k).
inline const char* to_string(InputErrorKind kind) noexcept {
  switch (kind) {
    case InputErrorKind::kOther:
      return "other";
    case InputErrorKind::kCannotOpen:
      return "cannot_open";
    case InputErrorKind::kReadFailed:
      return "read_failed";
    case InputErrorKind::kNotText:
      return "not_text";
    case InputErrorKind::kDecimalComma:
      return "decimal_comma";
    case InputErrorKind::kNoData:
      return "no_data";
    case InputErrorKind::kColumnsUnknown:
      return "columns_unknown";
    case InputErrorKind::kAmbiguousColumn:
      return "ambiguous_column";
    case InputErrorKind::kBadColumns:
      return "bad_columns";
    case InputErrorKind::kBadAccelColumns:
      return "bad_accel_columns";
    case InputErrorKind::kMissingExtraColumn:
      return "missing_extra_column";
    case InputErrorKind::kBadRow:
      return "bad_row";
    case InputErrorKind::kBadLog:
      return "bad_log";
    case InputErrorKind::kAmbiguousSeries:
      return "ambiguous_series";
    case InputErrorKind::kUnsupportedFormat:
      return "unsupported_format";
  }
  return "other";
}

class InputError : public std::runtime_error {
 public:
  /// `line` is 1-based (0 = the whole file); `column` is the 1-based field index (0 = n/a).
  InputError(InputErrorKind kind, std::string file, std::size_t line, std::size_t column,
             std::string message)
      : std::runtime_error(format(file, line, column, message)),
        kind_(kind),
        file_(std::move(file)),
        line_(line),
        column_(column),
        message_(std::move(message)) {}
  /// The same with kind() InputErrorKind::kOther.
  InputError(std::string file, std::size_t line, std::size_t column, std::string message)
      : InputError(InputErrorKind::kOther, std::move(file), line, column, std::move(message)) {}

  /// Which sort of problem this is.
  InputErrorKind kind() const noexcept { return kind_; }
  /// Display name of the input ("<stdin>" for standard input).
  const std::string& file() const noexcept { return file_; }
  /// 1-based line number, 0 when the error concerns the whole file.
  std::size_t line() const noexcept { return line_; }
  /// 1-based field index, 0 when not applicable.
  std::size_t column() const noexcept { return column_; }
  /// The message without the "FILE:LINE:COL: " location prefix.
  const std::string& message() const noexcept { return message_; }
  /// kColumnsUnknown, kAmbiguousColumn: magnetometer columns the reader found likely, as 1-based
  /// numbers "7,8,9" (e.g. the last three of a MotionCal "Raw:" line); "" when it found none.
  const std::string& likely_columns() const noexcept { return likely_columns_; }
  void set_likely_columns(std::string columns) { likely_columns_ = std::move(columns); }

  /// The what() text for these parts.
  static std::string format(const std::string& file, std::size_t line, std::size_t column,
                            const std::string& message) {
    std::string s = file;
    if (line != 0) {
      s += ':';
      s += std::to_string(line);
      if (column != 0) {
        s += ':';
        s += std::to_string(column);
      }
    }
    if (!s.empty()) s += ": ";
    s += message;
    return s;
  }

 private:
  InputErrorKind kind_;
  std::string file_;
  std::size_t line_;
  std::size_t column_;
  std::string message_;
  std::string likely_columns_;
};

}  // namespace magcal::io
