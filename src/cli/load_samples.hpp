// Reading a sample file into memory with what a report needs beyond the magnetometer triad: the
// accelerometer (when the file has one), each sample's input line, and extra numeric columns (a
// time column, a truth heading column) read by the reader with the rows.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <functional>
#include <string>
#include <vector>

#include <optional>
#include <string_view>

#include "magcal/io/calibration_json.hpp"
#include "magcal/io/log_samples.hpp"
#include "magcal/io/read_input.hpp"
#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

struct LoadedSamples {
  std::vector<Eigen::Vector3d> mag;    ///< options.axes applied, input units
  std::vector<Eigen::Vector3d> accel;  ///< one per sample when info.has_accel, else empty
  std::vector<std::size_t> lines;      ///< 1-based input line of each sample
  /// One per requested extra column (info.extra_columns says where each was found), a value per
  /// sample: NaN where the column is absent or its field is not a number.
  std::vector<std::vector<double>> extra;
  io::ReaderInfo info;
  std::string name;  ///< the input as messages name it ("<stdin>" for standard input)
  io::InputFormat format = io::InputFormat::kDelimitedText;
  /// The magnetometer's unit and frame when the format fixes them (a log: io::LogSamples).
  std::optional<std::string> units, frame;
  /// A log's series as read, before any selection (empty for delimited text): the gyroscope
  /// (rad/s) and each magnetometer sample's time in seconds.
  io::LogSeries gyro;
  std::vector<double> time_s;
};

/// Prints a log reader's warnings on standard error ("magcal COMMAND: warning: ..."), and unless
/// `quiet` a note of what was read from a log (topic, unit, frame).
void print_input_warnings(std::string_view command, const io::InputReader& reader, bool quiet);

/// The magnetometer's unit a format fixes, known from the first bytes before the input is read:
/// "gauss" (ULog), "mG" (DataFlash), "uT" (a `Raw:`/`Uni:` capture), as the readers give it in
/// io::LogSamples::mag_units; nullopt for delimited text.
std::optional<std::string> format_units(io::InputFormat format);

/// The unit and frame a log reader gave (io::LogSamples::mag_units, mag_frame), written into the
/// calibration record; nothing for delimited text, which says neither.
void record_log_units(const io::InputReader& reader, io::CalibrationRecord* rec);

/// Reads every row of `path` ("-" = standard input, any format io::InputReader reads), with the
/// extra columns `extra` (in place of options.extra_columns); prints the reader's warnings. Throws
/// io::InputError for bad input and std::invalid_argument for malformed options, as
/// io::SampleReader does.
LoadedSamples load_samples(const std::string& path, io::ReaderOptions options,
                           std::vector<io::ExtraColumn> extra = {},
                           std::string_view command = "report", bool quiet = false);

/// load_samples in bounded memory (`magcal report --max-samples N`, as `magcal fit` has it):
/// the magnetometer samples go through an io::BoundedSampleSet of capacity max_samples (every row
/// while there are at most that many, then a coverage-balanced selection), and the accelerometer
/// sample, line and extra values of each kept row are kept with it. The result is in input
/// order. `each_row` (when set) sees every row's magnetometer sample (a streaming fit).
struct BoundedLoad {
  LoadedSamples samples;
  std::vector<std::size_t> rows;  ///< 1-based sample row of each kept sample
  std::size_t rows_read = 0;
  bool thinned = false;  ///< more rows than max_samples: samples is a selection
};
BoundedLoad load_samples_bounded(const std::string& path, io::ReaderOptions options,
                                 std::vector<io::ExtraColumn> extra, std::size_t max_samples,
                                 const std::function<void(const Eigen::Vector3d&)>& each_row = {},
                                 std::string_view command = "report", bool quiet = false);

}  // namespace magcal::cli
