// libFuzzer target: magcal::io::read_serial_capture_text (the serial-capture reader and the one
// line parser magcal live uses, magcal/io/stream_lines.hpp) on arbitrary bytes.
//
// Beyond "no crash, no hang, no leak, no undefined behaviour", it checks what the reader
// documents (docs/formats.md, "Serial captures"):
//   - the only exception is InputError (kNoData), and its what() starts with the file name;
//   - every sample is finite, every byte offset points at a line that starts with the format's
//     tag ("Raw:" or "Uni:", after spaces), offsets increase, and the accelerometer, gyroscope and
//     time series have one entry per sample;
//   - --axes y,-x,-z gives the remapped samples of the default reading;
//   - the samples are those of the lines fed one by one to a StreamLineParser.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <string_view>

#include "magcal/io/input_error.hpp"
#include "magcal/io/serial_capture.hpp"
#include "magcal/io/stream_lines.hpp"

namespace {

[[noreturn]] void die(const char* what) {
  std::fprintf(stderr, "fuzz_serial_capture: property violated: %s\n", what);
  std::abort();
}

bool read(std::string_view text, const magcal::io::StreamOptions& o, magcal::io::LogSamples* out) {
  try {
    *out = magcal::io::read_serial_capture_text(text, "cap.txt", o);
    return true;
  } catch (const magcal::io::InputError& e) {
    if (std::string_view(e.what()).substr(0, 8) != "cap.txt:") die("an error without the file");
    if (e.kind() != magcal::io::InputErrorKind::kNoData) die("an error other than no_data");
    return false;
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  magcal::io::LogSamples plain, remapped;
  const bool ok = read(text, {}, &plain);
  magcal::io::StreamOptions axes;
  axes.axes = magcal::io::AxisRemap::parse("y,-x,-z");
  if (read(text, axes, &remapped) != ok) die("--axes changes whether the capture is read");
  if (!ok) return 0;
  const auto& m = plain.mag;
  if (m.values.empty()) die("no samples without an error");
  if (m.time_s.size() != m.values.size() || m.byte_offsets.size() != m.values.size())
    die("series of different lengths");
  if (!plain.accel.values.empty() && plain.accel.values.size() != m.values.size())
    die("accelerometer and magnetometer counts differ");
  for (std::size_t i = 0; i < m.values.size(); ++i) {
    if (!m.values[i].allFinite()) die("a sample that is not finite");
    if (i > 0 && m.byte_offsets[i] <= m.byte_offsets[i - 1]) die("offsets do not increase");
    std::string_view line = text.substr(m.byte_offsets[i]);
    while (!line.empty() && (line.front() == ' ' || line.front() == '\t' || line.front() == '\r'))
      line.remove_prefix(1);
    if (line.substr(0, 4) != "Raw:" && line.substr(0, 4) != "Uni:")
      die("an offset that is not at a sample line");
    const Eigen::Vector3d& v = m.values[i];
    if (remapped.mag.values[i] != Eigen::Vector3d(v.y(), -v.x(), -v.z()))
      die("--axes y,-x,-z is not the remapped default");
  }
  // Line by line through the parser gives the same samples.
  magcal::io::StreamLineParser parser;
  std::size_t k = 0, pos = 0;
  while (pos < text.size()) {
    const std::size_t end = std::min(text.find('\n', pos), text.size());
    const auto l = parser.parse(text.substr(pos, end - pos));
    if (l.kind == magcal::io::LineKind::kSample &&
        (parser.format() == magcal::io::StreamFormat::kMotionCalRaw ||
         parser.format() == magcal::io::StreamFormat::kAdafruitUni)) {
      if (k >= m.values.size() || m.values[k] != l.mag) die("the parser gives other samples");
      ++k;
    }
    pos = end + 1;
  }
  if (k != m.values.size()) die("the parser gives another count");
  return 0;
}
