// Streaming sample reader: chunked fread, in-place line splitting, std::from_chars numbers
// (with an exact fast path for short decimals).
// The format rules implemented here are documented in docs/formats.md; keep the two in step.
#include "magcal/io/sample_reader.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <system_error>
#include <thread>
#include <utility>

#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

namespace magcal::io {
namespace {

constexpr std::size_t kMaxLineBytes = std::size_t{64} << 20;  // a longer "line" is not text
constexpr std::string_view kSkipHint =
    "fix or delete the row, or pass --skip-bad-rows to skip such rows";

bool is_space(char c) {
  return c == ' ' || c == '\t';
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (is_space(s.front()) || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (is_space(s.back()) || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

char lower(char c) {
  return (c >= 'A' && c <= 'Z') ? static_cast<char>(c - 'A' + 'a') : c;
}

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (lower(a[i]) != lower(b[i])) return false;
  return true;
}

/// A shortened, printable copy of some input text for messages.
std::string snippet(std::string_view s, std::size_t max = 40) {
  std::string out;
  for (char c : s.substr(0, max)) {
    const auto u = static_cast<unsigned char>(c);
    out += (u < 0x20 || u == 0x7f) ? '?' : c;
  }
  if (s.size() > max) out += "...";
  return out;
}

/// Index just past the closing quote of the quoted field starting at s[i] == '"' ("" escapes a
/// quote); s.size() when unterminated.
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

/// Header text: trimmed, surrounding quotes removed, "" unescaped.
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

/// Splits a line into trimmed fields (quotes kept). One trailing separator is tolerated.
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

/// std::from_chars for double, with an exact shortcut for the common short decimals: when the
/// (at most 19) significant digits form an integer m <= 2^53 and the decimal exponent k has |k| <=
/// 22, both m and 10^|k| are exact doubles and one multiplication or division rounds correctly
/// (Clinger's fast path), so the result is bit-identical to std::from_chars. Everything else (long
/// mantissas, large exponents, "inf", "nan", malformed text) goes to std::from_chars.
std::from_chars_result parse_double(const char* first, const char* last, double& value) {
  static constexpr double kPow10[] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                      1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                      1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
  const char* p = first;
  const bool negative = p < last && *p == '-';
  if (negative) ++p;
  std::uint64_t m = 0;
  int significant = 0, exponent = 0;
  bool any_digit = false;
  while (p < last && static_cast<unsigned>(*p - '0') < 10) {
    m = m * 10 + static_cast<unsigned>(*p - '0');
    significant += (m != 0);
    any_digit = true;
    ++p;
  }
  if (p < last && *p == '.') {
    ++p;
    while (p < last && static_cast<unsigned>(*p - '0') < 10) {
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
    while (q < last && static_cast<unsigned>(*q - '0') < 10 && edigits < 4) {
      ev = ev * 10 + (*q - '0');
      ++edigits;
      ++q;
    }
    if (edigits == 0 || (q < last && static_cast<unsigned>(*q - '0') < 10)) {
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

/// For a decimal std::from_chars found out of range: whether it is too small (underflow, read as
/// zero) rather than too large. Its decimal magnitude decides: out of range means below about
/// 1e-324 or above about 1e308.
bool underflows(const char* p, const char* last) {
  if (p < last && (*p == '-' || *p == '+')) ++p;
  long magnitude = 0;  // power of ten of the leading significant digit
  bool nonzero = false;
  long int_digits = 0, frac_zeros = 0;
  for (; p < last && static_cast<unsigned>(*p - '0') < 10; ++p)
    if (nonzero || *p != '0') {
      nonzero = true;
      ++int_digits;
    }
  if (p < last && *p == '.') {
    for (++p; p < last && static_cast<unsigned>(*p - '0') < 10; ++p) {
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
    for (; p < last && static_cast<unsigned>(*p - '0') < 10; ++p)
      if (ev < 100000000) ev = ev * 10 + (*p - '0');
    magnitude += neg ? -ev : ev;
  }
  return magnitude < 0;
}

enum class NumStatus { kOk, kEmpty, kBad, kNonFinite };

/// Parses one whole field (already split) as a number: plain decimal, scientific, leading '+',
/// optionally in double quotes.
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

/// The separator a line uses: the most frequent of ',', '\t', ';' outside quotes (ties in that
/// order), or ' ' (runs of whitespace) when it has none of them.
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

// ---------------------------------------------------------------------------------------------
// Header names

enum class Sensor { kOther, kBare, kMag, kAccel, kGyro };

/// Sensor named by a token. Single letters (m, a, g, w) count only in the first token or as the
/// prefix of a compact name like "mx".
Sensor sensor_word(std::string_view t, bool allow_letter) {
  static constexpr std::string_view kMag[] = {"mag",     "magn",         "magnet", "magnetic",
                                              "magneto", "magnetometer", "compass"};
  static constexpr std::string_view kAcc[] = {"acc", "accl", "accel", "accelerometer",
                                              "acceleration"};
  static constexpr std::string_view kGyr[] = {"gyr", "gyro", "gyroscope", "angular", "omega"};
  if (t.size() == 1) {
    if (!allow_letter) return Sensor::kOther;
    if (t[0] == 'm') return Sensor::kMag;
    if (t[0] == 'a') return Sensor::kAccel;
    if (t[0] == 'g' || t[0] == 'w') return Sensor::kGyro;
    return Sensor::kOther;
  }
  for (auto w : kMag)
    if (t == w) return Sensor::kMag;
  for (auto w : kAcc)
    if (t == w) return Sensor::kAccel;
  for (auto w : kGyr)
    if (t == w) return Sensor::kGyro;
  return Sensor::kOther;
}

/// Unit words that may follow a bare axis name ("x_uT").
bool is_bare_unit(std::string_view t) {
  static constexpr std::string_view kUnits[] = {"u",  "t",      "ut",     "nt",  "gauss", "ga",
                                                "mg", "mgauss", "counts", "raw", "lsb"};
  for (auto w : kUnits)
    if (t == w) return true;
  return false;
}

struct HeaderClass {
  Sensor sensor = Sensor::kOther;
  int axis = -1;       // 0, 1, 2 = x, y, z
  std::string family;  // what the three axes of one triad share
};

/// Classifies one header name: lower-cased, quotes removed, a trailing "(unit)" / "[unit]"
/// removed ("[0]".."[2]" is an axis index), tokens split at '_', ' ', '-', '.', other
/// punctuation and lower-to-upper case changes ("magX").
HeaderClass classify_header(std::string_view raw) {
  std::string_view s = trim(raw);
  if (s.size() >= 2 && s.front() == '"' && s.back() == '"') s = trim(s.substr(1, s.size() - 2));
  int index_axis = -1;
  while (!s.empty() && (s.back() == ')' || s.back() == ']')) {
    const char open = s.back() == ')' ? '(' : '[';
    const std::size_t pos = s.rfind(open);
    if (pos == std::string_view::npos) break;
    const std::string_view inner = trim(s.substr(pos + 1, s.size() - pos - 2));
    if (open == '[' && index_axis < 0 && inner.size() == 1 && inner[0] >= '0' && inner[0] <= '2')
      index_axis = inner[0] - '0';
    s = trim(s.substr(0, pos));
  }
  std::vector<std::string> tokens;
  std::string cur;
  char prev = 0;
  for (char c : s) {
    const bool alnum = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9');
    const bool camel = (prev >= 'a' && prev <= 'z') && (c >= 'A' && c <= 'Z');
    if (!alnum || camel) {
      if (!cur.empty()) tokens.push_back(std::move(cur));
      cur.clear();
    }
    if (alnum) cur += lower(c);
    prev = c;
  }
  if (!cur.empty()) tokens.push_back(std::move(cur));

  HeaderClass hc;
  int axis = index_axis;
  int axis_token = -1;
  std::string compact_prefix;
  if (axis < 0) {
    for (std::size_t i = 0; i < tokens.size() && axis < 0; ++i) {
      const std::string& t = tokens[i];
      const char last = t.back();
      if (last < 'x' || last > 'z') continue;
      if (t.size() == 1) {
        axis = last - 'x';
        axis_token = static_cast<int>(i);
      } else {
        const std::string_view prefix(t.data(), t.size() - 1);
        const Sensor ps = sensor_word(prefix, true);
        if (ps == Sensor::kMag || ps == Sensor::kAccel || ps == Sensor::kGyro) {
          axis = last - 'x';
          axis_token = static_cast<int>(i);
          compact_prefix = std::string(prefix);
        }
      }
    }
  }
  if (axis < 0) return hc;  // no axis: not part of a triad
  hc.axis = axis;

  Sensor sensor = Sensor::kOther;
  bool bare = true;
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    std::string_view t = tokens[i];
    if (static_cast<int>(i) == axis_token) {
      if (compact_prefix.empty()) continue;
      t = compact_prefix;
    }
    if (!hc.family.empty()) hc.family += ' ';
    hc.family += t;
    if (!is_bare_unit(t)) bare = false;
    if (sensor == Sensor::kOther) {
      const bool letter_ok = (i == 0) || static_cast<int>(i) == axis_token;
      sensor = sensor_word(t, letter_ok);
    }
  }
  hc.sensor = sensor != Sensor::kOther ? sensor : (bare ? Sensor::kBare : Sensor::kOther);
  return hc;
}

struct Triad {
  Sensor sensor;
  std::string family;
  std::array<int, 3> col{-1, -1, -1};
  bool complete() const { return col[0] >= 0 && col[1] >= 0 && col[2] >= 0; }
};

std::vector<Triad> find_triads(const std::vector<std::string>& header) {
  std::vector<Triad> triads;
  for (std::size_t c = 0; c < header.size(); ++c) {
    HeaderClass hc = classify_header(header[c]);
    if (hc.axis < 0 || hc.sensor == Sensor::kOther || hc.sensor == Sensor::kGyro) continue;
    auto it = std::find_if(triads.begin(), triads.end(), [&](const Triad& t) {
      return t.sensor == hc.sensor && t.family == hc.family;
    });
    if (it == triads.end()) {
      triads.push_back({hc.sensor, std::move(hc.family), {-1, -1, -1}});
      it = triads.end() - 1;
    }
    if (it->col[hc.axis] < 0) it->col[hc.axis] = static_cast<int>(c);
  }
  return triads;
}

const Triad* first_complete(const std::vector<Triad>& triads, Sensor s) {
  for (const Triad& t : triads)
    if (t.sensor == s && t.complete()) return &t;
  return nullptr;
}

std::string join(const std::vector<std::string>& v, std::size_t max_items = 24) {
  std::string s;
  for (std::size_t i = 0; i < v.size() && i < max_items; ++i) {
    if (i) s += ", ";
    s += v[i];
  }
  if (v.size() > max_items) s += fmt::format(", ... ({} in all)", v.size());
  return s;
}

/// Splits an option value like "mx,my,mz" or "3,4,5" into three trimmed items.
std::array<std::string, 3> parse_column_spec(std::string_view option, std::string_view spec) {
  std::array<std::string, 3> items;
  std::size_t count = 0, b = 0;
  bool ok = true;
  for (;;) {
    const std::size_t e = std::min(spec.find(',', b), spec.size());
    const std::string_view item = trim(spec.substr(b, e - b));
    if (item.empty() || count >= 3) {
      ok = false;
      break;
    }
    items[count++] = std::string(item);
    if (e == spec.size()) break;
    b = e + 1;
  }
  if (!ok || count != 3)
    throw std::invalid_argument(fmt::format(
        "{}: expected three comma-separated column names or 1-based column numbers, like "
        "mag_x,mag_y,mag_z or 3,4,5, found '{}'",
        option, spec));
  return items;
}

bool all_digits(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), [](char c) { return c >= '0' && c <= '9'; });
}

/// "1,5", "-0,25", "+12,0": a number written with a decimal comma (and no point).
bool decimal_comma_number(std::string_view f) {
  f = trim(f);
  if (!f.empty() && (f.front() == '+' || f.front() == '-')) f.remove_prefix(1);
  const std::size_t comma = f.find(',');
  if (comma == std::string_view::npos || comma == 0 || comma + 1 == f.size()) return false;
  return all_digits(f.substr(0, comma)) && all_digits(f.substr(comma + 1));
}

/// A line of three or more numbers separated by ';', tabs or spaces, at least one of them with a
/// decimal comma: "1,5;2,25;3" (a spreadsheet saved in a locale that writes 1,5 for 1.5).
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

/// Whether a line holds carriage returns with a row of 3 or more numbers between them: a file
/// whose lines end with CR alone. (A CR in a preamble line, like a terminal's progress output,
/// is left alone.)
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

/// Whether the bytes look like UTF-16 text without a byte order mark: ASCII characters each
/// followed (little endian) or preceded (big endian) by a NUL byte.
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

}  // namespace

// ---------------------------------------------------------------------------------------------
// AxisRemap

AxisRemap AxisRemap::parse(std::string_view spec) {
  const auto fail = [&] {
    return std::invalid_argument(fmt::format(
        "--axes: expected three items like x,-y,-z each naming x, y or z once, found '{}'", spec));
  };
  AxisRemap r;
  std::array<bool, 3> used{false, false, false};
  std::size_t count = 0, b = 0;
  for (;;) {
    const std::size_t e = std::min(spec.find(',', b), spec.size());
    std::string_view item = trim(spec.substr(b, e - b));
    if (count >= 3 || item.empty()) throw fail();
    int sign = 1;
    if (item.front() == '-' || item.front() == '+') {
      sign = item.front() == '-' ? -1 : 1;
      item = trim(item.substr(1));
    }
    if (item.size() != 1) throw fail();
    const char c = lower(item[0]);
    if (c < 'x' || c > 'z' || used[c - 'x']) throw fail();
    used[c - 'x'] = true;
    r.source[count] = c - 'x';
    r.sign[count] = sign;
    ++count;
    if (e == spec.size()) break;
    b = e + 1;
  }
  if (count != 3) throw fail();
  return r;
}

bool AxisRemap::is_identity() const {
  return source == std::array<int, 3>{0, 1, 2} && sign == std::array<int, 3>{1, 1, 1};
}

std::string AxisRemap::to_string() const {
  std::string s;
  for (int i = 0; i < 3; ++i) {
    if (i) s += ',';
    if (sign[i] < 0) s += '-';
    s += static_cast<char>('x' + source[i]);
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// SampleReader

struct SampleReader::Impl {
  std::string name;
  ReaderOptions options;
  ReaderInfo info;
  std::FILE* fp = nullptr;
  bool owns_fp = false;

  // Chunk buffer: [begin, end) not yet consumed.
  std::vector<char> buf;
  std::size_t begin = 0, end = 0;
  bool eof = false;
  std::size_t line_no = 0;

  enum class State { kDetect, kData, kDone, kFailed } state = State::kDetect;
  std::optional<InputError> failure;

  // Column plan: slot bits per column (bits 0-2 mag x,y,z; 3-5 accel x,y,z).
  std::vector<unsigned char> roles;
  std::size_t needed = 0;   // distinct columns to parse
  std::size_t max_col = 0;  // largest needed column
  std::array<std::string, 3> spec_mag, spec_accel;
  bool have_spec_mag = false, have_spec_accel = false;
  std::vector<std::string_view> fields;  // scratch for detection and error reports
  std::vector<std::string_view> header_fields;
  std::size_t cur_line = 0;    // line of the row being parsed
  std::string first_row_copy;  // first data row, when it had to wait for the next
  std::string_view pending;    // a line read ahead during detection (in buf)
  std::size_t pending_line = 0;
  bool have_pending = false;
  bool remap_mag = false, remap_accel = false;

  ~Impl() {
    if (fp && owns_fp) std::fclose(fp);
  }

  [[noreturn]] void fail(std::size_t line, std::size_t col, std::string msg) {
    failure.emplace(name, line, col, std::move(msg));
    state = State::kFailed;
    throw *failure;
  }

  bool next_line(std::string_view& line) {
    for (;;) {
      const char* p = buf.data() + begin;
      const std::size_t n = end - begin;
      if (const void* nl = std::memchr(p, '\n', n)) {
        const std::size_t len = static_cast<std::size_t>(static_cast<const char*>(nl) - p);
        line = std::string_view(p, len);
        begin += len + 1;
        break;
      }
      if (eof) {
        if (n == 0) return false;
        line = std::string_view(p, n);
        begin = end;
        break;
      }
      if (begin > 0) {
        if (n) std::memmove(buf.data(), p, n);
        begin = 0;
        end = n;
      }
      if (end == buf.size()) {
        if (buf.size() >= kMaxLineBytes)
          fail(line_no + 1, 0,
               fmt::format("found a line longer than {} MiB, expected text with one sample per "
                           "line; is this a text file?",
                           kMaxLineBytes >> 20));
        buf.resize(std::min(buf.size() * 2, kMaxLineBytes));
      }
      const std::size_t got = std::fread(buf.data() + end, 1, buf.size() - end, fp);
      if (got == 0) {
        if (std::ferror(fp))
          fail(0, 0, fmt::format("cannot read the file: {}", std::strerror(errno)));
        eof = true;
      }
      end += got;
    }
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (line_no == 1 && line.substr(0, 3) == "\xEF\xBB\xBF") line.remove_prefix(3);
    return true;
  }

  /// Blank or comment line: counted and skipped anywhere in the file.
  bool skip_line(std::string_view line) {
    std::size_t i = 0;
    while (i < line.size() && is_space(line[i])) ++i;
    if (i == line.size()) {
      ++info.blank_lines;
      return true;
    }
    if (line[i] == '#') {
      ++info.comment_lines;
      return true;
    }
    return false;
  }

  std::string column_label(std::size_t c) const {
    if (info.has_header && c < info.header.size()) return fmt::format("'{}'", info.header[c]);
    return fmt::format("{}", c + 1);
  }

  /// Resolves a --columns / --accel-columns spec to 0-based columns.
  std::array<std::size_t, 3> resolve_spec(std::string_view option,
                                          const std::array<std::string, 3>& items) {
    std::array<std::size_t, 3> cols{};
    const std::size_t ncols = info.column_count;
    for (int i = 0; i < 3; ++i) {
      const std::string& item = items[i];
      if (all_digits(item)) {
        std::size_t idx = 0;
        std::from_chars(item.data(), item.data() + item.size(), idx);
        if (idx == 0 || idx > ncols) {
          const std::string have =
              info.has_header ? fmt::format(" ({})", join(info.header)) : std::string();
          fail(info.first_data_line, 0,
               fmt::format("{}: column {} is out of range, the data rows have {} columns{}; "
                           "pass 1-based column numbers from 1 to {}",
                           option, item, ncols, have, ncols));
        }
        cols[i] = idx - 1;
      } else {
        if (!info.has_header)
          fail(info.first_data_line, 0,
               fmt::format("{}: found the column name '{}', but the file has no header; pass "
                           "1-based column numbers, like 1,2,3",
                           option, item));
        std::size_t c = 0;
        while (c < info.header.size() && !iequals(info.header[c], item)) ++c;
        if (c == info.header.size())
          fail(info.header_line, 0,
               fmt::format("{}: no column named '{}'; the header has: {}; pass one of these "
                           "names or a 1-based column number",
                           option, item, join(info.header)));
        cols[i] = c;
      }
    }
    return cols;
  }

  /// Refuses a column chosen by its header name when another column has the same name: which of
  /// the two holds the sensor is unknown.
  void check_unique(const std::array<std::size_t, 3>& cols, const std::array<bool, 3>& by_name) {
    for (int i = 0; i < 3; ++i) {
      if (!by_name[i] || !info.has_header) continue;
      const std::string& n = info.header[cols[i]];
      for (std::size_t c = 0; c < info.header.size(); ++c) {
        if (c == cols[i] || !iequals(info.header[c], n)) continue;
        fail(info.header_line, 0,
             fmt::format("found the column name '{}' twice in the header (columns {} and {}), so "
                         "it is unknown which one to use; rename one of them, or pass --columns "
                         "with 1-based column numbers, e.g. --columns {},{},{}",
                         n, std::min(c, cols[i]) + 1, std::max(c, cols[i]) + 1, cols[0] + 1,
                         cols[1] + 1, cols[2] + 1));
      }
    }
  }

  void set_names(const std::array<std::size_t, 3>& cols, std::array<std::string, 3>& names) {
    for (int i = 0; i < 3; ++i)
      names[i] = info.has_header && cols[i] < info.header.size()
                     ? info.header[cols[i]]
                     : fmt::format("column {}", cols[i] + 1);
  }

  /// Called once the first data line is known: header, columns, row plan.
  void plan_columns(const std::string& prev_line, std::size_t prev_line_no, bool have_prev,
                    std::string_view data_line, std::string& rejected_note) {
    const char sep = info.separator;
    split_fields(data_line, sep, fields);
    info.column_count = fields.size();
    if (have_prev) {
      split_fields(prev_line, sep, fields);
      const bool any_number = std::any_of(fields.begin(), fields.end(), is_numeric);
      if (fields.size() == info.column_count && !any_number) {
        info.has_header = true;
        info.header_line = prev_line_no;
        info.header.clear();
        for (auto f : fields) info.header.push_back(unquote(f));
      } else {
        ++info.preamble_lines;
        rejected_note =
            any_number
                ? fmt::format(" (line {} was not taken as a header because it contains a number)",
                              prev_line_no)
                : fmt::format(
                      " (line {} was not taken as a header: it has {} fields, the data "
                      "has {})",
                      prev_line_no, fields.size(), info.column_count);
      }
    }

    // Magnetometer.
    std::vector<Triad> triads;
    if (info.has_header) triads = find_triads(info.header);
    if (have_spec_mag) {
      info.mag_columns = resolve_spec("--columns", spec_mag);
      check_unique(info.mag_columns,
                   {!all_digits(spec_mag[0]), !all_digits(spec_mag[1]), !all_digits(spec_mag[2])});
    } else if (info.has_header) {
      const Triad* t = first_complete(triads, Sensor::kMag);
      if (!t) t = first_complete(triads, Sensor::kBare);
      if (!t) {
        std::vector<std::string> partial;
        for (const Triad& tr : triads)
          if (tr.sensor == Sensor::kMag)
            for (int c : tr.col)
              if (c >= 0) partial.push_back(info.header[static_cast<std::size_t>(c)]);
        const std::string partial_note =
            partial.empty() ? std::string()
                            : fmt::format(" (only found {}, not all of x, y and z)", join(partial));
        fail(info.header_line, 0,
             fmt::format("found no magnetometer columns in the header{}; its fields are: {}; "
                         "expected names like mx,my,mz or mag_x,mag_y,mag_z; pass --columns with "
                         "three of these names or 1-based column numbers, e.g. --columns 1,2,3",
                         partial_note, join(info.header)));
      }
      for (int i = 0; i < 3; ++i) info.mag_columns[i] = static_cast<std::size_t>(t->col[i]);
      check_unique(info.mag_columns, {true, true, true});
    } else if (info.column_count == 3) {
      info.mag_columns = {0, 1, 2};
    } else {
      fail(info.first_data_line, 0,
           fmt::format("the file has {} columns and no header{}, so the magnetometer columns are "
                       "unknown; expected a header line naming them or exactly 3 columns; pass "
                       "--columns with three 1-based column numbers, e.g. --columns 1,2,3",
                       info.column_count, rejected_note));
    }
    set_names(info.mag_columns, info.mag_column_names);

    // Accelerometer (optional).
    if (have_spec_accel) {
      info.accel_columns = resolve_spec("--accel-columns", spec_accel);
      info.has_accel = true;
    } else if (const Triad* t = first_complete(triads, Sensor::kAccel)) {
      for (int i = 0; i < 3; ++i) info.accel_columns[i] = static_cast<std::size_t>(t->col[i]);
      info.has_accel = true;
    }
    if (info.has_accel) set_names(info.accel_columns, info.accel_column_names);

    // Row plan.
    max_col = 0;
    for (auto c : info.mag_columns) max_col = std::max(max_col, c);
    if (info.has_accel)
      for (auto c : info.accel_columns) max_col = std::max(max_col, c);
    roles.assign(max_col + 1, 0);
    for (int i = 0; i < 3; ++i) roles[info.mag_columns[i]] |= static_cast<unsigned char>(1 << i);
    if (info.has_accel)
      for (int i = 0; i < 3; ++i)
        roles[info.accel_columns[i]] |= static_cast<unsigned char>(1 << (3 + i));
    needed = static_cast<std::size_t>(
        std::count_if(roles.begin(), roles.end(), [](unsigned char r) { return r != 0; }));
  }

  /// Field kinds of a split line: 'n' number (NaN and infinities included), 'e' empty, 't' text.
  static void classify_fields(const std::vector<std::string_view>& f, std::vector<char>& kinds,
                              std::size_t& numbers, std::size_t& texts) {
    kinds.clear();
    numbers = texts = 0;
    for (auto x : f) {
      if (trim(x).empty()) {
        kinds.push_back('e');
      } else if (is_numeric(x)) {
        kinds.push_back('n');
        ++numbers;
      } else {
        kinds.push_back('t');
        ++texts;
      }
    }
  }

  /// Whether `prev` (the line before a data row with `count` fields) can be its header.
  bool header_fits(const std::string& prev, bool have_prev, char sep, std::size_t count) {
    if (!have_prev) return false;
    split_fields(prev, sep, header_fields);
    return header_fields.size() == count &&
           std::none_of(header_fields.begin(), header_fields.end(), is_numeric);
  }

  /// Finds the preamble, header and first data line (see docs/formats.md for the rule). Sets
  /// `data_line` / `data_line_no`; may leave the line after it in `pending`. Throws when the
  /// input has no data.
  void detect(std::string_view& data_line, std::size_t& data_line_no) {
    std::string prev_line;
    std::size_t prev_line_no = 0;
    bool have_prev = false;
    std::size_t other_lines = 0;
    // A line with >= 3 numbers and some text fields waits for the next line to confirm it.
    bool have_cand = false;
    std::size_t cand_no = 0;
    char cand_sep = ',';
    std::vector<char> kinds, cand_kinds;
    std::string_view line;

    const auto to_preamble = [&](std::string_view l, std::size_t no) {
      if (have_prev) ++info.preamble_lines;
      prev_line.assign(l.data(), l.size());
      prev_line_no = no;
      have_prev = true;
      ++other_lines;
    };
    const auto accept = [&](std::string_view l, std::size_t no, char sep) {
      info.separator = sep;
      info.first_data_line = no;
      std::string rejected_note;
      plan_columns(prev_line, prev_line_no, have_prev, l, rejected_note);
      data_line = l;
      data_line_no = no;
    };

    std::size_t decimal_comma_no = 0;  // the first line that looks like "1,5;2,25;3"
    while (next_line(line)) {
      if (line_no == 1 && (line.substr(0, 2) == "\xFF\xFE" || line.substr(0, 2) == "\xFE\xFF"))
        fail(1, 0,
             fmt::format("the file is UTF-16 text (it starts with the byte order mark {}); "
                         "expected UTF-8 or ASCII text; save it as UTF-8, e.g. iconv -f UTF-16 "
                         "-t UTF-8 FILE > FILE.utf8.csv",
                         line[0] == '\xFF' ? "FF FE" : "FE FF"));
      if (skip_line(line)) continue;
      if (std::memchr(line.data(), '\0', line.size())) {
        if (looks_like_utf16(line))
          fail(line_no, 0,
               "found NUL bytes between the characters: the file looks like UTF-16 text; "
               "expected UTF-8 or ASCII text; save it as UTF-8, e.g. iconv -f UTF-16 -t UTF-8 "
               "FILE > FILE.utf8.csv");
        fail(line_no, 0,
             "found a NUL byte, this looks like a binary file; expected text with one sample "
             "per line (CSV, TSV or whitespace-separated numbers); pass the text log, not a "
             "binary one");
      }
      // A few stray control bytes (a serial port's noise at start-up) make a preamble line;
      // many make a binary file.
      const auto is_control = [](char c) {
        const auto u = static_cast<unsigned char>(c);
        return (u < 0x20 && c != '\t' && c != '\r') || u == 0x7f;
      };
      const auto controls =
          static_cast<std::size_t>(std::count_if(line.begin(), line.end(), is_control));
      const auto control = std::find_if(line.begin(), line.end(), is_control);
      if (controls >= 4 && controls * 20 >= line.size())
        fail(line_no, 0,
             fmt::format("found the control byte 0x{:02X} at byte {} of the line, this looks like "
                         "a binary file; expected text with one sample per line (CSV, TSV or "
                         "whitespace-separated numbers); pass the text log, not a binary one",
                         static_cast<unsigned char>(*control), control - line.begin() + 1));
      if (rows_behind_cr(line))
        fail(line_no, 0,
             "found a carriage return (CR) inside the line: the lines end with CR alone (classic "
             "Mac OS, some serial terminals); expected LF or CR LF line ends; convert the file, "
             "e.g. tr '\\r' '\\n' < FILE > FILE.lf.csv");
      if (decimal_comma_no == 0 && decimal_comma_line(line)) decimal_comma_no = line_no;
      const char sep = detect_separator(line);
      split_fields(line, sep, fields);
      std::size_t numbers = 0, texts = 0;
      classify_fields(fields, kinds, numbers, texts);
      if (have_cand) {
        bool same = sep == cand_sep && kinds.size() == cand_kinds.size();
        for (std::size_t i = 0; same && i < kinds.size(); ++i)
          same = kinds[i] == cand_kinds[i] || kinds[i] == 'e' || cand_kinds[i] == 'e';
        if (same) {
          pending = line;
          pending_line = line_no;
          have_pending = true;
          accept(first_row_copy, cand_no, cand_sep);
          return;
        }
        have_cand = false;
        to_preamble(first_row_copy, cand_no);
      }
      if (numbers >= 3) {
        if (texts == 0 || header_fits(prev_line, have_prev, sep, fields.size())) {
          accept(line, line_no, sep);
          return;
        }
        first_row_copy.assign(line.data(), line.size());
        cand_no = line_no;
        cand_sep = sep;
        cand_kinds = kinds;
        have_cand = true;
        continue;
      }
      to_preamble(line, line_no);
    }
    if (have_cand) {  // the last line of the input: nothing contradicts it
      accept(first_row_copy, cand_no, cand_sep);
      return;
    }
    std::string msg;
    if (line_no == 0) {
      msg = "no data rows: the file is empty";
    } else if (other_lines == 0) {
      msg = fmt::format("no data rows: the file has only blank and comment lines ({} lines)",
                        line_no);
    } else {
      msg = fmt::format(
          "no data rows: none of the {} lines has 3 or more numeric fields (the last non-data "
          "line is line {}: '{}')",
          line_no, prev_line_no, snippet(prev_line, 60));
    }
    if (decimal_comma_no != 0)
      fail(decimal_comma_no, 0,
           "found numbers with a decimal comma (like 1,5), which are not supported; expected a "
           "decimal point (1.5); export the file with '.' as the decimal separator, or convert "
           "it, e.g. sed 's/,/./g' FILE > FILE.csv when ',' is not also the separator");
    msg +=
        "; expected lines of numbers like 6202,682,4812, optionally after a header like mx,my,mz; "
        "check that this is the sample file";
    fail(0, 0, std::move(msg));
  }

  /// Reports (or counts) a bad row. Returns normally only when skipping.
  void bad_row(std::size_t col, std::string msg) {
    if (!options.skip_bad_rows) throw InputError(name, cur_line, col, std::move(msg));
    if (info.bad_rows_skipped++ == 0) {
      info.first_bad_line = cur_line;
      info.first_bad_message = InputError::format(name, cur_line, col, msg);
    }
  }

  /// A separator other than the file's inside a bad field ("6177;682;4827" in a CSV file) when
  /// the field splits at it into numbers: the row was written with another separator.
  char other_separator(std::string_view f) const {
    for (const char sep : {',', ';', '\t'}) {
      if (sep == info.separator || f.find(sep) == std::string_view::npos) continue;
      std::vector<std::string_view> parts;
      split_fields(f, sep, parts);
      if (parts.size() >= 2 && std::all_of(parts.begin(), parts.end(), is_numeric)) return sep;
    }
    return 0;
  }

  void report_field(std::string_view line, std::size_t col, NumStatus st) {
    split_fields(line, info.separator, fields);
    std::string_view f = col < fields.size() ? trim(fields[col]) : std::string_view();
    if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = trim(f.substr(1, f.size() - 2));
    if (f.empty()) st = NumStatus::kEmpty;
    const std::string label = column_label(col);
    if (f.find('\0') != std::string_view::npos) {
      bad_row(col + 1, fmt::format("found a NUL byte in column {}, expected a number (NUL bytes "
                                   "are what a write cut short on an SD card leaves); {}",
                                   label, kSkipHint));
    } else if (f.find('\r') != std::string_view::npos) {
      bad_row(col + 1, fmt::format("found '{}' in column {}, expected a number: a carriage "
                                   "return (CR) inside the line, are the line ends CR alone? "
                                   "convert them to LF, or {}",
                                   snippet(f), label, kSkipHint));
    } else if (const char other = other_separator(f); other != 0) {
      bad_row(col + 1, fmt::format("found '{}' in column {}, expected a number: this row is "
                                   "separated by '{}', the file by '{}' (from its first data "
                                   "row); use one separator throughout, or {}",
                                   snippet(f), label, other == '\t' ? "\\t" : std::string(1, other),
                                   info.separator == '\t'  ? "\\t"
                                   : info.separator == ' ' ? "spaces"
                                                           : std::string(1, info.separator),
                                   kSkipHint));
    } else if (st == NumStatus::kEmpty) {
      bad_row(col + 1, fmt::format("found an empty field in column {}, expected a number; {}",
                                   label, kSkipHint));
    } else if (st == NumStatus::kNonFinite) {
      bad_row(col + 1, fmt::format("found '{}' in column {}, not a finite number; {}", snippet(f),
                                   label, kSkipHint));
    } else {
      bad_row(col + 1, fmt::format("found '{}' in column {}, expected a number; {}", snippet(f),
                                   label, kSkipHint));
    }
  }

  void report_too_few(std::size_t found) {
    const std::string which = info.has_header ? fmt::format(" (column {} is field {})",
                                                            column_label(max_col), max_col + 1)
                                              : std::string();
    bad_row(0, fmt::format("found {} field{}, expected at least {}{}; {}", found,
                           found == 1 ? "" : "s", max_col + 1, which, kSkipHint));
  }

  /// Parses the needed fields of one data line. Returns false (after reporting, when Report) on a
  /// bad row. Without Report it writes no member (read_all's threads call it concurrently) and
  /// returns false on anything but a plain good row.
  template <char Sep, bool Report = true>
  bool parse_row(std::string_view line, std::array<double, 6>& vals) {
    const char* p = line.data();
    const char* const e = p + line.size();
    const auto is_sep = [](char c) { return Sep == ' ' ? (c == ' ' || c == '\t') : c == Sep; };
    const auto is_pad = [](char c) { return Sep != ' ' && (c == ' ' || c == '\t') && c != Sep; };
    std::size_t remaining = needed;
    std::size_t col = 0;
    if constexpr (Sep == ' ') {
      while (p < e && is_sep(*p)) ++p;
    }
    for (;; ++col) {
      // p is at the start of field `col`.
      if (p == e && (Sep == ' ' || col > 0)) {
        // End of line (after a trailing separator, or no more whitespace-separated fields).
        if constexpr (Report) report_too_few(col);
        return false;
      }
      const unsigned char r = col < roles.size() ? roles[col] : 0;
      if (r) {
        const char* q = p;
        while (q < e && is_pad(*q)) ++q;
        const bool quoted = q < e && *q == '"';
        if (quoted) ++q;
        NumStatus st = NumStatus::kOk;
        double v = 0;
        if (q < e && *q == '+') {
          ++q;
          if (q < e && (*q == '-' || *q == '+')) st = NumStatus::kBad;
        }
        if (st == NumStatus::kOk) {
          const auto [ptr, ec] = parse_double(q, e, v);
          if (ec == std::errc::result_out_of_range) {
            st = NumStatus::kNonFinite;  // refined by report_field's parse_number
          } else if (ec != std::errc()) {
            st = NumStatus::kBad;
          } else {
            q = ptr;
            if (quoted) {
              if (q < e && *q == '"') {
                ++q;
              } else {
                st = NumStatus::kBad;
              }
            }
            while (q < e && is_pad(*q)) ++q;
            if (q < e && !is_sep(*q)) st = NumStatus::kBad;
            if (st == NumStatus::kOk && !std::isfinite(v)) st = NumStatus::kNonFinite;
          }
        }
        if (st != NumStatus::kOk) {
          if constexpr (!Report) return false;
          // Out-of-range needs the exact rule (tiny values underflow to a finite number).
          if (st == NumStatus::kNonFinite) {
            split_fields(line, Sep, fields);
            if (col < fields.size() && parse_number(fields[col], v) == NumStatus::kOk) {
              st = NumStatus::kOk;
              q = p;
              while (q < e && !is_sep(*q)) ++q;
            }
          }
          if (st != NumStatus::kOk) {
            report_field(line, col, st);
            return false;
          }
        }
        for (unsigned k = 0; k < 6; ++k)
          if (r & (1u << k)) vals[k] = v;
        if (--remaining == 0) return true;
        p = q;
      } else {
        while (p < e && is_pad(*p)) ++p;
        if (p < e && *p == '"')
          p += skip_quoted(std::string_view(p, static_cast<std::size_t>(e - p)), 0);
        while (p < e && !is_sep(*p)) ++p;
      }
      // p is at a separator or the end of the line.
      if (p == e) {
        if constexpr (Report) report_too_few(col + 1);
        return false;
      }
      if constexpr (Sep == ' ') {
        while (p < e && is_sep(*p)) ++p;
      } else {
        ++p;
      }
    }
  }

  bool parse_line(std::string_view line, std::size_t number, Row& row) {
    cur_line = number;
    std::array<double, 6> vals{};
    bool ok = false;
    switch (info.separator) {
      case ',':
        ok = parse_row<','>(line, vals);
        break;
      case ';':
        ok = parse_row<';'>(line, vals);
        break;
      case '\t':
        ok = parse_row<'\t'>(line, vals);
        break;
      default:
        ok = parse_row<' '>(line, vals);
        break;
    }
    if (!ok) return false;
    row.mag = mag_of(vals);
    row.accel = info.has_accel ? accel_of(vals) : Eigen::Vector3d::Zero();
    row.line = number;
    return true;
  }

  Eigen::Vector3d mag_of(const std::array<double, 6>& vals) const {
    const Eigen::Vector3d m(vals[0], vals[1], vals[2]);
    return remap_mag ? options.axes.apply(m) : m;
  }
  Eigen::Vector3d accel_of(const std::array<double, 6>& vals) const {
    const Eigen::Vector3d a(vals[3], vals[4], vals[5]);
    return remap_accel ? options.accel_axes.apply(a) : a;
  }

  bool next(Row& row) {
    std::string_view line;
    switch (state) {
      case State::kFailed:
        throw *failure;
      case State::kDone:
        return false;
      case State::kDetect: {
        std::size_t first_no = 0;
        detect(line, first_no);
        state = State::kData;
        if (parse_line(line, first_no, row)) return true;
        break;
      }
      case State::kData:
        break;
    }
    if (have_pending) {
      have_pending = false;
      if (parse_line(pending, pending_line, row)) return true;
    }
    while (next_line(line)) {
      if (skip_line(line)) continue;
      if (parse_line(line, line_no, row)) return true;
    }
    state = State::kDone;
    return false;
  }

  // ---- read_all: the rest of a regular file in chunks parsed on several threads -------------

  // Asks for transparent huge pages over the untouched output: tens of megabytes faulted in
  // 4 KiB pages cost more than parsing them (MADV_HUGEPAGE is only a hint; without it, or on
  // other systems, nothing changes).
  static void advise_huge_pages(void* data, std::size_t bytes) {
#ifdef MADV_HUGEPAGE
    const std::size_t page = std::size_t{2} << 20;
    const auto first = (reinterpret_cast<std::uintptr_t>(data) + page - 1) & ~(page - 1);
    const auto last = (reinterpret_cast<std::uintptr_t>(data) + bytes) & ~(page - 1);
    if (last > first) ::madvise(reinterpret_cast<void*>(first), last - first, MADV_HUGEPAGE);
#else
    (void)data;
    (void)bytes;
#endif
  }

  struct Sink {
    std::vector<Eigen::Vector3d>* mag;
    std::vector<Eigen::Vector3d>* accel;  // may be null
    std::vector<std::size_t>* lines;      // may be null
    void push(const Row& r, bool has_accel) const {
      mag->push_back(r.mag);
      if (accel && has_accel) accel->push_back(r.accel);
      if (lines) lines->push_back(r.line);
    }
  };

  // What one thread found in its chunk [from, to) of the file.
  struct Chunk {
    std::size_t from = 0, to = 0;  // file offsets; `to` is just after a '\n' or the file's end
    std::size_t lines = 0;         // lines in the chunk (a last one without '\n' included)
    std::size_t first_line = 0;    // 1-based number of its first line
    std::size_t out = 0;           // index of its first row in the output
    std::size_t rows = 0, blank = 0, comment = 0;
    // The first line the fast path does not take (a bad row, a line longer than the buffer, a
    // read error): it and everything after it are left to next(), which reports it exactly.
    bool stopped = false;
    std::size_t stop_offset = 0, stop_line = 0;
    std::unique_ptr<char[]> buffer;  // the thread's read buffer, for both passes
    std::size_t buffer_size = 0;
  };

  // Reads [from, to) of the file in buffer-sized pieces, calling on_line(line, offset) for each
  // line (without its '\n'); on_line returns false to stop. Returns false on a read error or a
  // line longer than the buffer, with *offset at the line that could not be read.
  template <typename OnLine>
  static bool for_each_line(int fd, std::size_t from, std::size_t to, std::span<char> buffer,
                            std::size_t* offset, OnLine&& on_line) {
    std::size_t pos = from;  // file offset of buffer[0]
    std::size_t filled = 0;
    *offset = from;
    while (pos + filled < to || filled > 0) {
      if (pos + filled < to && filled < buffer.size()) {
        const std::size_t want = std::min(buffer.size() - filled, to - pos - filled);
        const ssize_t got =
            ::pread(fd, buffer.data() + filled, want, static_cast<off_t>(pos + filled));
        if (got <= 0) return false;
        filled += static_cast<std::size_t>(got);
      }
      const bool at_end = pos + filled == to;
      std::size_t b = 0;
      for (;;) {
        const char* start = buffer.data() + b;
        const void* nl = std::memchr(start, '\n', filled - b);
        std::size_t len;
        if (nl) {
          len = static_cast<std::size_t>(static_cast<const char*>(nl) - start);
        } else if (at_end && b < filled) {
          len = filled - b;  // the file's last line, without '\n'
        } else {
          break;
        }
        *offset = pos + b;
        if (!on_line(std::string_view(start, len))) return true;
        b += nl ? len + 1 : len;
      }
      if (b == 0 && !at_end) return false;  // a line longer than the buffer
      std::memmove(buffer.data(), buffer.data() + b, filled - b);
      pos += b;
      filled -= b;
      *offset = pos;
      if (at_end && filled == 0) break;
    }
    *offset = to;
    return true;
  }

  // Parses chunk c into mag[0 .. c.lines) (and accel, lines when not null): the chunk's own rows.
  template <char Sep>
  void parse_chunk(int fd, Chunk& c, Eigen::Vector3d* mag, Eigen::Vector3d* accel,
                   std::size_t* lines) const {
    std::size_t line = c.first_line, offset = 0;
    const std::span<char> buffer(c.buffer.get(), c.buffer_size);
    const bool ok = for_each_line(fd, c.from, c.to, buffer, &offset, [&](std::string_view l) {
      if (!l.empty() && l.back() == '\r') l.remove_suffix(1);
      std::size_t i = 0;
      while (i < l.size() && is_space(l[i])) ++i;
      if (i == l.size()) {
        ++c.blank;
      } else if (l[i] == '#') {
        ++c.comment;
      } else {
        std::array<double, 6> vals{};
        // parse_row<Sep, false> reads the column plan and writes nothing else.
        if (!const_cast<Impl*>(this)->parse_row<Sep, false>(l, vals)) {
          c.stopped = true;
          c.stop_line = line;
          return false;
        }
        if (c.rows == c.lines) {  // more lines than pass 1 counted: the file changed meanwhile
          c.stopped = true;
          c.stop_line = line;
          return false;
        }
        const std::size_t k = c.rows++;
        mag[k] = mag_of(vals);
        if (accel) accel[k] = accel_of(vals);
        if (lines) lines[k] = line;
      }
      ++line;
      return true;
    });
    if (c.stopped || !ok) {
      c.stopped = true;
      c.stop_offset = offset;
      c.stop_line = line;
    }
  }

  // Splits what is left of a regular file into chunks at line ends, parses them on `threads`
  // threads straight into the output, and moves the sequential reader to the end of what they
  // took. Does nothing for a pipe, a small rest or a file that cannot be examined.
  void read_bulk(const Sink& out, unsigned threads) {
    struct stat st {};
    const int fd = ::fileno(fp);
    if (fd < 0 || ::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) return;
    const off_t here = ::ftello(fp);
    if (here < 0 || static_cast<std::size_t>(here) < end - begin) return;
    const std::size_t start = static_cast<std::size_t>(here) - (end - begin);
    const auto size = static_cast<std::size_t>(st.st_size);
    // Below one buffer (1 MiB unless a test sets it smaller), next() is as fast.
    if (size < start + buf.size()) return;
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    const auto t = static_cast<std::size_t>(std::clamp(threads ? threads : hw, 1u, 16u));

    // Chunk boundaries: just after the first '\n' at or past each even split.
    std::vector<Chunk> chunks(t);
    std::vector<char> probe(1 << 16);
    std::size_t from = start;
    for (std::size_t k = 0; k < t; ++k) {
      std::size_t to = size;
      if (k + 1 < t) {
        to = std::max(from, start + (size - start) * (k + 1) / t);
        for (;;) {
          const ssize_t got = ::pread(fd, probe.data(), probe.size(), static_cast<off_t>(to));
          if (got <= 0) {
            to = size;
            break;
          }
          if (const void* nl = std::memchr(probe.data(), '\n', static_cast<std::size_t>(got))) {
            to += static_cast<std::size_t>(static_cast<const char*>(nl) - probe.data()) + 1;
            break;
          }
          to += static_cast<std::size_t>(got);
        }
      }
      chunks[k].from = from;
      chunks[k].to = to;
      from = to;
    }
    const auto run = [&](auto&& task) {
      std::vector<std::thread> workers;
      for (std::size_t k = 1; k < t; ++k) workers.emplace_back(task, k);
      task(std::size_t{0});
      for (auto& w : workers) w.join();
    };
    // Pass 1: lines per chunk, so that every chunk knows where its rows and line numbers start.
    // Buffers that stay in a core's cache: pread copies into them, the parser reads them there.
    // Allocated here, not in the threads, so that an allocation failure is an exception here.
    for (auto& c : chunks) {
      c.buffer_size = std::min(buf.size(), std::size_t{256} << 10);
      c.buffer = std::make_unique_for_overwrite<char[]>(c.buffer_size);
    }
    run([&](std::size_t k) {
      Chunk& c = chunks[k];
      const std::span<char> buffer(c.buffer.get(), c.buffer_size);
      std::size_t pos = c.from;
      char last = '\n';
      while (pos < c.to) {
        const ssize_t got = ::pread(fd, buffer.data(), std::min(buffer.size(), c.to - pos),
                                    static_cast<off_t>(pos));
        if (got <= 0) break;  // pass 2 stops here too, and next() reports the error
        const auto n = static_cast<std::size_t>(got);
        c.lines += static_cast<std::size_t>(std::count(buffer.begin(), buffer.begin() + n, '\n'));
        last = buffer[n - 1];
        pos += n;
      }
      if (last != '\n' && pos > c.from) ++c.lines;
    });
    std::size_t total = 0;
    const std::size_t base = out.mag->size();
    for (auto& c : chunks) {
      c.first_line = line_no + 1 + total;
      c.out = base + total;
      total += c.lines;
    }
    // Room for a row per line. Eigen's vectors are not initialised: untouched pages stay
    // unmapped until a thread writes its rows, so the page faults are spread over the threads.
    const bool with_accel = out.accel && info.has_accel;
    out.mag->resize(base + total);
    const std::size_t accel_base = with_accel ? out.accel->size() : 0;
    const std::size_t lines_base = out.lines ? out.lines->size() : 0;
    if (with_accel) out.accel->resize(accel_base + total);
    if (out.lines) out.lines->resize(lines_base + total);
    advise_huge_pages(out.mag->data() + base, total * sizeof(Eigen::Vector3d));
    if (with_accel)
      advise_huge_pages(out.accel->data() + accel_base, total * sizeof(Eigen::Vector3d));
    // Pass 2: parse.
    run([&](std::size_t k) {
      const std::size_t first = chunks[k].out - base;  // the chunk's first row in this read
      Eigen::Vector3d* mag = out.mag->data() + base + first;
      Eigen::Vector3d* accel = with_accel ? out.accel->data() + accel_base + first : nullptr;
      std::size_t* lines = out.lines ? out.lines->data() + lines_base + first : nullptr;
      switch (info.separator) {
        case ',':
          parse_chunk<','>(fd, chunks[k], mag, accel, lines);
          break;
        case ';':
          parse_chunk<';'>(fd, chunks[k], mag, accel, lines);
          break;
        case '\t':
          parse_chunk<'\t'>(fd, chunks[k], mag, accel, lines);
          break;
        default:
          parse_chunk<' '>(fd, chunks[k], mag, accel, lines);
          break;
      }
    });
    // Close the gaps (lines that were not rows) in order, up to the first chunk that stopped.
    std::size_t rows = base, resume = size, resume_line = line_no + total + 1;
    for (const auto& c : chunks) {
      if (c.out != rows) {
        // Rows [from, from + c.rows) of this read move down to `to` (both relative to its start).
        const auto from = static_cast<std::ptrdiff_t>(c.out - base);
        const auto to = static_cast<std::ptrdiff_t>(rows - base);
        const auto n = static_cast<std::ptrdiff_t>(c.rows);
        const auto move_down = [&](auto& v, std::size_t start) {
          const auto b = v.begin() + static_cast<std::ptrdiff_t>(start);
          std::copy(b + from, b + from + n, b + to);
        };
        move_down(*out.mag, base);
        if (with_accel) move_down(*out.accel, accel_base);
        if (out.lines) move_down(*out.lines, lines_base);
      }
      rows += c.rows;
      info.blank_lines += c.blank;
      info.comment_lines += c.comment;
      if (c.stopped) {
        resume = c.stop_offset;
        resume_line = c.stop_line;
        break;
      }
    }
    out.mag->resize(rows);
    if (with_accel) out.accel->resize(accel_base + rows - base);
    if (out.lines) out.lines->resize(lines_base + rows - base);
    // The sequential reader goes on from there: the stopped line, or anything written to the
    // file since fstat.
    if (::fseeko(fp, static_cast<off_t>(resume), SEEK_SET) != 0)
      fail(resume_line, 0, fmt::format("cannot read the file: {}", std::strerror(errno)));
    begin = end = 0;
    eof = false;
    line_no = resume_line - 1;
  }

  void read_all(const Sink& out, unsigned threads) {
    Row row;
    // Detection, and the line it read ahead, go row by row.
    while (state == State::kDetect || have_pending) {
      if (!next(row)) return;
      out.push(row, info.has_accel);
    }
    if (state == State::kData) read_bulk(out, threads);
    while (next(row)) out.push(row, info.has_accel);
  }
};

SampleReader::SampleReader(const std::string& path, ReaderOptions options)
    : impl_(std::make_unique<Impl>()) {
  Impl& d = *impl_;
  d.name = path == "-" ? "<stdin>" : path;
  if (!options.columns.empty()) {
    d.spec_mag = parse_column_spec("--columns", options.columns);
    d.have_spec_mag = true;
  }
  if (!options.accel_columns.empty()) {
    d.spec_accel = parse_column_spec("--accel-columns", options.accel_columns);
    d.have_spec_accel = true;
  }
  d.buf.resize(std::max<std::size_t>(options.buffer_size, 1));
  d.remap_mag = !options.axes.is_identity();
  d.remap_accel = !options.accel_axes.is_identity();
  d.options = std::move(options);
  if (path == "-") {
    d.fp = stdin;
  } else {
    d.fp = std::fopen(path.c_str(), "rb");
    if (!d.fp)
      throw InputError(d.name, 0, 0,
                       fmt::format("cannot open the file: {}; check the path and permissions",
                                   std::strerror(errno)));
    d.owns_fp = true;
  }
}

SampleReader::~SampleReader() = default;
SampleReader::SampleReader(SampleReader&&) noexcept = default;
SampleReader& SampleReader::operator=(SampleReader&&) noexcept = default;

bool SampleReader::next(Row& row) {
  return impl_->next(row);
}
void SampleReader::read_all(std::vector<Eigen::Vector3d>* mag, std::vector<Eigen::Vector3d>* accel,
                            std::vector<std::size_t>* lines, unsigned threads) {
  impl_->read_all(Impl::Sink{mag, accel, lines}, threads);
}
const ReaderInfo& SampleReader::info() const {
  return impl_->info;
}
const std::string& SampleReader::name() const {
  return impl_->name;
}

std::vector<Eigen::Vector3d> read_magnetometer(const std::string& path,
                                               const ReaderOptions& options, ReaderInfo* info) {
  SampleReader reader(path, options);
  std::vector<Eigen::Vector3d> out;
  reader.read_all(&out);
  if (info) *info = reader.info();
  return out;
}

}  // namespace magcal::io
