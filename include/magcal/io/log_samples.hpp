// magcal/io/log_samples.hpp - what every non-CSV reader gives back: the samples of a binary log
// (PX4 ULog, ArduPilot DataFlash) or of a serial capture (MotionCal `Raw:`, Adafruit `Uni:`
// lines), with their times, units, frame and where each came from.
//
// The input format is detected by content (detect_format), never by the file name: every front
// end (fit, apply, heading, report, the Python module, live --replay) reads through the one
// dispatch in magcal/io/read_input.hpp, which turns a LogSamples into the rows the delimited-text
// reader gives.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace magcal::io {

/// What a file holds, from its first bytes (detect_format).
enum class InputFormat {
  kDelimitedText,  ///< CSV, TSV, whitespace-separated numbers (SampleReader)
  kUlog,           ///< PX4 ULog: "ULog" 0x01 0x12 0x35, a version byte, a timestamp
  kDataflash,      ///< ArduPilot DataFlash .BIN: messages starting 0xA3 0x95, FMT first
  kSerialCapture,  ///< text with MotionCal `Raw:` or Adafruit `Uni:` lines among other lines
};

/// "csv", "ulog", "dataflash", "serial".
constexpr const char* to_string(InputFormat f) {
  switch (f) {
    case InputFormat::kDelimitedText:
      return "csv";
    case InputFormat::kUlog:
      return "ulog";
    case InputFormat::kDataflash:
      return "dataflash";
    case InputFormat::kSerialCapture:
      return "serial";
  }
  return "unknown";
}

/// A three-axis series from a log: one entry per sample, in the reader's output order (time
/// order within one topic/instance).
struct LogSeries {
  std::vector<Eigen::Vector3d> values;
  std::vector<double> time_s;               ///< seconds from the log's start, one per value
  std::vector<std::uint64_t> byte_offsets;  ///< offset of each value's message in the file
  std::string source;  ///< where it came from, e.g. "sensor_mag[0]", "MAG[1]", "Raw: lines"
};

/// The result of reading a log or a capture.
struct LogSamples {
  InputFormat format = InputFormat::kDelimitedText;
  LogSeries mag;    ///< always present (a reader throws InputError when there is none)
  LogSeries accel;  ///< empty when the log has none (or none was asked for)
  LogSeries gyro;   ///< empty when the log has none; rad/s
  /// The autopilot's own attitude estimate, for comparison: (roll, pitch, yaw) in degrees
  /// (ArduPilot ATT); empty when the log has none.
  LogSeries attitude;
  /// The unit of mag.values when the format fixes it: "gauss" (ULog), "mG" (DataFlash),
  /// "uT" (`Raw:` lines after their documented 0.1 uT per count, `Uni:` lines); nullopt when
  /// unknown. accel is in m/s^2 whenever present.
  std::optional<std::string> mag_units;
  /// The frame the magnetometer values are in when the format says so: "sensor" (PX4
  /// sensor_mag: the chip's axes), "ardupilot-body" (DataFlash MAG after COMPASS_ORIENT), ...;
  /// nullopt when unknown.
  std::optional<std::string> mag_frame;
  /// True when the values already have the autopilot's stored calibration applied (PX4
  /// vehicle_magnetometer / sensor_combined; DataFlash MAG read with its correction kept).
  bool mag_already_corrected = false;
  /// Plain-language warnings for the user (a truncated log, corrected data, the offsets the log
  /// holds), each complete: "FILE: ..." form.
  std::vector<std::string> warnings;
};

/// Which series of a log to read, when it holds several (`--topic`, `--instance` on the command
/// line). Each reader documents the names it takes; a choice the log does not hold is an
/// InputError listing what it does hold.
struct LogSelection {
  /// The topic or message name ("sensor_mag", "vehicle_magnetometer", "MAG"); "" = the reader's
  /// default order, an InputError (kind kAmbiguousSeries) where that is not unique.
  std::string topic;
  /// The instance (ULog multi_id, DataFlash instance field); nullopt = the only one there is
  /// (DataFlash: instance 0, ArduPilot's first compass, when the log holds several).
  std::optional<unsigned> instance;
  /// DataFlash: keep MAG as logged, with ArduPilot's stored calibration applied
  /// (mag_already_corrected), instead of undoing it with the log's parameters. Other formats
  /// ignore it.
  bool autopilot_corrected = false;
};

/// The format of an input from its first bytes (up to 4096 of them; fewer at a short file).
/// Anything that is neither a ULog, a DataFlash log nor a capture with `Raw:`/`Uni:` lines is
/// kDelimitedText, whose reader then says what is wrong with it.
InputFormat detect_format(std::span<const unsigned char> head);

}  // namespace magcal::io
