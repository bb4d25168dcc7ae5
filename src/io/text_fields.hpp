// Internal to magcal::io's sample reader: text fields and numbers. Trimming, quotes, splitting a
// line into fields, the separator a line uses, parsing a field as a number, and the checks that
// recognise text the reader does not take (decimal commas, CR line ends, UTF-16).
//
// parse_double and the character tests are inline: the row parsers call them for every field.
#pragma once

#include <charconv>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

namespace magcal::io::detail {

inline bool is_space(char c) {
  return c == ' ' || c == '\t';
}

inline std::string_view trim(std::string_view s) {
  while (!s.empty() && (is_space(s.front()) || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (is_space(s.back()) || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

inline char lower(char c) {
  return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

inline bool is_digit(char c) {
  return static_cast<unsigned>(c - '0') < 10;
}

/// ASCII case-insensitive equality.
bool iequals(std::string_view a, std::string_view b);

/// A shortened, printable copy of some input text for messages.
std::string snippet(std::string_view s, std::size_t max = 40);

/// Index just past the closing quote of the quoted field starting at s[i] == '"' ("" escapes a
/// quote); s.size() when unterminated.
std::size_t skip_quoted(std::string_view s, std::size_t i);

/// Header text: trimmed, surrounding quotes removed, "" unescaped.
std::string unquote(std::string_view s);

/// Splits a line into trimmed fields (quotes kept). One trailing separator is tolerated.
void split_fields(std::string_view line, char sep, std::vector<std::string_view>& out);

/// "a, b, c" of the first `max_items` strings, with ", ... (N in all)" after them.
std::string join(const std::vector<std::string>& v, std::size_t max_items = 24);

bool all_digits(std::string_view s);

/// std::from_chars for double, with an exact shortcut for the common short decimals: when the
/// (at most 19) significant digits form an integer m <= 2^53 and the decimal exponent k has |k| <=
/// 22, both m and 10^|k| are exact doubles and one multiplication or division rounds correctly
/// (Clinger's fast path), so the result is bit-identical to std::from_chars. Everything else (long
/// mantissas, large exponents, "inf", "nan", malformed text) goes to std::from_chars.
inline std::from_chars_result parse_double(const char* first, const char* last, double& value) {
  static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                      1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                      1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const char* p = first;
  const bool negative = p < last && *p == '-';
  if (negative) ++p;
  std::uint64_t m = 0;
  int significant = 0, exponent = 0;
  bool any_digit = false;
  while (p < last && is_digit(*p)) {
    m = m * 10 + static_cast<unsigned>(*p - '0');
    significant += (m != 0);
    any_digit = true;
    ++p;
  }
  if (p < last && *p == '.') {
    ++p;
    while (p < last && is_digit(*p)) {
      m = m * 10 + static_cast<unsigned>(*p - '0');
      significant += (m != 0);
      --exponent;
      any_digit = true;
      ++p;
    }
  }
  if (any_digit && significant <= 19 && p < last && (*p == 'e' || *p == 'E')) {
    const char* q = p + 1;
    const bool eneg = q < last && *q == '-';
    if (q < last && (*q == '-' || *q == '+')) ++q;
    int ev = 0, edigits = 0;
    while (q < last && is_digit(*q) && edigits < 4) {
      ev = ev * 10 + (*q - '0');
      ++edigits;
      ++q;
    }
    if (edigits == 0 || (q < last && is_digit(*q))) {
      significant = 99;  // "1e", "1e+", a 5-digit exponent: leave it to std::from_chars
    } else {
      exponent += eneg ? -ev : ev;
      p = q;
    }
  }
  // significant <= 19 means m did not wrap around (m < 10^19 < 2^64).
  if (!any_digit || significant > 19 || m > (std::uint64_t{1} << 53) || exponent < -22 ||
      exponent > 22)
    return std::from_chars(first, last, value);
  double v = static_cast<double>(m);
  v = exponent < 0 ? v / kPow10[-exponent] : v * kPow10[exponent];
  value = negative ? -v : v;
  return {p, std::errc()};
}

enum class NumStatus { kOk, kEmpty, kBad, kNonFinite };

/// Parses one whole field (already split) as a number: plain decimal, scientific, leading '+',
/// optionally in double quotes. A decimal too small for a double reads as (signed) zero.
NumStatus parse_number(std::string_view f, double& v);

/// Whether a field is a number (NaN and infinities included).
bool is_numeric(std::string_view f);

/// The separator a line uses: the most frequent of ',', '\t', ';' outside quotes (ties in that
/// order), or ' ' (runs of whitespace) when it has none of them.
char detect_separator(std::string_view line);

/// A line of three or more numbers separated by ';', tabs or spaces, at least one of them with a
/// decimal comma: "1,5;2,25;3" (a spreadsheet saved in a locale that writes 1,5 for 1.5).
bool decimal_comma_line(std::string_view line);

/// Whether a line holds carriage returns with a row of 3 or more numbers between them: a file
/// whose lines end with CR alone. (A CR in a preamble line, like a terminal's progress output,
/// is left alone.)
bool rows_behind_cr(std::string_view line);

/// Whether the bytes look like UTF-16 text without a byte order mark: ASCII characters each
/// followed (little endian) or preceded (big endian) by a NUL byte.
bool looks_like_utf16(std::string_view s);

}  // namespace magcal::io::detail
