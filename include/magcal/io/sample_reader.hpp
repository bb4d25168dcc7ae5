// magcal/io/sample_reader.hpp - streaming reader for magnetometer (and accelerometer) samples.
//
// Desktop tier: allocates, throws (InputError for bad input, std::invalid_argument for malformed
// option strings), does file I/O. Reads CSV, TSV, semicolon- and whitespace-separated text with
// an optional preamble and header; finds the magnetometer columns by header name. The input rules
// and every error message are described in docs/formats.md.
//
// Streaming: the file is read in chunks (ReaderOptions::buffer_size, 1 MiB by default), lines are
// split in place and numbers parsed with std::from_chars; no per-row allocation once reading runs.
// read_all() reads the rest of a regular file in one go, split at line ends over several threads
// writing straight into the output, with the same rows, counts and errors as next().
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/io/input_error.hpp"

namespace magcal::io {

/// Axis remapping, as given by `--axes x,-y,-z`: the i-th item names the input axis (with its
/// sign) that becomes output axis i.
struct AxisRemap {
  std::array<int, 3> source{0, 1, 2};
  std::array<int, 3> sign{1, 1, 1};

  /// Parses "x,-y,-z" (items may carry '+' or '-', case-insensitive, spaces allowed). Throws
  /// std::invalid_argument ("--axes: expected three items like x,-y,-z each naming x, y or z
  /// once, found '...'").
  static AxisRemap parse(std::string_view spec);
  /// out[i] = sign[i] * in[source[i]].
  Eigen::Vector3d apply(const Eigen::Vector3d& in) const {
    return {sign[0] * in[source[0]], sign[1] * in[source[1]], sign[2] * in[source[2]]};
  }
  bool is_identity() const;
  /// "x,-y,-z" (the form parse() reads back).
  std::string to_string() const;
};

struct ReaderOptions {
  /// "" = detect from the header. Otherwise three comma-separated items, each a header name
  /// (case-insensitive) or a 1-based column index: "mag_x,mag_y,mag_z" or "3,4,5".
  std::string columns;
  /// The same for the accelerometer triad; "" = use it when the header names one (optional).
  std::string accel_columns;
  AxisRemap axes;        ///< Applied to the magnetometer triad.
  AxisRemap accel_axes;  ///< Applied to the accelerometer triad.
  /// When true, unreadable data rows are counted (ReaderInfo::bad_rows_skipped) and skipped
  /// instead of throwing InputError.
  bool skip_bad_rows = false;
  /// Read chunk size in bytes (the buffer grows for longer lines). Tests use tiny values.
  std::size_t buffer_size = std::size_t{1} << 20;
};

struct ReaderInfo {
  char separator = ',';  ///< ',', '\t', ';' or ' ' (runs of spaces and tabs).
  bool has_header = false;
  std::vector<std::string> header;  ///< Header fields as written (trimmed, unquoted).
  std::size_t header_line = 0;      ///< 1-based line of the header, 0 when there is none.
  std::size_t first_data_line = 0;  ///< 1-based line of the first data row.
  std::size_t column_count = 0;     ///< Fields in the first data row.
  /// Leading non-data lines skipped before the header / first data row (comment and blank lines
  /// are counted separately, wherever they are).
  std::size_t preamble_lines = 0;
  std::size_t comment_lines = 0, blank_lines = 0;
  std::size_t bad_rows_skipped = 0, first_bad_line = 0;
  std::string first_bad_message;  ///< what() of the first skipped row's error, "" when none.
  std::array<std::size_t, 3> mag_columns{};     ///< 0-based.
  std::array<std::string, 3> mag_column_names;  ///< Header names, or "column 1" etc.
  bool has_accel = false;
  std::array<std::size_t, 3> accel_columns{};     ///< 0-based, valid when has_accel.
  std::array<std::string, 3> accel_column_names;  ///< Valid when has_accel.
};

/// One data row. `accel` is valid only when ReaderInfo::has_accel (zero otherwise); `line` is
/// the 1-based line number in the input.
struct Row {
  Eigen::Vector3d mag = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();
  std::size_t line = 0;
};

class SampleReader {
 public:
  /// `path` "-" reads standard input (named "<stdin>" in messages). Throws InputError if the file
  /// cannot be opened, std::invalid_argument if options.columns / accel_columns are malformed.
  SampleReader(const std::string& path, ReaderOptions options);
  ~SampleReader();
  SampleReader(SampleReader&&) noexcept;
  SampleReader& operator=(SampleReader&&) noexcept;
  SampleReader(const SampleReader&) = delete;
  SampleReader& operator=(const SampleReader&) = delete;

  /// Reads the next data row. Returns false at the end of the input. Throws InputError on a bad
  /// row (unless skip_bad_rows; the reader may be called again after such an error), on a
  /// bad or absent header, or when the input has no data rows (such errors are final: later
  /// calls throw the same error again).
  bool next(Row& row);
  /// Reads every remaining row at once, appending its magnetometer sample to `mag`, its
  /// accelerometer sample to `accel` (when not null and ReaderInfo::has_accel) and its line to
  /// `lines` (when not null): the same rows, values, line numbers, counts and errors as calling
  /// next() until it returns false. The rest of a regular file is split at line ends and parsed
  /// on `threads` threads (0 = one per hardware thread); a line that is not a plain data row, a
  /// comment or a blank line, and everything after it, goes through next() as usual, so bad rows
  /// are reported (or skipped) exactly as there. Standard input is read row by row.
  void read_all(std::vector<Eigen::Vector3d>* mag, std::vector<Eigen::Vector3d>* accel = nullptr,
                std::vector<std::size_t>* lines = nullptr, unsigned threads = 0);
  /// Format, header and column choice; complete after the first call to next().
  const ReaderInfo& info() const;
  /// Display name used in messages: the path, or "<stdin>".
  const std::string& name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Reads every row's magnetometer sample (with options.axes applied).
std::vector<Eigen::Vector3d> read_magnetometer(const std::string& path,
                                               const ReaderOptions& options,
                                               ReaderInfo* info = nullptr);

}  // namespace magcal::io
