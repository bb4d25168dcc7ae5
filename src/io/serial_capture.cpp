#include "magcal/io/serial_capture.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iostream>
#include <iterator>

#include "magcal/io/input_error.hpp"

namespace magcal::io {

LogSamples read_serial_capture(const std::string& path, const StreamOptions& options) {
  if (path == "-") {
    std::string text((std::istreambuf_iterator<char>(std::cin)), std::istreambuf_iterator<char>());
    return read_serial_capture_text(text, "<stdin>", options);
  }
  std::ifstream in(path, std::ios::binary);
  if (!in)
    throw InputError(InputErrorKind::kCannotOpen, path, 0, 0,
                     fmt::format("cannot open: {}", std::strerror(errno)));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad())
    throw InputError(InputErrorKind::kReadFailed, path, 0, 0, "reading failed part way");
  return read_serial_capture_text(text, path, options);
}

LogSamples read_serial_capture_text(std::string_view text, const std::string& name,
                                    const StreamOptions& options) {
  StreamLineParser parser(options);
  LogSamples out;
  out.format = InputFormat::kSerialCapture;
  std::size_t bad = 0, first_bad_line = 0, line_no = 0;
  std::string first_problem;
  std::size_t pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    ++line_no;
    const StreamLine l = parser.parse(text.substr(pos, end - pos));
    if (l.kind == LineKind::kSample && (parser.format() == StreamFormat::kMotionCalRaw ||
                                        parser.format() == StreamFormat::kAdafruitUni)) {
      // No clock in the lines: the sample's index stands for its time (the accelerometer and
      // gyroscope of a line then pair with its magnetometer exactly).
      const auto index = static_cast<double>(out.mag.values.size());
      out.mag.values.push_back(l.mag);
      out.mag.time_s.push_back(index);
      out.mag.byte_offsets.push_back(pos);
      if (l.accel) {
        out.accel.values.push_back(*l.accel);
        out.accel.time_s.push_back(index);
        out.accel.byte_offsets.push_back(pos);
      }
      if (l.gyro) {
        out.gyro.values.push_back(*l.gyro);
        out.gyro.time_s.push_back(index);
        out.gyro.byte_offsets.push_back(pos);
      }
    } else if (l.kind == LineKind::kBadSample) {
      if (bad++ == 0) {
        first_bad_line = line_no;
        first_problem = l.problem;
      }
    }
    pos = end + 1;
  }
  if (out.mag.values.empty())
    throw InputError(InputErrorKind::kNoData, name, 0, 0,
                     bad > 0 ? fmt::format("no readable sample line: {} malformed, the first at "
                                           "line {}: {}",
                                           bad, first_bad_line, first_problem)
                             : "no 'Raw:' or 'Uni:' sample lines (MotionCal's and Adafruit's "
                               "serial formats); expected lines like 'Raw:-17,38,8190,0,-1,2,"
                               "-156,220,-431'");
  const char* kind = parser.format() == StreamFormat::kMotionCalRaw ? "Raw:" : "Uni:";
  out.mag.source = fmt::format("{} lines", kind);
  out.accel.source = out.mag.source;
  out.gyro.source = out.mag.source;
  out.mag_units = "uT";
  if (bad > 0)
    out.warnings.push_back(fmt::format(
        "{}: skipped {} malformed '{}' line{} (the first at line {}: {}); a capture that starts "
        "or stops mid-line has one at either end",
        name, bad, kind, bad == 1 ? "" : "s", first_bad_line, first_problem));
  return out;
}

}  // namespace magcal::io
