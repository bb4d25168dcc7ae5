// magcal/io/ulog_reader.hpp - the PX4 ULog reader: the magnetometer, accelerometer and gyroscope
// series of a flight log (`.ulg`).
//
// Desktop tier (allocates, throws InputError). Streaming: the file is read message by message
// through a 1 MiB buffer, never whole; only the series it returns are kept.
//
// What it reads (docs/formats.md, "PX4 ULog"):
//   - the 16-byte header, the flag bits (an incompatible flag other than "data appended" is an
//     error; appended data is read after the main section), the formats (F), information (I, M),
//     parameters (P; defaults Q are checked and skipped), subscriptions (A, R), data (D), log
//     strings (L, C), sync (S) and dropout (O) messages. Any other message type is an error,
//     except a zero-filled tail (a log whose last blocks were never written), which ends it.
//   - the magnetometer from `sensor_mag` (the raw driver output in the chip's axes: mag_frame
//     "sensor"), else `vehicle_magnetometer` or `sensor_combined.magnetometer_ga` (both after
//     PX4's stored calibration CAL_MAGn_* and rotation: mag_frame "px4-body",
//     mag_already_corrected, with a warning naming the topic and the log's CAL_MAGn_XOFF/YOFF/ZOFF
//     values). Units gauss. One sample per new magnetometer time stamp (timestamp_sample where the
//     topic has it, else timestamp, plus magnetometer_timestamp_relative in sensor_combined);
//     samples with a non-finite value are skipped, and counted in a warning.
//   - the accelerometer (m/s^2) and gyroscope (rad/s) for heading: from sensor_combined (the
//     body frame; the same messages when the magnetometer is from sensor_combined too), else
//     from sensor_accel and sensor_gyro instance 0 (the chip's axes).
//   - LogSeries::time_s is seconds since the header's time stamp; byte_offsets are each sample's
//     message offset; source is "topic[instance]".
//
// Choosing the series: LogSelection::topic picks one of the three magnetometer topics and
// LogSelection::instance its multi_id. Without a topic, sensor_mag wins over the corrected topics;
// a log holding several instances of that topic (or both corrected topics and no sensor_mag) is an
// InputError of kind kAmbiguousSeries listing each series with its sample count. A topic or
// instance the log does not hold is the same error.
//
// Errors: "FILE: byte OFFSET: what was found, what was expected" (InputError kind kBadLog, line 0;
// kCannotOpen, kReadFailed, kNoData when no magnetometer topic has samples). A log cut off inside a
// message (power lost while logging) is read up to its last whole message, with a warning.
#pragma once

#include <span>
#include <string>

#include "magcal/io/log_samples.hpp"

namespace magcal::io {

/// The topics this reader takes the magnetometer from, in its default order of preference.
inline constexpr const char* kUlogMagTopics[] = {"sensor_mag", "vehicle_magnetometer",
                                                 "sensor_combined"};

/// Reads the ULog file at `path` ("-" = standard input, named "<stdin>" in messages).
LogSamples read_ulog(const std::string& path, const LogSelection& selection = {});

/// The same from bytes in memory (fuzzing, tests); `name` names the input in messages.
LogSamples read_ulog_bytes(std::span<const unsigned char> bytes, const std::string& name,
                           const LogSelection& selection = {});

}  // namespace magcal::io
