// Internal to magcal::io's sample reader: the column plan of a data row and the parser that reads
// a row by it. Header-only templates, one per separator: SampleReader::next() and read_all()'s
// threads both parse with them, and the hot loop must inline (no calls, no allocation per row).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <string_view>
#include <system_error>
#include <vector>

#include "text_fields.hpp"

namespace magcal::io::detail {

/// Which fields of a data row are read, and where their values go.
struct RowPlan {
  /// roles[c] bits 0-5: the column is slot k (magnetometer x, y, z, accelerometer x, y, z);
  /// bit 6: an extra column. Columns past the end have no role.
  static constexpr unsigned char kSlotBits = 0x3f;
  static constexpr unsigned char kExtraBit = 0x40;
  std::vector<unsigned char> roles;
  std::vector<std::uint32_t> extra_slot;  ///< per column with kExtraBit: its extra value's index
  std::size_t needed = 0;                 ///< distinct triad columns (a row without them is bad)
  std::size_t extra_values = 0;           ///< distinct extra columns
  std::size_t columns_to_read = 0;        ///< distinct columns of either kind
  std::size_t max_col = 0;                ///< the largest triad column
  /// Per ReaderOptions::extra_columns entry: its extra value's index, -1 when it is absent.
  std::vector<int> request_slot;

  bool has_extras() const { return extra_values != 0; }
};

/// Why parse_row refused a line.
struct RowFailure {
  bool too_few = false;   ///< the row ended before its last triad column
  std::size_t count = 0;  ///< too_few: the fields found; else the 0-based column of the bad field
  NumStatus status = NumStatus::kOk;  ///< the bad field's status (not too_few)
};

template <char Sep>
inline bool is_sep(char c) {
  return Sep == ' ' ? (c == ' ' || c == '\t') : c == Sep;
}
template <char Sep>
inline bool is_pad(char c) {
  return Sep != ' ' && (c == ' ' || c == '\t') && c != Sep;
}

/// The end of the field that starts at p: past its padding, a quoted part and everything up to
/// the next separator (or the end of the line).
template <char Sep>
inline const char* field_end(const char* p, const char* e) {
  while (p < e && is_pad<Sep>(*p)) ++p;
  if (p < e && *p == '"') p += skip_quoted(std::string_view(p, static_cast<std::size_t>(e - p)), 0);
  while (p < e && !is_sep<Sep>(*p)) ++p;
  return p;
}

/// Reads the field at p as a number: padding, an optional '"', an optional '+', the number, the
/// closing '"', padding, then a separator or the end of the line. On kOk, *next is there. A value
/// out of range is kNonFinite here; exact_number() decides whether it underflows to a number.
template <char Sep>
inline NumStatus strict_number(const char* p, const char* e, const char** next, double& v) {
  const char* q = p;
  while (q < e && is_pad<Sep>(*q)) ++q;
  const bool quoted = q < e && *q == '"';
  if (quoted) ++q;
  if (q < e && *q == '+') {
    ++q;
    if (q < e && (*q == '-' || *q == '+')) return NumStatus::kBad;
  }
  const auto [ptr, ec] = parse_double(q, e, v);
  if (ec == std::errc::result_out_of_range) return NumStatus::kNonFinite;
  if (ec != std::errc()) return NumStatus::kBad;
  q = ptr;
  if (quoted) {
    if (q == e || *q != '"') return NumStatus::kBad;
    ++q;
  }
  while (q < e && is_pad<Sep>(*q)) ++q;
  if (q < e && !is_sep<Sep>(*q)) return NumStatus::kBad;
  if (!std::isfinite(v)) return NumStatus::kNonFinite;
  *next = q;
  return NumStatus::kOk;
}

/// The exact rule for a field strict_number() found not finite: a decimal too small for a double
/// is zero, not an error. Returns true (with v and *next) when the field is a number after all.
template <char Sep>
inline bool exact_number(const char* p, const char* e, const char** next, double& v) {
  const char* end = field_end<Sep>(p, e);
  if (parse_number(std::string_view(p, static_cast<std::size_t>(end - p)), v) != NumStatus::kOk)
    return false;
  *next = end;
  return true;
}

/// An extra column's value: the field's number, NaN when it is not a finite number.
inline double lenient_number(const char* p, const char* end) {
  double v = 0;
  if (parse_number(std::string_view(p, static_cast<std::size_t>(end - p)), v) == NumStatus::kOk)
    return v;
  return std::numeric_limits<double>::quiet_NaN();
}

/// Parses the planned fields of one data line: triad values into vals (by slot), extra values
/// into extra[0 .. plan.extra_values) when Extras (NaN for fields the row lacks). Returns false,
/// with why, on a bad row. Writes nothing else: read_all's threads call it concurrently.
template <char Sep, bool Extras>
inline bool parse_row(const RowPlan& plan, std::string_view line, std::array<double, 6>& vals,
                      double* extra, RowFailure& failure) {
  const char* p = line.data();
  const char* const e = p + line.size();
  std::size_t remaining = Extras ? plan.columns_to_read : plan.needed;
  std::size_t triads_left = plan.needed;  // with Extras: the row may end once these are read
  if constexpr (Extras)
    std::fill(extra, extra + plan.extra_values, std::numeric_limits<double>::quiet_NaN());
  const auto end_of_line = [&](std::size_t fields) {
    if (Extras && triads_left == 0) return true;  // only extra columns missing: NaN
    failure.too_few = true;
    failure.count = fields;
    return false;
  };
  if constexpr (Sep == ' ') {
    while (p < e && is_sep<Sep>(*p)) ++p;
  }
  for (std::size_t col = 0;; ++col) {
    // p is at the start of field `col`; at the end of the line after a trailing separator, or
    // when no more whitespace-separated fields follow, the row ends here.
    if (p == e && (Sep == ' ' || col > 0)) return end_of_line(col);
    const unsigned char r = col < plan.roles.size() ? plan.roles[col] : 0;
    if (r & RowPlan::kSlotBits) {
      double v = 0;
      const char* q = p;
      const NumStatus st = strict_number<Sep>(p, e, &q, v);
      if (st != NumStatus::kOk &&
          !(st == NumStatus::kNonFinite && exact_number<Sep>(p, e, &q, v))) {
        failure.too_few = false;
        failure.count = col;
        failure.status = st;
        return false;
      }
      for (unsigned k = 0; k < 6; ++k)
        if (r & (1u << k)) vals[k] = v;
      if constexpr (Extras) {
        if (r & RowPlan::kExtraBit) extra[plan.extra_slot[col]] = v;
        --triads_left;
      }
      if (--remaining == 0) return true;
      p = q;
    } else {
      const char* end = field_end<Sep>(p, e);
      if constexpr (Extras) {
        if (r & RowPlan::kExtraBit) {
          extra[plan.extra_slot[col]] = lenient_number(p, end);
          if (--remaining == 0) return true;
        }
      }
      p = end;
    }
    // p is at a separator or the end of the line.
    if (p == e) return end_of_line(col + 1);
    if constexpr (Sep == ' ') {
      while (p < e && is_sep<Sep>(*p)) ++p;
    } else {
      ++p;
    }
  }
}

/// Calls f.template operator()<Sep, Extras>() for the file's separator and whether the plan has
/// extra columns: one instantiation of the row parser per case.
template <typename F>
inline decltype(auto) with_row_parser(char sep, bool extras, F&& f) {
  switch (sep) {
    case ',':
      return extras ? f.template operator()<',', true>() : f.template operator()<',', false>();
    case ';':
      return extras ? f.template operator()<';', true>() : f.template operator()<';', false>();
    case '\t':
      return extras ? f.template operator()<'\t', true>() : f.template operator()<'\t', false>();
    default:
      return extras ? f.template operator()<' ', true>() : f.template operator()<' ', false>();
  }
}

}  // namespace magcal::io::detail
