#include "magcal/io/stream_lines.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "header_columns.hpp"
#include "magcal/io/sample_reader.hpp"
#include "text_fields.hpp"

namespace magcal::io {

const char* to_string(StreamFormat f) {
  switch (f) {
    case StreamFormat::kUnknown:
      return "unknown";
    case StreamFormat::kMotionCalRaw:
      return "motioncal-raw";
    case StreamFormat::kAdafruitUni:
      return "adafruit-uni";
    case StreamFormat::kCsvHeader:
      return "csv";
    case StreamFormat::kBareNumbers:
      return "numbers";
  }
  return "unknown";
}

namespace {

// The line without its line end and surrounding spaces.
std::string_view clean(std::string_view line) {
  while (!line.empty() && (line.back() == '\n' || line.back() == '\r')) line.remove_suffix(1);
  return detail::trim(line);
}

bool starts_with_tag(std::string_view line, std::string_view tag) {
  return line.size() >= tag.size() && line.substr(0, tag.size()) == tag;
}

// Splits at commas and reads each field as a number; false at the first field that is not one.
bool numbers_after_tag(std::string_view rest, std::vector<std::string_view>& fields,
                       std::vector<double>* out, std::vector<int>* decimals, bool integers) {
  detail::split_fields(rest, ',', fields);
  out->clear();
  for (const auto f : fields) {
    double v = 0;
    if (detail::parse_number(f, v) != detail::NumStatus::kOk) return false;
    if (integers && v != std::floor(v)) return false;
    if (integers && f.find_first_of(".eE") != std::string_view::npos) return false;
    out->push_back(v);
    if (decimals) {
      const auto dot = f.find('.');
      decimals->push_back(dot == std::string_view::npos ? 0 : static_cast<int>(f.size() - dot - 1));
    }
  }
  return true;
}

Eigen::Vector3d triad(const std::vector<double>& v, std::size_t first, double scale) {
  return Eigen::Vector3d(v[first], v[first + 1], v[first + 2]) * scale;
}

}  // namespace

StreamLineParser::StreamLineParser(StreamOptions options) : options_(std::move(options)) {
  if (!options_.columns.empty()) columns_ = parse_column_list(options_.columns);
}

void StreamLineParser::reset() {
  format_ = StreamFormat::kUnknown;
  bare_fields_ = 0;
  header_.clear();
  mag_col_ = {-1, -1, -1};
  accel_col_ = {-1, -1, -1};
}

std::optional<std::string> StreamLineParser::mag_units() const {
  if (format_ == StreamFormat::kMotionCalRaw || format_ == StreamFormat::kAdafruitUni) return "uT";
  return std::nullopt;
}

std::array<std::string, 3> StreamLineParser::mag_column_names() const {
  switch (format_) {
    case StreamFormat::kMotionCalRaw:
      return {"Raw: mx", "Raw: my", "Raw: mz"};
    case StreamFormat::kAdafruitUni:
      return {"Uni: mx", "Uni: my", "Uni: mz"};
    case StreamFormat::kCsvHeader:
      if (mag_col_[0] >= 0)
        return {header_[static_cast<std::size_t>(mag_col_[0])],
                header_[static_cast<std::size_t>(mag_col_[1])],
                header_[static_cast<std::size_t>(mag_col_[2])]};
      break;
    case StreamFormat::kBareNumbers:
      return {fmt::format("field {}", mag_col_[0] + 1), fmt::format("field {}", mag_col_[1] + 1),
              fmt::format("field {}", mag_col_[2] + 1)};
    case StreamFormat::kUnknown:
      break;
  }
  return {"x", "y", "z"};
}

StreamLine StreamLineParser::parse(std::string_view raw_line) {
  const std::string_view line = clean(raw_line);
  if (starts_with_tag(line, "Raw:"))
    return parse_tagged(line.substr(4), StreamFormat::kMotionCalRaw);
  if (starts_with_tag(line, "Uni:"))
    return parse_tagged(line.substr(4), StreamFormat::kAdafruitUni);
  if (starts_with_tag(line, "Cal1:")) return parse_cal(line.substr(5), LineKind::kCal1, 10);
  if (starts_with_tag(line, "Cal2:")) return parse_cal(line.substr(5), LineKind::kCal2, 9);
  if (format_ == StreamFormat::kMotionCalRaw || format_ == StreamFormat::kAdafruitUni ||
      line.empty())
    return {};
  return parse_untagged(line);
}

StreamLine StreamLineParser::parse_tagged(std::string_view rest, StreamFormat tagged) {
  StreamLine out;
  if (format_ != StreamFormat::kUnknown && format_ != tagged) return out;  // the other kind
  const bool raw = tagged == StreamFormat::kMotionCalRaw;
  std::vector<double> v;
  if (!numbers_after_tag(rest, fields_, &v, nullptr, raw) || v.size() != 9) {
    out.kind = LineKind::kBadSample;
    out.problem = fmt::format(
        "expected {} nine comma-separated {} (accelerometer, gyroscope, magnetometer{}), found "
        "'{}'",
        raw ? "'Raw:' and" : "'Uni:' and", raw ? "integers" : "numbers",
        raw ? " in MotionCal's counts" : " in m/s^2, rad/s, uT", detail::snippet(rest));
    return out;
  }
  format_ = tagged;
  constexpr double kRadPerDeg = std::numbers::pi / 180.0;
  out.kind = LineKind::kSample;
  out.mag = options_.axes.apply(triad(v, 6, raw ? kRawUtPerCount : 1.0));
  out.accel = options_.axes.apply(triad(v, 0, raw ? kRawGPerCount * kStandardGravity : 1.0));
  out.gyro = options_.axes.apply(triad(v, 3, raw ? kRawDpsPerCount * kRadPerDeg : 1.0));
  return out;
}

StreamLine StreamLineParser::parse_cal(std::string_view rest, LineKind kind, std::size_t count) {
  StreamLine out;
  if (!numbers_after_tag(rest, fields_, &out.cal, &out.cal_decimals, false) ||
      out.cal.size() != count) {
    out.kind = LineKind::kOther;
    out.cal.clear();
    out.cal_decimals.clear();
    return out;
  }
  out.kind = kind;
  return out;
}

void StreamLineParser::take_header(const std::vector<std::string>& header) {
  header_ = header;
  mag_col_ = {-1, -1, -1};
  accel_col_ = {-1, -1, -1};
  // The magnetometer's triad by name, else a bare x, y, z.
  std::array<int, 3> bare{-1, -1, -1};
  for (const auto& t : detail::find_triads(header)) {
    if (!t.complete()) continue;
    if (t.sensor == detail::Sensor::kMag && mag_col_[0] < 0) mag_col_ = t.col;
    if (t.sensor == detail::Sensor::kBare && bare[0] < 0) bare = t.col;
    if (t.sensor == detail::Sensor::kAccel && accel_col_[0] < 0) accel_col_ = t.col;
  }
  if (mag_col_[0] < 0) mag_col_ = bare;
  if (columns_) {
    for (int i = 0; i < 3; ++i) {
      const std::string& item = (*columns_)[static_cast<std::size_t>(i)];
      mag_col_[static_cast<std::size_t>(i)] = -1;
      if (detail::all_digits(item)) {
        mag_col_[static_cast<std::size_t>(i)] = std::stoi(item) - 1;
        continue;
      }
      for (std::size_t c = 0; c < header.size(); ++c)
        if (detail::iequals(header[c], item))
          mag_col_[static_cast<std::size_t>(i)] = static_cast<int>(c);
    }
  }
}

StreamLine StreamLineParser::parse_untagged(std::string_view line) {
  StreamLine out;
  const char sep = detail::detect_separator(line);
  detail::split_fields(line, sep, fields_);
  std::size_t numeric = 0;
  for (const auto f : fields_) numeric += detail::is_numeric(f) ? 1 : 0;
  if (numeric < fields_.size()) {
    // A header naming the magnetometer's columns starts (or restarts) CSV.
    if (numeric > 0 || (format_ != StreamFormat::kUnknown && format_ != StreamFormat::kCsvHeader))
      return out;
    std::vector<std::string> header;
    for (const auto f : fields_) header.push_back(detail::unquote(detail::trim(f)));
    const auto saved_header = header_;
    const auto saved_mag = mag_col_, saved_accel = accel_col_;
    take_header(header);
    const bool ok =
        mag_col_[0] >= 0 && mag_col_[1] >= 0 && mag_col_[2] >= 0 &&
        static_cast<std::size_t>(std::max({mag_col_[0], mag_col_[1], mag_col_[2]})) < header.size();
    if (!ok) {
      header_ = saved_header;
      mag_col_ = saved_mag;
      accel_col_ = saved_accel;
      return out;
    }
    format_ = StreamFormat::kCsvHeader;
    separator_ = sep;
    out.kind = LineKind::kHeader;
    return out;
  }
  // A line of numbers.
  std::vector<double> v(fields_.size());
  for (std::size_t i = 0; i < fields_.size(); ++i)
    if (detail::parse_number(fields_[i], v[i]) != detail::NumStatus::kOk) {
      out.kind = format_ == StreamFormat::kUnknown ? LineKind::kOther : LineKind::kBadSample;
      out.problem =
          fmt::format("field {} ('{}') is not a finite number", i + 1, detail::snippet(fields_[i]));
      return out;
    }
  if (format_ == StreamFormat::kUnknown) {
    const std::size_t n = v.size();
    if (n != 3 && n != 6 && n != 9 && !columns_) return out;
    format_ = StreamFormat::kBareNumbers;
    bare_fields_ = n;
    separator_ = sep;
    accel_col_ = {-1, -1, -1};
    if (columns_) {
      for (int i = 0; i < 3; ++i) {
        const std::string& item = (*columns_)[static_cast<std::size_t>(i)];
        mag_col_[static_cast<std::size_t>(i)] = detail::all_digits(item) ? std::stoi(item) - 1 : -1;
      }
    } else {
      const int m = static_cast<int>(n) - 3;
      mag_col_ = {m, m + 1, m + 2};
      if (n >= 6) accel_col_ = {0, 1, 2};
    }
  }
  const int needed = std::max({mag_col_[0], mag_col_[1], mag_col_[2], accel_col_[0], accel_col_[1],
                               accel_col_[2]}) +
                     1;
  if (mag_col_[0] < 0 || mag_col_[1] < 0 || mag_col_[2] < 0 ||
      static_cast<int>(v.size()) < needed ||
      (format_ == StreamFormat::kBareNumbers && !columns_ && v.size() != bare_fields_)) {
    out.kind = LineKind::kBadSample;
    out.problem =
        format_ == StreamFormat::kBareNumbers && !columns_
            ? fmt::format("expected {} numbers, as on the first sample line, found {}",
                          bare_fields_, v.size())
            : fmt::format("expected at least {} fields (the magnetometer's columns), found {}",
                          std::max(needed, 3), v.size());
    return out;
  }
  const auto at = [&](const std::array<int, 3>& c) {
    return Eigen::Vector3d(v[static_cast<std::size_t>(c[0])], v[static_cast<std::size_t>(c[1])],
                           v[static_cast<std::size_t>(c[2])]);
  };
  out.kind = LineKind::kSample;
  out.mag = options_.axes.apply(at(mag_col_));
  if (accel_col_[0] >= 0) out.accel = options_.axes.apply(at(accel_col_));
  if (format_ == StreamFormat::kBareNumbers && bare_fields_ == 9 && !columns_)
    out.gyro = options_.axes.apply(Eigen::Vector3d(v[3], v[4], v[5]));
  return out;
}

}  // namespace magcal::io
