#include "magcal/io/read_input.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string_view>
#include <utility>

#include "magcal/io/dataflash_reader.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/serial_capture.hpp"
#include "magcal/io/timed_series.hpp"
#include "magcal/io/ulog_reader.hpp"

namespace magcal::io {

namespace {

constexpr std::size_t kHead = 4096;

std::string display(const std::string& path) {
  return path == "-" ? "<stdin>" : path;
}

bool iequal(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

/// A series as a TimedSeries in time order, for SeriesInterpolator.
TimedSeries timed(const LogSeries& s) {
  TimedSeries t;
  std::vector<std::size_t> order(s.values.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  if (!std::is_sorted(s.time_s.begin(), s.time_s.end()))
    std::stable_sort(order.begin(), order.end(),
                     [&](std::size_t i, std::size_t j) { return s.time_s[i] < s.time_s[j]; });
  for (const std::size_t i : order) {
    t.time.push_back(s.time_s[i]);
    t.values.push_back(s.values[i]);
  }
  return t;
}

}  // namespace

InputFormat detect_file_format(const std::string& path) {
  std::array<unsigned char, kHead> head{};
  ssize_t got = 0;
  if (path == "-") {
    struct stat st {};
    if (::fstat(STDIN_FILENO, &st) != 0 || !S_ISREG(st.st_mode)) return InputFormat::kDelimitedText;
    const off_t at = ::lseek(STDIN_FILENO, 0, SEEK_CUR);
    if (at < 0) return InputFormat::kDelimitedText;
    got = ::pread(STDIN_FILENO, head.data(), head.size(), at);  // leaves the offset as it is
  } else {
    const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return InputFormat::kDelimitedText;  // its reader says why it cannot be opened
    std::size_t n = 0;
    while (n < head.size()) {
      const ssize_t r = ::read(fd, head.data() + n, head.size() - n);
      if (r < 0 && errno == EINTR) continue;
      if (r <= 0) break;
      n += static_cast<std::size_t>(r);
    }
    ::close(fd);
    got = static_cast<ssize_t>(n);
  }
  if (got <= 0) return InputFormat::kDelimitedText;
  return detect_format(std::span<const unsigned char>(head.data(), static_cast<std::size_t>(got)));
}

// The one dispatch: one line per log format.
LogSamples read_log(const std::string& path, InputFormat format, const LogSelection& selection) {
  switch (format) {
    case InputFormat::kUlog:
      return read_ulog(path, selection);
    case InputFormat::kDataflash: {
      if (!selection.topic.empty() && !iequal(selection.topic, "MAG"))
        throw InputError(InputErrorKind::kAmbiguousSeries, display(path), 0, 0,
                         fmt::format("found the topic '{}' for an ArduPilot DataFlash log, "
                                     "expected MAG (its compass messages; choose a compass by "
                                     "its instance)",
                                     selection.topic));
      DataflashOptions o;
      if (selection.instance) o.instance = static_cast<int>(*selection.instance);
      o.autopilot_corrected = selection.autopilot_corrected;
      return std::move(read_dataflash(path, o).samples);
    }
    case InputFormat::kSerialCapture:
      return read_serial_capture(path);
    case InputFormat::kDelimitedText:
      break;
  }
  throw std::invalid_argument("read_log: delimited text is read by SampleReader");
}

// ---------------------------------------------------------------------------------------------

struct InputReader::Impl {
  std::string name;
  InputFormat format = InputFormat::kDelimitedText;
  std::optional<SampleReader> text;

  // A log, as a table: header, primary triad, optional accelerometer and gyroscope.
  std::optional<LogSamples> log;
  ReaderOptions options;
  ReaderInfo info;
  const LogSeries* rows = nullptr;  // the series whose samples are the rows
  std::optional<TimedSeries> accel_ts, gyro_ts;
  std::optional<SeriesInterpolator> accel_at, gyro_at;
  std::array<std::size_t, 3> mag_cols{}, accel_cols{};
  std::vector<std::optional<std::size_t>> extra_cols;
  std::size_t next_row = 0;
  std::vector<double> values;
  std::string text_line;

  /// The 0-based column of `item` (a header name, case-insensitive, or a 1-based number).
  std::size_t column(std::string_view item, InputErrorKind kind, const char* what) const {
    const auto& h = info.header;
    if (!item.empty() &&
        std::all_of(item.begin(), item.end(), [](char c) { return c >= '0' && c <= '9'; })) {
      std::size_t n = 0;
      for (const char c : item)
        n = std::min<std::size_t>(n * 10 + static_cast<std::size_t>(c - '0'), 1'000'000);
      if (n >= 1 && n <= h.size()) return n - 1;
    } else {
      for (std::size_t i = 0; i < h.size(); ++i)
        if (iequal(h[i], item)) return i;
    }
    std::string names;
    for (const auto& f : h) names += (names.empty() ? "" : ", ") + f;
    throw InputError(kind, name, 0, 0,
                     fmt::format("{} column '{}' is not in this log's table; expected a name or a "
                                 "1-based number of: {}",
                                 what, item, names));
  }

  void open_log(const std::string& path) {
    log = read_log(path, format, options.log);
    const bool accel_primary = options.primary == PrimarySensor::kAccelerometer;
    if (accel_primary && log->accel.values.empty())
      throw InputError(InputErrorKind::kColumnsUnknown, name, 0, 0,
                       "no accelerometer samples in this log (its reader found none)");
    rows = accel_primary ? &log->accel : &log->mag;
    auto& h = info.header;
    h = {"time_s"};
    const std::array<const char*, 3> mag = {"mag_x", "mag_y", "mag_z"},
                                     acc = {"acc_x", "acc_y", "acc_z"},
                                     gyr = {"gyro_x", "gyro_y", "gyro_z"};
    for (const char* c : accel_primary ? acc : mag) h.emplace_back(c);
    if (!accel_primary && !log->accel.values.empty()) {
      for (const char* c : acc) h.emplace_back(c);
      accel_ts.emplace(timed(log->accel));
      accel_at.emplace(*accel_ts);
    }
    if (!accel_primary && !log->gyro.values.empty()) {
      for (const char* c : gyr) h.emplace_back(c);
      gyro_ts.emplace(timed(log->gyro));
      gyro_at.emplace(*gyro_ts);
    }
    info.separator = ',';
    info.has_header = true;
    info.header_line = 0;
    info.first_data_line = 1;
    info.column_count = h.size();
    mag_cols = {1, 2, 3};
    if (!options.columns.empty()) {
      const auto items = parse_column_list(options.columns);
      for (int k = 0; k < 3; ++k)
        mag_cols[k] = column(items[k], InputErrorKind::kBadColumns, "magnetometer");
    }
    info.has_accel = false;
    if (!accel_primary && !options.accel_columns.empty()) {
      const auto items = parse_column_list(options.accel_columns);
      for (int k = 0; k < 3; ++k)
        accel_cols[k] = column(items[k], InputErrorKind::kBadAccelColumns, "accelerometer");
      info.has_accel = true;
    } else if (accel_ts) {
      accel_cols = {4, 5, 6};
      info.has_accel = true;
    }
    for (int k = 0; k < 3; ++k) {
      info.mag_columns[k] = mag_cols[k];
      info.mag_column_names[k] = h[mag_cols[k]];
      info.accel_columns[k] = accel_cols[k];
      info.accel_column_names[k] = info.has_accel ? h[accel_cols[k]] : "";
    }
    for (const ExtraColumn& x : options.extra_columns) {
      std::optional<std::size_t> at;
      if (x.index != 0) {
        if (x.index <= h.size()) at = x.index - 1;
      } else {
        for (const auto& n : x.names) {
          for (std::size_t i = 0; i < h.size() && !at; ++i)
            if (iequal(h[i], n)) at = i;
          if (at) break;
        }
      }
      if (!at && x.required)
        throw InputError(
            InputErrorKind::kMissingExtraColumn, name, 0, 0,
            fmt::format("no {} column in this log's table ({}); expected one of: "
                        "time_s",
                        x.label.empty() ? "extra" : x.label,
                        x.names.empty() ? fmt::format("column {}", x.index) : x.names.front()));
      extra_cols.push_back(at);
      info.extra_columns.push_back({at, at ? h[*at] : ""});
    }
  }

  bool next_log(Row& row) {
    if (next_row >= rows->values.size()) return false;
    const std::size_t i = next_row++;
    const double t = rows->time_s[i];
    values.assign(1, t);
    const Eigen::Vector3d& v = rows->values[i];
    values.insert(values.end(), {v.x(), v.y(), v.z()});
    if (accel_at) {
      const Eigen::Vector3d a = accel_at->at(t).value;
      values.insert(values.end(), {a.x(), a.y(), a.z()});
    }
    if (gyro_at) {
      const Eigen::Vector3d g = gyro_at->at(t).value;
      values.insert(values.end(), {g.x(), g.y(), g.z()});
    }
    const auto triad = [&](const std::array<std::size_t, 3>& c) {
      return Eigen::Vector3d(values[c[0]], values[c[1]], values[c[2]]);
    };
    row.mag = options.axes.apply(triad(mag_cols));
    row.accel = info.has_accel ? options.accel_axes.apply(triad(accel_cols))
                               : Eigen::Vector3d::Zero().eval();
    row.line = i + 1;
    row.extra.resize(extra_cols.size());
    for (std::size_t k = 0; k < extra_cols.size(); ++k)
      row.extra[k] =
          extra_cols[k] ? values[*extra_cols[k]] : std::numeric_limits<double>::quiet_NaN();
    // The shortest text that reads back as the value: as a float where the value is one (a log's
    // float fields), else as a double.
    text_line.clear();
    for (std::size_t k = 0; k < values.size(); ++k) {
      if (k > 0) text_line += ',';
      char buf[32];
      const double v = values[k];
      const auto f = static_cast<float>(v);
      const auto r = static_cast<double>(f) == v ? std::to_chars(buf, buf + sizeof buf, f)
                                                 : std::to_chars(buf, buf + sizeof buf, v);
      text_line.append(buf, r.ptr);
    }
    row.text = text_line;
    return true;
  }
};

InputReader::InputReader(const std::string& path, ReaderOptions options)
    : impl_(std::make_unique<Impl>()) {
  impl_->name = display(path);
  impl_->format = detect_file_format(path);
  if (impl_->format == InputFormat::kDelimitedText) {
    impl_->text.emplace(path, std::move(options));
    return;
  }
  impl_->options = std::move(options);
  impl_->open_log(path);
}

InputReader::~InputReader() = default;
InputReader::InputReader(InputReader&&) noexcept = default;
InputReader& InputReader::operator=(InputReader&&) noexcept = default;

bool InputReader::next(Row& row) {
  return impl_->text ? impl_->text->next(row) : impl_->next_log(row);
}

void InputReader::read_all(std::vector<Eigen::Vector3d>* mag, std::vector<Eigen::Vector3d>* accel,
                           std::vector<std::size_t>* lines, unsigned threads,
                           std::vector<std::vector<double>>* extra) {
  if (impl_->text) {
    impl_->text->read_all(mag, accel, lines, threads, extra);
    return;
  }
  if (extra != nullptr) extra->resize(impl_->extra_cols.size());
  Row row;
  while (impl_->next_log(row)) {
    mag->push_back(row.mag);
    if (accel != nullptr && impl_->info.has_accel) accel->push_back(row.accel);
    if (lines != nullptr) lines->push_back(row.line);
    if (extra != nullptr)
      for (std::size_t k = 0; k < row.extra.size(); ++k) (*extra)[k].push_back(row.extra[k]);
  }
}

const ReaderInfo& InputReader::info() const {
  return impl_->text ? impl_->text->info() : impl_->info;
}
const std::string& InputReader::name() const {
  return impl_->name;
}
InputFormat InputReader::format() const {
  return impl_->format;
}
const LogSamples* InputReader::log() const {
  return impl_->log ? &*impl_->log : nullptr;
}
const std::vector<std::string>& InputReader::warnings() const {
  static const std::vector<std::string> none;
  return impl_->log ? impl_->log->warnings : none;
}

}  // namespace magcal::io
