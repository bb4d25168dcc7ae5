#include "load_samples.hpp"

#include <algorithm>
#include <limits>
#include <numeric>
#include <utility>

#include <fmt/format.h>

#include "magcal/io/bounded_samples.hpp"

namespace magcal::cli {

void print_input_warnings(std::string_view command, const io::InputReader& reader, bool quiet) {
  const io::LogSamples* log = reader.log();
  if (log == nullptr) return;
  if (!quiet)
    fmt::print(stderr, "magcal {}: note: {} is a {}: magnetometer {} ({} samples, {}, {} frame)\n",
               command, reader.name(),
               log->format == io::InputFormat::kUlog ? "PX4 ULog" : io::to_string(log->format),
               log->mag.source, log->mag.values.size(), log->mag_units.value_or("unit unknown"),
               log->mag_frame.value_or("unknown"));
  for (const std::string& w : log->warnings)
    fmt::print(stderr, "magcal {}: warning: {}\n", command, w);
}

std::optional<std::string> format_units(io::InputFormat format) {
  switch (format) {
    case io::InputFormat::kUlog:
      return "gauss";
    case io::InputFormat::kDataflash:
      return "mG";
    case io::InputFormat::kSerialCapture:
      return "uT";
    case io::InputFormat::kDelimitedText:
      break;
  }
  return std::nullopt;
}

void record_log_units(const io::InputReader& reader, io::CalibrationRecord* rec) {
  const io::LogSamples* log = reader.log();
  if (log == nullptr) return;
  if (log->mag_units) rec->units = *log->mag_units;
  if (log->mag_frame) rec->frame = *log->mag_frame;
}

namespace {

/// What a log adds to the samples: format, unit, frame, gyroscope, times.
void take_log_info(const io::InputReader& reader, LoadedSamples* out) {
  out->format = reader.format();
  const io::LogSamples* log = reader.log();
  if (log == nullptr) return;
  out->units = log->mag_units;
  out->frame = log->mag_frame;
  out->gyro = log->gyro;
  out->time_s = log->mag.time_s;
}

}  // namespace

LoadedSamples load_samples(const std::string& path, io::ReaderOptions options,
                           std::vector<io::ExtraColumn> extra, std::string_view command,
                           bool quiet) {
  options.extra_columns = std::move(extra);
  io::InputReader reader(path, std::move(options));
  print_input_warnings(command, reader, quiet);
  LoadedSamples out;
  reader.read_all(&out.mag, &out.accel, &out.lines, 0, &out.extra);
  out.info = reader.info();
  out.name = reader.name();
  take_log_info(reader, &out);
  return out;
}

namespace {

/// `v` reordered so that element k is the old v[order[k]].
template <typename T>
void permute(std::vector<T>* v, const std::vector<std::size_t>& order) {
  if (v->empty()) return;
  std::vector<T> out;
  out.reserve(order.size());
  for (const std::size_t i : order) out.push_back(std::move((*v)[i]));
  *v = std::move(out);
}

/// Stores a row's values at `slot` (a new one at the end, or one being replaced).
template <typename T>
void put(std::vector<T>* v, std::size_t slot, T value) {
  if (slot == v->size())
    v->push_back(std::move(value));
  else
    (*v)[slot] = std::move(value);
}

}  // namespace

BoundedLoad load_samples_bounded(const std::string& path, io::ReaderOptions options,
                                 std::vector<io::ExtraColumn> extra, std::size_t max_samples,
                                 const std::function<void(const Eigen::Vector3d&)>& each_row,
                                 std::string_view command, bool quiet) {
  const std::size_t n_extra = extra.size();
  options.extra_columns = std::move(extra);
  io::InputReader reader(path, std::move(options));
  print_input_warnings(command, reader, quiet);
  io::BoundedSampleSet set(max_samples);
  BoundedLoad out;
  LoadedSamples& s = out.samples;
  s.extra.resize(n_extra);
  io::Row row;
  while (reader.next(row)) {
    if (each_row) each_row(row.mag);
    const std::size_t slot = set.add(row.mag);
    if (slot == io::BoundedSampleSet::kNotKept) continue;
    put(&s.accel, slot, row.accel);
    put(&s.lines, slot, row.line);
    for (std::size_t k = 0; k < n_extra; ++k)
      put(&s.extra[k], slot,
          k < row.extra.size() ? row.extra[k] : std::numeric_limits<double>::quiet_NaN());
  }
  s.info = reader.info();
  s.name = reader.name();
  take_log_info(reader, &s);
  out.rows_read = set.seen();
  out.thinned = set.thinned();
  out.rows = set.rows();
  s.mag = std::move(set.samples());
  if (!s.info.has_accel) s.accel.clear();
  // Back into input order (a thinned set fills its slots in any order).
  std::vector<std::size_t> order(s.mag.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(),
            [&](std::size_t i, std::size_t j) { return out.rows[i] < out.rows[j]; });
  permute(&s.mag, order);
  permute(&s.accel, order);
  permute(&s.lines, order);
  for (auto& e : s.extra) permute(&e, order);
  permute(&out.rows, order);
  return out;
}

}  // namespace magcal::cli
