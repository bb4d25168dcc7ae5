// Calibration file: ordered writer with a compact pretty layout, and a loader that checks every
// value before anything downstream may apply it.
#include "magcal/io/calibration_json.hpp"

#include <fmt/format.h>
#include <sys/stat.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <set>
#include <stdexcept>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "magcal/io/axis_remap.hpp"

namespace magcal::io {
namespace {

using ordered_json = nlohmann::ordered_json;
using json = nlohmann::json;

/// The keys this file format defines; every other top-level key goes to / comes from `extra`
/// ("sensor", "input" and "alignment" among them: checked on load, kept in `extra`).
constexpr std::array<std::string_view, 11> kKnownKeys = {
    "format", "version",          "model", "method", "hard_iron", "soft_iron", "field_strength",
    "units",  "counts_per_gauss", "frame", "quality"};

constexpr std::array<core::ModelKind, 4> kModels = {
    core::ModelKind::kOffset, core::ModelKind::kDiagonal, core::ModelKind::kFull,
    core::ModelKind::kOffset2d};

/// Relative tolerance of the symmetry check (of the Frobenius norm of W).
constexpr double kSymmetryTolerance = 1e-9;
/// W with smallest/largest eigenvalue at or below this is treated as singular.
constexpr double kSingularRatio = 1e-12;
/// A calibration file is about 2 KB; a 15 MB one cost 470 MB and 7 s to parse.
constexpr std::size_t kMaxFileBytes = kMaxCalibrationFileBytes;
/// Deepest nesting of arrays and objects: magcal writes 5 levels ("quality"."outliers"
/// ."row_ranges"[i]); building, copying and printing a JSON document recurse once per level.
constexpr std::size_t kMaxDepth = kMaxCalibrationDepth;
/// The shortest semi-axis F / lambda_max relative to the largest |b_i|: below it the samples
/// differ from b only in b's last few digits.
constexpr double kMinRelativeSemiAxis = 1e-12;
/// W's eigenvalues: det(W), up to their cube, and W^-1 stay normal doubles.
constexpr double kMinSoftIronEigenvalue = 1e-100;
constexpr double kMaxSoftIronEigenvalue = 1e100;
/// "alignment" must be a rotation to this tolerance (R^T R = I, Frobenius norm).
constexpr double kRotationTolerance = 1e-6;

constexpr std::string_view kRefitHint = "fix the file or write it again with magcal fit";

bool is_known_key(std::string_view key) {
  return std::find(kKnownKeys.begin(), kKnownKeys.end(), key) != kKnownKeys.end();
}

std::string dump(const ordered_json& v) {
  return v.dump(-1, ' ', false, nlohmann::detail::error_handler_t::replace);
}

// ------------------------------------------------------------------------------------------
// Writing

/// The inline form "[a, b, c]" of an array whose elements are all scalars; "" if it has a
/// container element.
std::string inline_array(const ordered_json& v) {
  std::string s = "[";
  bool first = true;
  for (const auto& e : v) {
    if (e.is_structured()) return {};
    if (!first) s += ", ";
    first = false;
    s += dump(e);
  }
  s += ']';
  return s;
}

/// nlohmann's dump(2) with short scalar arrays kept on one line.
void write_pretty(std::string& out, const ordered_json& v, std::size_t indent) {
  constexpr std::size_t kWidth = 100;
  if (v.is_object()) {
    if (v.empty()) {
      out += "{}";
      return;
    }
    out += "{\n";
    bool first = true;
    for (auto it = v.begin(); it != v.end(); ++it) {
      if (!first) out += ",\n";
      first = false;
      out.append(indent + 2, ' ');
      out += dump(ordered_json(it.key()));
      out += ": ";
      write_pretty(out, it.value(), indent + 2);
    }
    out += '\n';
    out.append(indent, ' ');
    out += '}';
  } else if (v.is_array()) {
    if (v.empty()) {
      out += "[]";
      return;
    }
    const std::string flat = inline_array(v);
    if (!flat.empty() && indent + flat.size() <= kWidth) {
      out += flat;
      return;
    }
    out += "[\n";
    bool first = true;
    for (const auto& e : v) {
      if (!first) out += ",\n";
      first = false;
      out.append(indent + 2, ' ');
      write_pretty(out, e, indent + 2);
    }
    out += '\n';
    out.append(indent, ' ');
    out += ']';
  } else {
    out += dump(v);
  }
}

ordered_json to_ordered_json(const CalibrationRecord& r) {
  const auto& c = r.calibration;
  ordered_json o = ordered_json::object();
  o["format"] = std::string(kCalibrationFormat);
  o["version"] = kCalibrationVersion;
  o["model"] = core::to_string(c.model);
  o["method"] = r.method;
  o["hard_iron"] = ordered_json::array({c.hard_iron.x(), c.hard_iron.y(), c.hard_iron.z()});
  ordered_json w = ordered_json::array();
  for (int i = 0; i < 3; ++i)
    w.push_back(ordered_json::array({c.soft_iron(i, 0), c.soft_iron(i, 1), c.soft_iron(i, 2)}));
  o["soft_iron"] = std::move(w);
  o["field_strength"] = c.field_strength;
  if (!r.units.empty()) o["units"] = r.units;
  if (r.counts_per_gauss) o["counts_per_gauss"] = *r.counts_per_gauss;
  if (!r.frame.empty()) o["frame"] = r.frame;

  const auto& q = r.quality;
  ordered_json qj = ordered_json::object();
  qj["samples"] = q.samples;
  qj["rms_residual"] = q.rms_residual;
  qj["rms_residual_percent"] = q.rms_residual_percent;
  qj["residual_std"] = q.residual_std;
  qj["residual_std_percent"] = q.residual_std_percent;
  qj["residual_max"] = q.residual_max;
  qj["iterations"] = q.iterations;
  qj["status"] = q.status;
  if (q.coverage_percent) qj["coverage_percent"] = *q.coverage_percent;
  if (q.extra.is_object())
    for (auto it = q.extra.begin(); it != q.extra.end(); ++it)
      if (!qj.contains(it.key())) qj[it.key()] = it.value();
  o["quality"] = std::move(qj);

  if (r.extra.is_object()) {
    for (auto it = r.extra.begin(); it != r.extra.end(); ++it)
      if (!is_known_key(it.key())) o[it.key()] = ordered_json(it.value());
  } else if (!r.extra.is_null()) {
    throw std::invalid_argument(
        fmt::format("CalibrationRecord::extra must be a JSON object, not {}", r.extra.type_name()));
  }
  return o;
}

// ------------------------------------------------------------------------------------------
// Loading

[[noreturn]] void fail(const std::string& file, std::string message) {
  throw CalibrationError(file, std::move(message));
}

/// A short description of a JSON value for messages: "the string \"abc\"", "null", ...
std::string describe(const json& v) {
  std::string text = v.dump(-1, ' ', false, nlohmann::detail::error_handler_t::replace);
  if (text.size() > 40) text = text.substr(0, 37) + "...";
  switch (v.type()) {
    case json::value_t::null:
      return "null";
    case json::value_t::boolean:
      return text;
    case json::value_t::string:
      return "the string " + text;
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float:
      return "the number " + text;
    case json::value_t::array:
      return v.empty() ? "an empty array" : fmt::format("an array of {} elements", v.size());
    case json::value_t::object:
      return v.empty() ? "an empty object" : "an object";
    default:
      return v.type_name();
  }
}

/// `v` as a finite double; `what` names it in the message ("\"hard_iron\"[1]").
double finite_number(const std::string& file, const json& v, const std::string& what,
                     std::string_view expected) {
  if (!v.is_number())
    fail(file, fmt::format("{} is {}, expected {}; {}", what, describe(v), expected, kRefitHint));
  const double x = v.get<double>();
  if (!std::isfinite(x))
    fail(file, fmt::format("{} is {} (out of the range of a double), expected {}; {}", what,
                           x > 0   ? "+infinity"
                           : x < 0 ? "-infinity"
                                   : "not a number",
                           expected, kRefitHint));
  return x;
}

const json& required(const std::string& file, const json& root, std::string_view key,
                     std::string_view expected) {
  const auto it = root.find(key);
  if (it == root.end())
    fail(file, fmt::format("no \"{}\" key, expected {}; {}", key, expected, kRefitHint));
  return *it;
}

/// The 1-based line and column of byte offset `pos` in `text`.
std::pair<std::size_t, std::size_t> line_column(std::string_view text, std::size_t pos) {
  pos = std::min(pos, text.size());
  const std::string_view before = text.substr(0, pos);
  const std::size_t line =
      1 + static_cast<std::size_t>(std::count(before.begin(), before.end(), '\n'));
  const std::size_t nl = before.rfind('\n');
  const std::size_t column = nl == std::string_view::npos ? pos + 1 : pos - nl;
  return {line, column};
}

/// A JSON string for messages: quoted and escaped, cut to about 40 characters.
std::string json_quoted(std::string_view key) {
  const std::string q = dump(ordered_json(std::string(key)));
  if (q.size() <= 40) return q;
  return fmt::format("{}...\"", std::string_view(q).substr(0, 36));
}

/// "15.7 MB (15,728,640 bytes)".
std::string size_text(std::uint64_t bytes) {
  const std::string plain = std::to_string(bytes);
  std::string digits;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    if (i > 0 && (plain.size() - i) % 3 == 0) digits += ',';
    digits += plain[i];
  }
  if (bytes < 10'000) return fmt::format("{} bytes", digits);
  return fmt::format(
      "{:.1f} {} ({} bytes)",
      bytes >= 1'000'000 ? static_cast<double>(bytes) / 1e6 : static_cast<double>(bytes) / 1e3,
      bytes >= 1'000'000 ? "MB" : "kB", digits);
}

// The structure pass: nlohmann's SAX parser keeps its own stack on the heap, so it walks any
// depth; building, copying and printing a document recurse once per level (70,000 nested '['
// overflowed the stack). This pass bounds the depth and finds duplicate keys (which the document
// would silently collapse, the last one winning) before anything is built. Syntax errors are
// left to the document parser, which reports them with line and column.
class StructureCheck {
 public:
  using number_integer_t = json::number_integer_t;
  using number_unsigned_t = json::number_unsigned_t;
  using number_float_t = json::number_float_t;
  using string_t = json::string_t;
  using binary_t = json::binary_t;

  bool null() { return value(); }
  bool boolean(bool /*b*/) { return value(); }
  bool number_integer(number_integer_t /*i*/) { return value(); }
  bool number_unsigned(number_unsigned_t /*u*/) { return value(); }
  bool number_float(number_float_t /*x*/, const string_t& /*text*/) { return value(); }
  bool string(string_t& /*s*/) { return value(); }
  bool binary(binary_t& /*b*/) { return value(); }
  bool start_object(std::size_t /*n*/) { return open(true); }
  bool start_array(std::size_t /*n*/) { return open(false); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool key(string_t& k) {
    Frame& f = frames_.back();
    if (!f.keys.insert(k).second) {
      problem_ = fmt::format(
          "the key {} appears twice in {}; expected each key once (JSON leaves a duplicate's "
          "meaning open, and the last one would silently win): delete one of them, or write "
          "it again with magcal fit",
          json_quoted(k), where(frames_.size()));
      return false;
    }
    f.key = k;
    return true;
  }
  bool parse_error(std::size_t /*pos*/, const std::string& /*token*/,
                   const nlohmann::detail::exception& /*e*/) {
    return false;
  }

  /// "" when the text passed (or only has a syntax error), else the message.
  const std::string& problem() const { return problem_; }

 private:
  struct Frame {
    bool object = false;
    std::string key;        // object: the current key
    std::size_t index = 0;  // array: elements so far
    std::set<std::string> keys;
  };

  bool value() {
    if (!frames_.empty() && !frames_.back().object) ++frames_.back().index;
    return true;
  }
  bool open(bool object) {
    value();
    if (frames_.size() >= kMaxDepth) {
      problem_ = fmt::format(
          "arrays and objects are nested more than {} levels deep (at {}); a magcal "
          "calibration nests at most 5: {}",
          kMaxDepth, where(frames_.size() + 1), kRefitHint);
      return false;
    }
    frames_.emplace_back().object = object;
    return true;
  }
  bool close() {
    frames_.pop_back();
    return true;
  }
  /// The place of the value that frames_[depth - 1] describes, as the messages write keys:
  /// "the top-level object", or "quality"."outliers"[2] (at most 8 steps, then "...").
  std::string where(std::size_t depth) const {
    if (depth <= 1) return "the top-level object";
    std::string path;
    for (std::size_t i = 1; i < depth; ++i) {
      if (i > 8) {
        path += "...";
        break;
      }
      const Frame& parent = frames_[i - 1];
      if (parent.object)
        path += fmt::format("{}{}", i > 1 ? "." : "", json_quoted(parent.key));
      else
        path += fmt::format("[{}]", parent.index - 1);
    }
    return path;
  }

  std::vector<Frame> frames_;
  std::string problem_;
};

json parse_json(std::string_view text, const std::string& file) {
  const bool blank = text.find_first_not_of(" \t\r\n") == std::string_view::npos;
  if (blank)
    fail(file, text.empty() ? "the file is empty, expected a magcal calibration (a JSON object); "
                              "write it again with magcal fit"
                            : "the file holds only white space, expected a magcal calibration (a "
                              "JSON object); write it again with magcal fit");
  if (text.substr(0, 2) == "\xFF\xFE" || text.substr(0, 2) == "\xFE\xFF" ||
      (text.size() >= 2 && (text[0] == '\0' || text[1] == '\0')))
    throw CalibrationError(file, 1, 1,
                           "the file is UTF-16 text (or binary), expected a magcal calibration "
                           "in UTF-8; save it as UTF-8 (e.g. iconv -f UTF-16 -t UTF-8), or write "
                           "it again with magcal fit");
  if (text.size() > kMaxFileBytes)
    fail(file, fmt::format("the text is {}; a calibration file may have at most 1 MiB ({} "
                           "bytes; one is about 2 KB): is this a sample file? pass the file "
                           "written by magcal fit",
                           size_text(text.size()), kMaxFileBytes));
  StructureCheck structure;
  json::sax_parse(text.data(), text.data() + text.size(), &structure);
  if (!structure.problem().empty()) fail(file, structure.problem());
  try {
    return json::parse(text.data(), text.data() + text.size());
  } catch (const json::parse_error& e) {
    // e.byte is the 1-based index of the last byte read, i.e. where the parser gave up.
    const std::size_t pos = e.byte == 0 ? 0 : static_cast<std::size_t>(e.byte - 1);
    const auto [line, column] = line_column(text, pos);
    std::string detail = e.what();
    if (const auto c = detail.find("column "); c != std::string::npos) {
      if (const auto colon = detail.find(": ", c); colon != std::string::npos)
        detail = detail.substr(colon + 2);
    } else if (const auto b = detail.find("] "); b != std::string::npos) {
      detail = detail.substr(b + 2);
    }
    const std::size_t last = text.find_last_not_of(" \t\r\n");
    const bool at_end = pos > last;  // the parser wanted more after the last character
    throw CalibrationError(
        file, line, column,
        fmt::format("not valid JSON (byte {}): {}; {}", pos + 1, detail,
                    at_end ? "the text ends early, so the file is probably truncated: write it "
                             "again with magcal fit"
                           : "a magcal calibration is a JSON object: fix the file or write it "
                             "again with magcal fit"));
  } catch (const json::exception& e) {  // out_of_range.406: a number such as 1e999 overflows
    std::string detail = e.what();
    if (const auto b = detail.find("] "); b != std::string::npos) detail = detail.substr(b + 2);
    // Point at the literal when the message quotes it ("number overflow parsing '1e999'").
    std::size_t line = 0, column = 0;
    if (const auto q1 = detail.find('\''); q1 != std::string::npos) {
      if (const auto q2 = detail.find('\'', q1 + 1); q2 != std::string::npos && q2 > q1 + 1) {
        if (const auto at = text.find(std::string_view(detail).substr(q1 + 1, q2 - q1 - 1));
            at != std::string_view::npos)
          std::tie(line, column) = line_column(text, at);
      }
    }
    throw CalibrationError(
        file, line, column,
        fmt::format("{}: the value is out of the range of a double, expected a finite number; {}",
                    detail, kRefitHint));
  }
}

core::ModelKind parse_model(const std::string& file, const json& root) {
  constexpr std::string_view kExpected = "one of \"offset\", \"diagonal\", \"full\", \"offset-2d\"";
  const json& v = required(file, root, "model", kExpected);
  if (!v.is_string())
    fail(file, fmt::format("\"model\" is {}, expected {}; {}", describe(v), kExpected, kRefitHint));
  const auto& name = v.get_ref<const std::string&>();
  for (const auto m : kModels)
    if (name == core::to_string(m)) return m;
  fail(file, fmt::format("unknown \"model\" {}, expected {}; fix the file, or upgrade magcal if a "
                         "newer version wrote it",
                         dump(ordered_json(v)), kExpected));
}

core::Vector3<double> parse_hard_iron(const std::string& file, const json& root) {
  constexpr std::string_view kExpected = "an array of 3 finite numbers [bx, by, bz]";
  const json& v = required(file, root, "hard_iron", kExpected);
  if (!v.is_array() || v.size() != 3)
    fail(file,
         fmt::format("\"hard_iron\" is {}, expected {}; {}", describe(v), kExpected, kRefitHint));
  core::Vector3<double> b;
  for (int i = 0; i < 3; ++i)
    b(i) = finite_number(file, v[i], fmt::format("\"hard_iron\"[{}]", i), "a finite number");
  return b;
}

core::Matrix3<double> parse_soft_iron(const std::string& file, const json& root) {
  constexpr std::string_view kExpected =
      "a 3x3 array of finite numbers [[w00, w01, w02], [w10, w11, w12], [w20, w21, w22]]";
  const json& v = required(file, root, "soft_iron", kExpected);
  if (!v.is_array() || v.size() != 3)
    fail(file,
         fmt::format("\"soft_iron\" is {}, expected {}; {}", describe(v), kExpected, kRefitHint));
  core::Matrix3<double> w;
  for (int i = 0; i < 3; ++i) {
    const json& row = v[i];
    if (!row.is_array() || row.size() != 3)
      fail(file, fmt::format("\"soft_iron\"[{}] is {}, expected a row of 3 finite numbers (W is "
                             "{}); {}",
                             i, describe(row), kExpected, kRefitHint));
    for (int j = 0; j < 3; ++j)
      w(i, j) = finite_number(file, row[j], fmt::format("\"soft_iron\"[{}][{}]", i, j),
                              "a finite number");
  }

  // Symmetric, to a tolerance relative to the size of W.
  const double tolerance = kSymmetryTolerance * w.norm();
  std::string asymmetric;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j)
      if (std::abs(w(i, j) - w(j, i)) > tolerance)
        asymmetric += fmt::format("{}[{}][{}] = {} but [{}][{}] = {}",
                                  asymmetric.empty() ? "" : "; ", i, j, w(i, j), j, i, w(j, i));
  if (!asymmetric.empty())
    fail(file, fmt::format("\"soft_iron\" is not symmetric: {} (tolerance {:.3g}); expected a "
                           "symmetric positive definite W; {}",
                           asymmetric, tolerance, kRefitHint));

  // Positive definite, and not numerically singular.
  const Eigen::SelfAdjointEigenSolver<core::Matrix3<double>> eig(w, Eigen::EigenvaluesOnly);
  const core::Vector3<double> lambda = eig.eigenvalues();  // ascending
  if (!(lambda(0) > 0))
    fail(file,
         fmt::format("\"soft_iron\" is not positive definite: its smallest eigenvalue is {:.6g} "
                     "(eigenvalues {:.6g}, {:.6g}, {:.6g}); expected a symmetric positive "
                     "definite W, all eigenvalues > 0; {}",
                     lambda(0), lambda(0), lambda(1), lambda(2), kRefitHint));
  if (lambda(0) <= kSingularRatio * lambda(2))
    fail(file,
         fmt::format("\"soft_iron\" is nearly singular: its smallest eigenvalue is {:.6g}, "
                     "its largest {:.6g}; expected a well-conditioned positive definite W; {}",
                     lambda(0), lambda(2), kRefitHint));
  return w;
}

double parse_field_strength(const std::string& file, const json& root) {
  constexpr std::string_view kExpected = "a finite number > 0 (the expected |m_cal|)";
  const json& v = required(file, root, "field_strength", kExpected);
  const double f = finite_number(file, v, "\"field_strength\"", kExpected);
  if (!(f > 0))
    fail(file, fmt::format("\"field_strength\" is {}, expected {}; {}", f, kExpected, kRefitHint));
  return f;
}

/// The first magnitude problem of b, F and W (see calibration_range_problem), or "".
std::string range_problem(const core::Calibration<double>& c) {
  constexpr double kMax = kMaxCalibrationMagnitude, kMin = kMinCalibrationMagnitude;
  constexpr std::string_view kWhy =
      "beyond it applying the calibration to the samples it describes overflows or underflows";
  const double f = c.field_strength;
  if (!(f >= kMin && f <= kMax))
    return fmt::format(
        "\"field_strength\" is {:.6g}, expected a number between {:.0e} and {:.0e} "
        "({})",
        f, kMin, kMax, kWhy);
  for (int i = 0; i < 3; ++i)
    if (!(std::fabs(c.hard_iron(i)) <= kMax))
      return fmt::format("\"hard_iron\"[{}] is {:.6g}, expected a number within +-{:.0e} ({})", i,
                         c.hard_iron(i), kMax, kWhy);
  // The raw samples lie about F / lambda from b along W's eigenvectors.
  if (!c.soft_iron.allFinite())
    return "\"soft_iron\" has a number that is not finite, expected finite numbers";
  const Eigen::SelfAdjointEigenSolver<core::Matrix3<double>> eig(c.soft_iron,
                                                                 Eigen::EigenvaluesOnly);
  const core::Vector3<double> lambda = eig.eigenvalues();  // ascending
  if (!(lambda(0) >= kMinSoftIronEigenvalue && lambda(2) <= kMaxSoftIronEigenvalue))
    return fmt::format(
        "\"soft_iron\" has eigenvalues {:.6g} to {:.6g}, expected them between {:.0e} and "
        "{:.0e} (beyond, its determinant and inverse are not finite)",
        lambda(0), lambda(2), kMinSoftIronEigenvalue, kMaxSoftIronEigenvalue);
  const double shortest = f / lambda(2), longest = f / lambda(0);
  if (!(lambda(0) > 0) || !(shortest >= kMin && longest <= kMax))
    return fmt::format(
        "\"soft_iron\" has eigenvalues {:.6g} to {:.6g}: with \"field_strength\" {:.6g} the "
        "samples it calibrates lie {:.6g} to {:.6g} from \"hard_iron\" (F / eigenvalue), "
        "expected distances between {:.0e} and {:.0e} ({})",
        lambda(0), lambda(2), f, shortest, longest, kMin, kMax, kWhy);
  // A double tells x from b only if |x - b| is well above b's last digit (2.2e-16 |b|).
  const double b_max = c.hard_iron.cwiseAbs().maxCoeff();
  if (!(shortest >= kMinRelativeSemiAxis * b_max))
    return fmt::format(
        "\"soft_iron\" has eigenvalues up to {:.6g}: with \"field_strength\" {:.6g} the samples it "
        "calibrates lie {:.6g} from \"hard_iron\" (F / eigenvalue), below {:.0e} of its largest "
        "component {:.6g}, so a double cannot tell them from the hard iron (expected a distance "
        "of at least {:.0e} |b|)",
        lambda(2), f, shortest, kMinRelativeSemiAxis, b_max, kMinRelativeSemiAxis);
  return {};
}

/// An optional string key; `fallback` when missing.
std::string optional_string(const std::string& file, const json& obj, std::string_view key,
                            std::string_view where, std::string fallback) {
  const auto it = obj.find(key);
  if (it == obj.end()) return fallback;
  if (!it->is_string())
    fail(file, fmt::format("{}\"{}\" is {}, expected a string; {}", where, key, describe(*it),
                           kRefitHint));
  return it->get<std::string>();
}

/// "counts_per_gauss": optional, a finite number > 0 (the sensor's raw counts per gauss).
std::optional<double> parse_counts_per_gauss(const std::string& file, const json& root) {
  constexpr std::string_view kExpected = "a finite number > 0 (raw counts per gauss)";
  const auto it = root.find("counts_per_gauss");
  if (it == root.end()) return std::nullopt;
  const double v = finite_number(file, *it, "\"counts_per_gauss\"", kExpected);
  if (!(v > 0))
    fail(file,
         fmt::format("\"counts_per_gauss\" is {}, expected {}; {}", v, kExpected, kRefitHint));
  return v;
}

CalibrationQuality parse_quality(const std::string& file, const json& root) {
  CalibrationQuality q;
  const auto it = root.find("quality");
  if (it == root.end()) return q;
  const json& v = *it;
  if (!v.is_object())
    fail(file, fmt::format("\"quality\" is {}, expected an object (or no \"quality\" key); {}",
                           describe(v), kRefitHint));

  // Non-finite numbers are written as null, so null reads back as NaN.
  const auto number = [&](std::string_view key, double& out) {
    const auto k = v.find(key);
    if (k == v.end()) return;
    if (k->is_null()) {
      out = std::numeric_limits<double>::quiet_NaN();
    } else if (k->is_number()) {
      out = k->get<double>();
    } else {
      fail(file, fmt::format("\"quality\".\"{}\" is {}, expected a number; {}", key, describe(*k),
                             kRefitHint));
    }
  };
  const auto count = [&](std::string_view key, auto& out) {
    using T = std::remove_reference_t<decltype(out)>;
    const auto k = v.find(key);
    if (k == v.end()) return;
    const bool ok =
        (k->is_number_unsigned() &&
         k->get<std::uint64_t>() <= static_cast<std::uint64_t>(std::numeric_limits<T>::max())) ||
        (k->is_number_integer() && k->get<std::int64_t>() >= 0 &&
         static_cast<std::uint64_t>(k->get<std::int64_t>()) <=
             static_cast<std::uint64_t>(std::numeric_limits<T>::max()));
    if (!ok)
      fail(file, fmt::format("\"quality\".\"{}\" is {}, expected a whole number >= 0; {}", key,
                             describe(*k), kRefitHint));
    out = static_cast<T>(k->get<std::uint64_t>());
  };
  count("samples", q.samples);
  number("rms_residual", q.rms_residual);
  number("rms_residual_percent", q.rms_residual_percent);
  number("residual_std", q.residual_std);
  number("residual_std_percent", q.residual_std_percent);
  number("residual_max", q.residual_max);
  count("iterations", q.iterations);
  q.status = optional_string(file, v, "status", "\"quality\".", q.status);
  if (v.contains("coverage_percent")) {
    double c = 0;
    number("coverage_percent", c);
    q.coverage_percent = c;
  }
  static constexpr std::array<std::string_view, 9> kQualityKeys = {"samples",
                                                                   "rms_residual",
                                                                   "rms_residual_percent",
                                                                   "residual_std",
                                                                   "residual_std_percent",
                                                                   "residual_max",
                                                                   "iterations",
                                                                   "status",
                                                                   "coverage_percent"};
  for (auto k = v.begin(); k != v.end(); ++k)
    if (std::find(kQualityKeys.begin(), kQualityKeys.end(), k.key()) == kQualityKeys.end())
      q.extra[k.key()] = nlohmann::ordered_json(k.value());
  return q;
}

/// "sensor": missing (the magnetometer), "magnetometer" or "accelerometer".
void check_sensor(const std::string& file, const json& root) {
  constexpr std::string_view kExpected = "\"magnetometer\" or \"accelerometer\"";
  const auto it = root.find("sensor");
  if (it == root.end()) return;
  if (!it->is_string())
    fail(file,
         fmt::format("\"sensor\" is {}, expected {}; {}", describe(*it), kExpected, kRefitHint));
  const auto& name = it->get_ref<const std::string&>();
  if (name != "magnetometer" && name != "accelerometer")
    fail(file, fmt::format("unknown \"sensor\" {}, expected {}; {}", json_quoted(name), kExpected,
                           kRefitHint));
}

/// "input": an object, and its "axes" (the --axes of magcal fit) a remap such as "x,-y,-z".
void check_input(const std::string& file, const json& root) {
  const auto it = root.find("input");
  if (it == root.end()) return;
  if (!it->is_object())
    fail(file, fmt::format("\"input\" is {}, expected an object such as {{\"file\": \"log.csv\", "
                           "\"axes\": \"x,-y,-z\"}}; {}",
                           describe(*it), kRefitHint));
  const auto axes = it->find("axes");
  if (axes == it->end()) return;
  constexpr std::string_view kExpected =
      "a string of three items like \"x,-y,-z\" (the --axes magcal fit was given), each naming "
      "x, y or z once";
  if (!axes->is_string())
    fail(file, fmt::format("\"input\".\"axes\" is {}, expected {}; {}", describe(*axes), kExpected,
                           kRefitHint));
  try {
    (void)AxisRemap::parse(axes->get_ref<const std::string&>());
  } catch (const std::invalid_argument&) {
    fail(file, fmt::format("\"input\".\"axes\" is {}, expected {}; {}", describe(*axes), kExpected,
                           kRefitHint));
  }
}

/// "alignment": a 3x3 rotation (v_accel = R v_mag), as magcal fit --align writes it.
void check_alignment(const std::string& file, const json& root) {
  const auto it = root.find("alignment");
  if (it == root.end()) return;
  constexpr std::string_view kHint = "fit it again with magcal fit --align";
  const json& v = *it;
  if (!v.is_array() || v.size() != 3)
    fail(file, fmt::format("\"alignment\" is {}, expected a 3x3 rotation matrix (3 rows of 3 "
                           "numbers); {}",
                           describe(v), kHint));
  core::Matrix3<double> r;
  for (int i = 0; i < 3; ++i) {
    const json& row = v[static_cast<std::size_t>(i)];
    if (!row.is_array() || row.size() != 3)
      fail(file, fmt::format("\"alignment\"[{}] is {}, expected a row of 3 finite numbers; {}", i,
                             describe(row), kHint));
    for (int j = 0; j < 3; ++j)
      r(i, j) = finite_number(file, row[static_cast<std::size_t>(j)],
                              fmt::format("\"alignment\"[{}][{}]", i, j), "a finite number");
  }
  const double error = (r.transpose() * r - core::Matrix3<double>::Identity()).norm();
  if (!(error <= kRotationTolerance) || !(r.determinant() > 0))
    fail(file, fmt::format("\"alignment\" is not a rotation (|R^T R - I| = {:.3g}, det {:.6g}), "
                           "expected R^T R = I to {:.0e} and det 1; {}",
                           error, r.determinant(), kRotationTolerance, kHint));
}

[[noreturn]] void fail_too_large(const std::string& name, std::string_view size) {
  fail(name, fmt::format("the file is {}; a calibration file may have at most 1 MiB ({} "
                         "bytes; one is about 2 KB): is this a sample file? pass the file "
                         "written by magcal fit",
                         size, kMaxFileBytes));
}

/// The text of the calibration file at `path` ("-": standard input), at most kMaxFileBytes:
/// a larger regular file is refused by its size before it is read.
std::string read_calibration_text(const std::string& path, const std::string& name) {
  const bool use_stdin = path == "-";
  std::FILE* fp = use_stdin ? stdin : std::fopen(path.c_str(), "rb");
  if (fp == nullptr)
    fail(name, fmt::format("cannot open the calibration file: {}; check the path and its "
                           "permissions",
                           std::strerror(errno)));
  struct stat st {};
  if (!use_stdin && ::fstat(::fileno(fp), &st) == 0 && S_ISREG(st.st_mode) &&
      static_cast<std::uint64_t>(st.st_size) > kMaxFileBytes) {
    std::fclose(fp);
    fail_too_large(name, size_text(static_cast<std::uint64_t>(st.st_size)));
  }
  std::string text;
  std::array<char, 1 << 16> buffer;
  int read_errno = 0;
  bool too_large = false;
  for (;;) {
    const std::size_t n = std::fread(buffer.data(), 1, buffer.size(), fp);
    text.append(buffer.data(), n);
    if (text.size() > kMaxFileBytes) {
      too_large = true;
      break;
    }
    if (n < buffer.size()) {
      if (std::ferror(fp)) read_errno = errno;
      break;
    }
  }
  if (!use_stdin) std::fclose(fp);
  if (read_errno != 0)
    fail(name, fmt::format("cannot read the calibration file: {}; check that it is a readable "
                           "file",
                           std::strerror(read_errno)));
  if (too_large) fail_too_large(name, "more than 1 MiB");
  return text;
}

const char* sensor_name(CalibrationSensor s) {
  return s == CalibrationSensor::kAccelerometer ? "accelerometer" : "magnetometer";
}

}  // namespace

std::string calibration_range_problem(const core::Calibration<double>& c) {
  return range_problem(c);
}

CalibrationSensor sensor_of(const CalibrationRecord& record) {
  const auto it = record.extra.find("sensor");
  return it != record.extra.end() && it->is_string() && *it == "accelerometer"
             ? CalibrationSensor::kAccelerometer
             : CalibrationSensor::kMagnetometer;
}

nlohmann::json to_json(const CalibrationRecord& record) {
  return nlohmann::json(to_ordered_json(record));
}

std::string to_json_string(const CalibrationRecord& record, bool pretty) {
  const ordered_json o = to_ordered_json(record);
  if (!pretty) return dump(o);
  std::string out;
  write_pretty(out, o, 0);
  out += '\n';
  return out;
}

CalibrationRecord parse_calibration(std::string_view text, const std::string& display_name) {
  const std::string& file = display_name;
  const json root = parse_json(text, file);
  if (!root.is_object())
    fail(file, fmt::format("the file holds {}, expected a JSON object with \"format\": \"{}\"; "
                           "pass a calibration written by magcal fit",
                           describe(root), kCalibrationFormat));

  // What the file is, before anything else: a wrong file should say so, not complain of a key.
  const auto format = root.find("format");
  if (format == root.end())
    fail(file, fmt::format("no \"format\" key, expected \"format\": \"{}\"; this is not a magcal "
                           "calibration file: pass one written by magcal fit",
                           kCalibrationFormat));
  if (!format->is_string() || format->get_ref<const std::string&>() != kCalibrationFormat)
    fail(file, fmt::format("\"format\" is {}, expected \"{}\"; this is not a magcal calibration "
                           "file: pass one written by magcal fit",
                           describe(*format), kCalibrationFormat));

  const auto version = root.find("version");
  if (version == root.end())
    fail(file, fmt::format("no \"version\" key, expected \"version\": {}; {}", kCalibrationVersion,
                           kRefitHint));
  if (!version->is_number_integer())
    fail(file, fmt::format("\"version\" is {}, expected the whole number {}; {}",
                           describe(*version), kCalibrationVersion, kRefitHint));
  if (version->is_number_unsigned() ? version->get<std::uint64_t>() != kCalibrationVersion
                                    : version->get<std::int64_t>() != kCalibrationVersion) {
    const bool newer =
        version->is_number_unsigned() || version->get<std::int64_t>() > kCalibrationVersion;
    fail(file, fmt::format("unknown version {}: this magcal reads version {}; {}", version->dump(),
                           kCalibrationVersion,
                           newer ? "upgrade magcal"
                                 : "the file is damaged: write it again with "
                                   "magcal fit"));
  }

  CalibrationRecord r;
  r.calibration.model = parse_model(file, root);
  r.method = optional_string(file, root, "method", "", "");
  r.calibration.hard_iron = parse_hard_iron(file, root);
  r.calibration.soft_iron = parse_soft_iron(file, root);
  r.calibration.field_strength = parse_field_strength(file, root);
  if (const std::string why = range_problem(r.calibration); !why.empty())
    fail(file, fmt::format("{}; {}", why, kRefitHint));
  check_sensor(file, root);
  check_input(file, root);
  check_alignment(file, root);
  r.units = optional_string(file, root, "units", "", "");
  r.counts_per_gauss = parse_counts_per_gauss(file, root);
  r.frame = optional_string(file, root, "frame", "", "");
  r.quality = parse_quality(file, root);
  for (auto it = root.begin(); it != root.end(); ++it)
    if (!is_known_key(it.key())) r.extra[it.key()] = it.value();
  return r;
}

CalibrationRecord load_calibration(const std::string& path, CalibrationSensor expected) {
  const bool use_stdin = path == "-";
  const std::string name = use_stdin ? "<stdin>" : path;
  const std::string text = read_calibration_text(path, name);
  CalibrationRecord r = parse_calibration(text, name);
  if (const CalibrationSensor found = sensor_of(r); found != expected)
    fail(name,
         fmt::format("\"sensor\" is \"{}\", expected \"{}\": this is the {} calibration (from "
                     "magcal fit{}), and this command applies the {}'s; pass the {} calibration "
                     "(written by magcal fit{})",
                     sensor_name(found), sensor_name(expected), sensor_name(found),
                     found == CalibrationSensor::kAccelerometer ? " --sensor accel" : "",
                     sensor_name(expected), sensor_name(expected),
                     expected == CalibrationSensor::kAccelerometer ? " --sensor accel"
                                                                   : " without --sensor accel"));
  return r;
}

}  // namespace magcal::io
