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
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/io/axis_remap.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/log_samples.hpp"

namespace magcal::io {

/// An extra numeric column to read with every row, besides the sensor triads: a time stamp, a
/// gyroscope axis, a reference heading. Its fields are read leniently: a field that is not a
/// finite number (text, empty, missing because the row is short, "nan", "inf", out of range)
/// reads as NaN, never as a bad row.
struct ExtraColumn {
  /// Header names to look for, tried in order, each compared case-insensitively with every header
  /// field (the first field with the first name found wins). Unused when `index` is not 0.
  std::vector<std::string> names;
  /// 1-based column number; 0 = find it by `names` (a file without a header has no names).
  std::size_t index = 0;
  /// Whether a file without it is an error (InputError, kind kMissingExtraColumn) rather than
  /// read with the column reported absent (ReaderInfo::extra_columns) and NaN values.
  bool required = false;
  /// What the column holds, for messages ("time", "truth heading"); "" = "extra".
  std::string label;
};

/// The sensor of a file's primary triad (ReaderOptions::primary).
enum class PrimarySensor { kMagnetometer, kAccelerometer };

struct ReaderOptions {
  /// "" = detect from the header. Otherwise three comma-separated items, each a header name
  /// (case-insensitive) or a 1-based column index: "mag_x,mag_y,mag_z" or "3,4,5".
  std::string columns;
  /// The sensor `columns` (Row::mag, ReaderInfo::mag_columns: the primary triad) stands for, and
  /// the header names it is found by: the magnetometer (mx, mag_x, ..., else bare x, y, z), or
  /// the accelerometer for a file that holds only one (ax, acc_x, ..., else bare x, y, z; its
  /// messages then say "accelerometer", and the secondary triad, accel_columns, is not read).
  PrimarySensor primary = PrimarySensor::kMagnetometer;
  /// The same for the accelerometer triad; "" = use it when the header names one (optional).
  std::string accel_columns;
  AxisRemap axes;        ///< Applied to the magnetometer triad.
  AxisRemap accel_axes;  ///< Applied to the accelerometer triad.
  /// When true, unreadable data rows are counted (ReaderInfo::bad_rows_skipped) and skipped
  /// instead of throwing InputError.
  bool skip_bad_rows = false;
  /// Extra numeric columns to read with each row (Row::extra, in this order).
  std::vector<ExtraColumn> extra_columns;
  /// Read chunk size in bytes (the buffer grows for longer lines). Tests use tiny values.
  std::size_t buffer_size = std::size_t{1} << 20;
  /// For a log read through InputReader (magcal/io/read_input.hpp): which topic and instance.
  /// SampleReader does not use it.
  LogSelection log;
};

/// Where a requested extra column was found.
struct ExtraColumnInfo {
  std::optional<std::size_t> column;  ///< 0-based; nullopt when the file has no such column
  std::string name;  ///< the header name, "column N" without a header, "" when absent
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
  /// One per ReaderOptions::extra_columns, in order.
  std::vector<ExtraColumnInfo> extra_columns;
};

/// One data row. `accel` is valid only when ReaderInfo::has_accel (zero otherwise); `line` is
/// the 1-based line number in the input.
struct Row {
  Eigen::Vector3d mag = Eigen::Vector3d::Zero();
  Eigen::Vector3d accel = Eigen::Vector3d::Zero();
  std::size_t line = 0;
  /// The row's line as read (without its line end), valid until the next call of next():
  /// split_row_fields() splits it into the file's fields.
  std::string_view text;
  /// One value per ReaderOptions::extra_columns: the field's number, NaN when the column is absent
  /// or its field is not a finite number. Its storage is reused from row to row.
  std::vector<double> extra;
};

class SampleReader {
 public:
  /// `path` "-" reads standard input (named "<stdin>" in messages). Throws InputError if the file
  /// cannot be opened, std::invalid_argument if options.columns / accel_columns are malformed
  /// (see parse_column_list).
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
  /// `extra` (when not null) is resized to one vector per ReaderOptions::extra_columns, and each
  /// gets every row's Row::extra value for its column appended.
  void read_all(std::vector<Eigen::Vector3d>* mag, std::vector<Eigen::Vector3d>* accel = nullptr,
                std::vector<std::size_t>* lines = nullptr, unsigned threads = 0,
                std::vector<std::vector<double>>* extra = nullptr);
  /// Format, header and column choice; complete after the first call to next().
  const ReaderInfo& info() const;
  /// Display name used in messages: the path, or "<stdin>".
  const std::string& name() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Splits a column list as ReaderOptions::columns and accel_columns take it, "mag_x,mag_y,mag_z" or
/// "3,4,5", into its three trimmed items. Throws std::invalid_argument ("expected three
/// comma-separated column names or 1-based column numbers, like mag_x,mag_y,mag_z or 3,4,5, found
/// '...'"), also when an item is given twice ("1,1,1", "mx,mx,mz"); the message names no option, so
/// that a caller can check a list before reading and put the name of its own option in front.
std::array<std::string, 3> parse_column_list(std::string_view spec);

/// Splits a data row's line (Row::text) into its fields as the reader does for a file with this
/// separator (ReaderInfo::separator): ',', '\t' or ';' (each field trimmed of spaces and tabs,
/// one trailing separator tolerated) or ' ' (runs of spaces and tabs); a quoted field keeps its
/// quotes and may hold the separator. The fields point into `line`.
void split_row_fields(std::string_view line, char separator, std::vector<std::string_view>& fields);

/// Reads every row's magnetometer sample (with options.axes applied).
std::vector<Eigen::Vector3d> read_magnetometer(const std::string& path,
                                               const ReaderOptions& options,
                                               ReaderInfo* info = nullptr);

}  // namespace magcal::io
