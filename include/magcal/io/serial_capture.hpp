// magcal/io/serial_capture.hpp - a capture of what a device printed on its serial port: MotionCal
// `Raw:` lines or Adafruit `Uni:` lines among the other lines a sketch prints (a terminal
// program's log, `cat /dev/ttyACM0 > capture.txt`), read through the one line parser
// (magcal/io/stream_lines.hpp) that `magcal live` also uses.
//
// Desktop tier: throws InputError.
#pragma once

#include <string>
#include <string_view>

#include "magcal/io/log_samples.hpp"
#include "magcal/io/stream_lines.hpp"

namespace magcal::io {

/// Reads the capture at `path` ("-": standard input, named "<stdin>"): one sample per `Raw:` (or
/// `Uni:`) line, in uT (0.1 uT per `Raw:` count); the accelerometer (m/s^2) and gyroscope (rad/s)
/// of the same lines. Lines of the other kind, `Cal1:`/`Cal2:` lines and other text are skipped; a
/// malformed sample line (a line cut off where the capture started or the port dropped bytes) is
/// skipped with a warning that names its line and the count. The lines carry no times: time_s is
/// the sample's index (0, 1, 2, ...), which pairs each line's accelerometer and gyroscope with its
/// magnetometer. Throws
/// InputError when the file cannot be read or holds no sample line.
LogSamples read_serial_capture(const std::string& path, const StreamOptions& options = {});

/// The same on text in memory; `name` is the file as messages name it.
LogSamples read_serial_capture_text(std::string_view text, const std::string& name,
                                    const StreamOptions& options = {});

}  // namespace magcal::io
