// magcal/io/input_error.hpp - the one error type the desktop-tier readers throw for bad input.
//
// what() is the complete user-facing message, in the compiler-style form
//
//     FILE:LINE:COL: message
//
// with ":COL" left out when the column is 0 (not applicable) and ":LINE" left out when the line is
// 0 (the message is about the whole file). The message says what was found, what was expected and
// what the user can do about it.
#pragma once

#include <cstddef>
#include <stdexcept>
#include <string>
#include <utility>

namespace magcal::io {

class InputError : public std::runtime_error {
 public:
  /// `line` is 1-based (0 = the whole file); `column` is the 1-based field index (0 = n/a).
  InputError(std::string file, std::size_t line, std::size_t column, std::string message)
      : std::runtime_error(format(file, line, column, message)),
        file_(std::move(file)),
        line_(line),
        column_(column),
        message_(std::move(message)) {}

  /// Display name of the input ("<stdin>" for standard input).
  const std::string& file() const noexcept { return file_; }
  /// 1-based line number, 0 when the error concerns the whole file.
  std::size_t line() const noexcept { return line_; }
  /// 1-based field index, 0 when not applicable.
  std::size_t column() const noexcept { return column_; }
  /// The message without the "FILE:LINE:COL: " location prefix.
  const std::string& message() const noexcept { return message_; }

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
  std::string file_;
  std::size_t line_;
  std::size_t column_;
  std::string message_;
};

}  // namespace magcal::io
