// Text fields and numbers for the sample reader (text_fields.hpp).
// The format rules implemented here are documented in docs/formats.md; keep the two in step.
#include "text_fields.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace magcal::io::detail {

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

std::string snippet(std::string_view s, std::size_t max) {
  std::string out;
  for (char c : s.substr(0, max)) {
    const auto u = static_cast<unsigned char>(c);
    out += (u < 0x20 || u == 0x7f) ? '?' : c;
  }
  if (s.size() > max) out += "...";
  return out;
}

std::size_t skip_quoted(std::string_view s, std::size_t i) {
  for (std::size_t k = i + 1; k < s.size(); ++k) {
    if (s[k] == '"') {
      if (k + 1 < s.size() && s[k + 1] == '"') {
        ++k;
      } else {
        return k + 1;
      }
    }
  }
  return s.size();
}

std::string unquote(std::string_view s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') {
    s = s.substr(1, s.size() - 2);
    std::string out;
    for (std::size_t i = 0; i < s.size(); ++i) {
      out += s[i];
      if (s[i] == '"' && i + 1 < s.size() && s[i + 1] == '"') ++i;
    }
    return out;
  }
  return std::string(s);
}

void split_fields(std::string_view line, char sep, std::vector<std::string_view>& out) {
  out.clear();
  const std::size_t n = line.size();
  std::size_t i = 0;
  if (sep == ' ') {
    for (;;) {
      while (i < n && is_space(line[i])) ++i;
      if (i >= n) return;
      const std::size_t b = i;
      if (line[i] == '"') i = skip_quoted(line, i);
      while (i < n && !is_space(line[i])) ++i;
      out.push_back(line.substr(b, i - b));
    }
  }
  for (;;) {
    const std::size_t b = i;
    std::size_t j = i;
    while (j < n && line[j] != sep && is_space(line[j])) ++j;
    i = (j < n && line[j] == '"') ? skip_quoted(line, j) : j;
    while (i < n && line[i] != sep) ++i;
    out.push_back(trim(line.substr(b, i - b)));
    if (i >= n) return;
    ++i;
    if (i == n) return;  // trailing separator
  }
}

std::string join(const std::vector<std::string>& v, std::size_t max_items) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < max_items; ++i) {
    if (i) s += ", ";
    s += v[i];
  }
  if (v.size() > max_items) s += fmt::format(", ... ({} in all)", v.size());
  return s;
}

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), is_digit);
}

namespace {

/// For a decimal std::from_chars found out of range: whether it is too small (underflow, read as
/// zero) rather than too large. Its decimal magnitude decides: out of range means below about
/// 1e-324 or above about 1e308.
bool underflows(const char* p, const char* last) {
  if (p < last && (*p == '-' || *p == '+')) ++p;
  long magnitude = 0;  // power of ten of the leading significant digit
  bool nonzero = false;
  long int_digits = 0, frac_zeros = 0;
  for (; p < last && is_digit(*p); ++p)
    if (nonzero || *p != '0') {
      nonzero = true;
      ++int_digits;
    }
  if (p < last && *p == '.') {
    for (++p; p < last && is_digit(*p); ++p) {
      if (int_digits == 0 && !nonzero) {
        if (*p == '0') {
          ++frac_zeros;
        } else {
          nonzero = true;
        }
      }
    }
  }
  magnitude = int_digits > 0 ? int_digits - 1 : -(frac_zeros + 1);
  if (p < last && (*p == 'e' || *p == 'E')) {
    ++p;
    const bool neg = p < last && *p == '-';
    if (p < last && (*p == '-' || *p == '+')) ++p;
    long ev = 0;
    for (; p < last && is_digit(*p); ++p)
      if (ev < 100000000) ev = ev * 10 + (*p - '0');
    magnitude += neg ? -ev : ev;
  }
  return magnitude < 0;
}

/// "1.5  -2": two or more numbers separated by spaces.
bool spaced_numbers(std::string_view f) {
  std::size_t count = 0, b = 0;
  for (;;) {
    while (b < f.size() && f[b] == ' ') ++b;
    if (b >= f.size()) break;
    std::size_t e = b;
    while (e < f.size() && f[e] != ' ') ++e;
    if (!is_numeric(f.substr(b, e - b))) return false;
    ++count;
    b = e;
  }
  return count >= 2;
}

/// "1,5", "-0,25", "+12,0": a number written with a decimal comma (and no point).
bool decimal_comma_number(std::string_view f) {
  f = trim(f);
  if (!f.empty() && (f.front() == '+' || f.front() == '-')) f.remove_prefix(1);
  const std::size_t comma = f.find(',');
  if (comma == std::string_view::npos || comma == 0 || comma + 1 == f.size()) return false;
  return all_digits(f.substr(0, comma)) && all_digits(f.substr(comma + 1));
}

}  // namespace

NumStatus parse_number(std::string_view f, double& v) {
  f = trim(f);
  if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = trim(f.substr(1, f.size() - 2));
  if (f.empty()) return NumStatus::kEmpty;
  const char* b = f.data();
  const char* e = b + f.size();
  if (*b == '+') {
    ++b;
    if (b == e || *b == '+' || *b == '-') return NumStatus::kBad;
  }
  const auto [ptr, ec] = parse_double(b, e, v);
  if (ec == std::errc::result_out_of_range) {
    if (ptr != e) return NumStatus::kBad;
    if (!underflows(b, e)) return NumStatus::kNonFinite;
    v = *b == '-' ? -0.0 : 0.0;
    return NumStatus::kOk;
  }
  if (ec != std::errc() || ptr != e) return NumStatus::kBad;
  return std::isfinite(v) ? NumStatus::kOk : NumStatus::kNonFinite;
}

bool is_numeric(std::string_view f) {
  double v;
  const NumStatus s = parse_number(f, v);
  return s == NumStatus::kOk || s == NumStatus::kNonFinite;
}

char detect_separator(std::string_view line) {
  std::size_t comma = 0, tab = 0, semi = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (c == '"') {
      i = skip_quoted(line, i) - 1;
    } else if (c == ',') {
      ++comma;
    } else if (c == '\t') {
      ++tab;
    } else if (c == ';') {
      ++semi;
    }
  }
  if (comma == 0 && tab == 0 && semi == 0) return ' ';
  if (comma >= tab && comma >= semi && comma > 0) return ',';
  if (semi > tab) return ';';
  if (comma == 0 && semi == 0) {
    // Only tabs: TSV, unless a tab-separated field holds several space-separated numbers
    // (columns aligned with a mix of spaces and tabs): that is whitespace-separated.
    std::size_t b = 0;
    for (;;) {
      const std::size_t e = std::min(line.find('\t', b), line.size());
      if (spaced_numbers(trim(line.substr(b, e - b)))) return ' ';
      if (e == line.size()) break;
      b = e + 1;
    }
  }
  return '\t';
}

bool decimal_comma_line(std::string_view line) {
  if (line.find(',') == std::string_view::npos) return false;
  const char sep = line.find(';') != std::string_view::npos    ? ';'
                   : line.find('\t') != std::string_view::npos ? '\t'
                                                               : ' ';
  std::vector<std::string_view> fields;
  split_fields(line, sep, fields);
  std::size_t commas = 0;
  for (auto f : fields) {
    if (decimal_comma_number(f)) {
      ++commas;
    } else if (f.find(',') != std::string_view::npos || !is_numeric(f)) {
      return false;
    }
  }
  return fields.size() >= 3 && commas > 0;
}

bool rows_behind_cr(std::string_view line) {
  if (line.find('\r') == std::string_view::npos) return false;
  std::vector<std::string_view> fields;
  std::size_t b = 0;
  for (;;) {
    const std::size_t e = std::min(line.find('\r', b), line.size());
    const std::string_view piece = line.substr(b, e - b);
    split_fields(piece, detect_separator(piece), fields);
    if (std::count_if(fields.begin(), fields.end(), is_numeric) >= 3) return true;
    if (e == line.size()) return false;
    b = e + 1;
  }
}

bool looks_like_utf16(std::string_view s) {
  s = s.substr(0, 64);
  std::size_t nul[2] = {0, 0}, other[2] = {0, 0};
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] == '\0') {
      ++nul[i % 2];
    } else {
      ++other[i % 2];
    }
  }
  // A line split at '\n' may start with the NUL of the previous "\n\0" (little endian).
  const bool le = nul[1] >= 2 && other[1] == 0 && nul[0] <= 1;
  const bool be = nul[0] >= 2 && other[0] == 0 && nul[1] <= 1;
  return le || be;
}

}  // namespace magcal::io::detail
