// magcal/io/stream_lines.hpp - the one parser of the lines a device prints on its serial port:
// MotionCal `Raw:` lines, Adafruit `Uni:` lines, CSV with a header, bare lines of 3, 6 or 9
// numbers, and the `Cal1:` / `Cal2:` lines a calibration library echoes, mixed with whatever else
// a sketch prints. Used by the serial-capture reader (magcal/io/serial_capture.hpp) and by
// `magcal live`, so that a capture file and a live port give the same samples.
//
// Desktop tier (allocates; no exceptions for bad lines: a line is classified, never thrown).
//
// Formats (docs/formats.md, "Serial captures"):
//   Raw:AX,AY,AZ,GX,GY,GZ,MX,MY,MZ   nine integers, MotionCal's counts: accelerometer 8192 per g,
//                                    gyroscope 16 per deg/s, magnetometer 10 per uT (0.1 uT per
//                                    count; MotionCal's G_PER_COUNT, DEG_PER_SEC_PER_COUNT,
//                                    UT_PER_COUNT). Samples are in uT.
//   Uni:AX,AY,AZ,GX,GY,GZ,MX,MY,MZ   nine numbers in Adafruit's unified units: m/s^2, rad/s, uT.
//   Cal1:10 numbers, Cal2:9 numbers  the calibration a device holds (accelerometer offsets,
//                                    gyroscope offsets, hard iron (uT), field (uT); the inverse
//                                    soft-iron matrix, row-major), as Adafruit's and PJRC's
//                                    calibration libraries print it.
//   a header naming the magnetometer columns (mx,my,mz, mag_x, ...), then rows of numbers
//   3 numbers: mx,my,mz;  6: ax,ay,az,mx,my,mz;  9: ax,ay,az,gx,gy,gz,mx,my,mz (MotionCal's order)
// The first sample line fixes the format: a sketch that prints both `Raw:` and `Uni:` lines for
// every sample (Adafruit's calibration example) gives each sample once, from the kind it printed
// first; lines of the other kinds are then "other" lines.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/io/axis_remap.hpp"

namespace magcal::io {

/// The format a stream's sample lines are in, fixed by its first sample line.
enum class StreamFormat {
  kUnknown,       ///< no sample line yet
  kMotionCalRaw,  ///< `Raw:` lines, 9 integers
  kAdafruitUni,   ///< `Uni:` lines, 9 numbers
  kCsvHeader,     ///< a header line naming the magnetometer columns, then rows of numbers
  kBareNumbers,   ///< lines of 3, 6 or 9 numbers (the count of the first one)
};

/// "motioncal-raw", "adafruit-uni", "csv", "numbers", "unknown".
const char* to_string(StreamFormat f);

/// What a line turned out to be.
enum class LineKind {
  kSample,     ///< a sample (StreamLine::mag, and accel / gyro where the format has them)
  kHeader,     ///< a header line naming the magnetometer columns (CSV)
  kCal1,       ///< `Cal1:` with its 10 numbers (StreamLine::cal)
  kCal2,       ///< `Cal2:` with its 9 numbers
  kBadSample,  ///< a line of the stream's format that cannot be read (StreamLine::problem)
  kOther,      ///< anything else: text the sketch prints, lines of another format, blank lines
};

struct StreamLine {
  LineKind kind = LineKind::kOther;
  Eigen::Vector3d mag = Eigen::Vector3d::Zero();  ///< in StreamLineParser::mag_units(), remapped
  std::optional<Eigen::Vector3d> accel;           ///< m/s^2 for Raw:/Uni:, else as written
  std::optional<Eigen::Vector3d> gyro;            ///< rad/s for Raw:/Uni:, else as written
  std::vector<double> cal;                        ///< kCal1 / kCal2: the numbers as printed
  /// kCal1 / kCal2: the digits after the decimal point of each number (the device's precision).
  std::vector<int> cal_decimals;
  std::string problem;  ///< kBadSample: what is wrong and what was expected
};

struct StreamOptions {
  /// "" = by the format. Otherwise three comma-separated items: header names (CSV) or 1-based
  /// field numbers (CSV and bare lines), as ReaderOptions::columns.
  std::string columns;
  AxisRemap axes;  ///< applied to the magnetometer (and to the accelerometer and gyroscope)
};

/// MotionCal's documented scales of a `Raw:` line.
inline constexpr double kRawUtPerCount = 0.1;        ///< UT_PER_COUNT
inline constexpr double kRawGPerCount = 1.0 / 8192;  ///< G_PER_COUNT
inline constexpr double kRawDpsPerCount = 1.0 / 16;  ///< DEG_PER_SEC_PER_COUNT
inline constexpr double kStandardGravity = 9.80665;  ///< m/s^2 per g

class StreamLineParser {
 public:
  /// Throws std::invalid_argument for a malformed options.columns (parse_column_list).
  explicit StreamLineParser(StreamOptions options = {});

  /// Classifies one line (its line end, "\n" or "\r\n", removed or not).
  StreamLine parse(std::string_view line);

  StreamFormat format() const { return format_; }
  /// Fields per bare line (3, 6 or 9) once the format is kBareNumbers; 0 otherwise.
  std::size_t bare_fields() const { return bare_fields_; }
  /// "uT" for `Raw:` and `Uni:` lines; nullopt where the format does not say.
  std::optional<std::string> mag_units() const;
  /// The magnetometer's column names ("Raw: mx" ..., header names, "field 7" ...).
  std::array<std::string, 3> mag_column_names() const;
  /// Forgets the format (a device that restarted may print another).
  void reset();

 private:
  StreamLine parse_tagged(std::string_view rest, StreamFormat tagged);
  StreamLine parse_cal(std::string_view rest, LineKind kind, std::size_t count);
  StreamLine parse_untagged(std::string_view line);
  void take_header(const std::vector<std::string>& header);

  StreamOptions options_;
  std::optional<std::array<std::string, 3>> columns_;
  StreamFormat format_ = StreamFormat::kUnknown;
  std::size_t bare_fields_ = 0;
  char separator_ = ',';
  std::vector<std::string> header_;
  std::array<int, 3> mag_col_{-1, -1, -1};    ///< 0-based field of each axis (CSV, bare)
  std::array<int, 3> accel_col_{-1, -1, -1};  ///< -1 = none
  std::vector<std::string_view> fields_;      ///< reused
};

}  // namespace magcal::io
