// magcal/io/read_input.hpp - the one place every front end reads an input through: the format
// is detected by content (detect_format) and the input read by its reader, delimited text by
// SampleReader, a log by its log reader.
//
// Desktop tier. InputReader has SampleReader's interface (next, read_all, info, name), so that a
// front end reads `magcal fit flight.ulg` as it reads a CSV file. A log is read whole at the start
// (streaming, message by message: only its series are kept) and served as the rows of a virtual
// table with a header, one row per magnetometer sample:
//
//     time_s, mag_x, mag_y, mag_z[, acc_x, acc_y, acc_z][, gyro_x, gyro_y, gyro_z]
//
// time_s is seconds from the log's start; the accelerometer and gyroscope are interpolated
// linearly to each magnetometer time (the nearest end's value outside their span). Row::line is
// the 1-based sample number, Row::text the row as CSV (for --keep-columns), ReaderOptions::columns,
// accel_columns and extra_columns name columns of this table, and the axis remaps apply as for a
// file. With ReaderOptions::primary kAccelerometer the rows are the accelerometer's samples
// instead (time_s, acc_x, acc_y, acc_z).
//
// Standard input ("-") is detected when it is a regular file (a redirect); a pipe is read as
// delimited text.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "magcal/io/log_samples.hpp"
#include "magcal/io/sample_reader.hpp"

namespace magcal::io {

/// The format of the file at `path` from its first bytes ("-": standard input when it is a
/// regular file, else kDelimitedText). kDelimitedText when it cannot be opened or read: the
/// delimited-text reader then reports that as it always has.
InputFormat detect_file_format(const std::string& path);

/// Reads the log at `path` by its format's reader (kDelimitedText is std::invalid_argument).
/// Throws InputError (kUnsupportedFormat for a format this build cannot read yet).
LogSamples read_log(const std::string& path, InputFormat format, const LogSelection& selection);

class InputReader {
 public:
  /// Detects the format of `path` ("-" = standard input) and opens it. Throws as SampleReader
  /// does, and InputError from a log reader (the whole log is read here).
  InputReader(const std::string& path, ReaderOptions options);
  ~InputReader();
  InputReader(InputReader&&) noexcept;
  InputReader& operator=(InputReader&&) noexcept;
  InputReader(const InputReader&) = delete;
  InputReader& operator=(const InputReader&) = delete;

  /// As SampleReader::next.
  bool next(Row& row);
  /// As SampleReader::read_all (a log is read row by row; `threads` then does not matter).
  void read_all(std::vector<Eigen::Vector3d>* mag, std::vector<Eigen::Vector3d>* accel = nullptr,
                std::vector<std::size_t>* lines = nullptr, unsigned threads = 0,
                std::vector<std::vector<double>>* extra = nullptr);
  /// As SampleReader::info; for a log, the virtual table's header and columns (complete at once).
  const ReaderInfo& info() const;
  /// The input as messages name it: the path, or "<stdin>".
  const std::string& name() const;

  InputFormat format() const;
  /// The log as its reader returned it (series, units, frame, warnings); nullptr for text.
  const LogSamples* log() const;
  /// The reader's warnings for the user, each a complete "FILE: ..." sentence (empty for text).
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace magcal::io
