// libFuzzer target: magcal::io::read_ulog on arbitrary bytes.
//
// Beyond "no crash, no hang, no leak, no undefined behaviour", it checks properties the reader
// documents (magcal/io/ulog_reader.hpp), so that a wrong answer is a finding too:
//   - the only exception for bad input is InputError, and its what() starts with the file name;
//   - every series has one time and one byte offset per value, finite values, and strictly
//     increasing offsets inside the input (each sample comes from its own message);
//   - reading the bytes from a file (through the 1 MiB buffer, refilled) and from memory gives
//     the same samples, warnings and error;
//   - a successful read, repeated with its series' topic and instance chosen explicitly, gives
//     the same magnetometer series.
// The input reaches the file reader as a memfd opened through /proc/self/fd, so that nothing
// touches the disk.
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <span>
#include <string>
#include <vector>

#include "magcal/io/input_error.hpp"
#include "magcal/io/ulog_reader.hpp"

#include "memfd_input.hpp"

namespace {

using magcal::fuzz::input_path;
using magcal::fuzz::set_input;

struct Outcome {
  magcal::io::LogSamples samples;
  std::string error;  // what() of the InputError, "" when the log was read
};

[[noreturn]] void die(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_ulog_reader: property violated: %s\n%s\n", what, detail.c_str());
  std::abort();
}

void check_series(const magcal::io::LogSeries& s, std::size_t size, const char* which) {
  if (s.time_s.size() != s.values.size() || s.byte_offsets.size() != s.values.size())
    die("a series without one time and one offset per value", which);
  for (std::size_t i = 0; i < s.values.size(); ++i) {
    if (!s.values[i].allFinite()) die("a non-finite value", which);
    if (s.byte_offsets[i] < 16 || s.byte_offsets[i] >= size)
      die("an offset outside the input", which);
    if (i > 0 && s.byte_offsets[i] <= s.byte_offsets[i - 1])
      die("offsets that do not increase", which);
  }
}

template <typename Read>
Outcome attempt(const std::string& name, Read read) {
  Outcome out;
  try {
    out.samples = read();
  } catch (const magcal::io::InputError& e) {
    out.error = e.what();
    if (out.error.rfind(name, 0) != 0) die("an error that does not name the file", out.error);
  }
  return out;
}

bool same_series(const magcal::io::LogSeries& a, const magcal::io::LogSeries& b) {
  return a.values == b.values && a.time_s == b.time_s && a.byte_offsets == b.byte_offsets &&
         a.source == b.source;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  set_input(data, size);
  const std::string& path = input_path();
  const std::span<const unsigned char> bytes(data, size);
  const Outcome mem = attempt(path, [&] { return magcal::io::read_ulog_bytes(bytes, path); });
  const Outcome file = attempt(path, [&] { return magcal::io::read_ulog(path); });
  if (mem.error != file.error) die("file and memory reads differ", mem.error + "\n" + file.error);
  if (!mem.error.empty()) return 0;
  const auto& s = mem.samples;
  if (s.mag.values.empty()) die("a read without magnetometer samples", "");
  check_series(s.mag, size, "mag");
  check_series(s.accel, size, "accel");
  check_series(s.gyro, size, "gyro");
  if (!same_series(s.mag, file.samples.mag) || !same_series(s.accel, file.samples.accel) ||
      !same_series(s.gyro, file.samples.gyro) || s.warnings != file.samples.warnings)
    die("file and memory reads differ", s.mag.source);
  // The same series, chosen explicitly: "topic[instance]".
  const std::string& src = s.mag.source;
  const std::size_t bracket = src.find('[');
  if (bracket == std::string::npos) die("a source without its instance", src);
  magcal::io::LogSelection sel;
  sel.topic = src.substr(0, bracket);
  sel.instance = static_cast<unsigned>(std::stoul(src.substr(bracket + 1)));
  const Outcome chosen =
      attempt(path, [&] { return magcal::io::read_ulog_bytes(bytes, path, sel); });
  if (!chosen.error.empty() || !same_series(chosen.samples.mag, s.mag))
    die("choosing the default series explicitly changes it", src + ": " + chosen.error);
  return 0;
}
