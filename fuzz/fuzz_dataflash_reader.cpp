// libFuzzer target: magcal::io::read_dataflash on arbitrary bytes.
//
// Beyond "no crash, no hang, no leak, no undefined behaviour", it checks properties the reader
// documents (docs/formats.md, "ArduPilot DataFlash"), so that a wrong answer is a finding too:
//   - the only exception for bad input is InputError, and its what() starts with the file name;
//   - every series holds finite values and times, one time and one byte offset per value, the
//   offsets
//     increasing and inside the bytes read; the skipped bytes are no more than the bytes read;
//   - the read buffer's size does not change the result: 512 bytes (messages straddle refills)
//     and 64 KiB give the same samples, warnings and error;
//   - keeping ArduPilot's correction reads the same MAG messages (the same byte offsets) whenever
//     undoing it succeeds and leaves no value out.
// The input reaches the reader as a file: a memfd opened through /proc/self/fd.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "magcal/io/dataflash_reader.hpp"
#include "magcal/io/input_error.hpp"

#include "memfd_input.hpp"

namespace {

using magcal::fuzz::input_path;
using magcal::fuzz::set_input;

struct Outcome {
  magcal::io::DataflashLog log;
  std::string error;  // what() of the InputError, "" when the log was read
};

[[noreturn]] void die(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_dataflash_reader: property violated: %s\n%s\n", what, detail.c_str());
  std::abort();
}

void check_series(const magcal::io::LogSeries& s, std::uint64_t bytes_read, const char* name) {
  if (s.time_s.size() != s.values.size() || s.byte_offsets.size() != s.values.size())
    die("a series without one time and one offset per value", name);
  for (std::size_t i = 0; i < s.values.size(); ++i) {
    if (!s.values[i].allFinite() || !std::isfinite(s.time_s[i]))
      die("a value or a time that is not finite", name);
    if (s.byte_offsets[i] + 3 > bytes_read) die("an offset outside the bytes read", name);
    if (i > 0 && s.byte_offsets[i] <= s.byte_offsets[i - 1]) die("offsets do not increase", name);
  }
}

Outcome read(const magcal::io::DataflashOptions& options) {
  Outcome out;
  const std::string& path = input_path();
  try {
    out.log = magcal::io::read_dataflash(path, options);
  } catch (const magcal::io::InputError& e) {
    out.error = e.what();
    if (out.error.rfind(path, 0) != 0) die("an error that does not name the file", out.error);
    return out;
  }
  const auto& s = out.log.samples;
  if (s.mag.values.empty()) die("a log read without MAG samples", "");
  if (out.log.bytes_skipped > out.log.bytes_read) die("more bytes skipped than read", "");
  check_series(s.mag, out.log.bytes_read, "mag");
  check_series(s.accel, out.log.bytes_read, "accel");
  check_series(s.gyro, out.log.bytes_read, "gyro");
  check_series(s.attitude, out.log.bytes_read, "attitude");
  return out;
}

bool left_out_values(const Outcome& o) {
  for (const auto& w : o.log.samples.warnings)
    if (w.find("not finite numbers") != std::string::npos) return true;
  return false;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  set_input(data, size);
  magcal::io::DataflashOptions base;
  base.buffer_size = std::size_t{1} << 16;
  const Outcome plain = read(base);

  magcal::io::DataflashOptions small = base;
  small.buffer_size = 512;
  const Outcome chunked = read(small);
  if (plain.error != chunked.error)
    die("a 512-byte buffer changes the error", plain.error + "\n" + chunked.error);
  if (plain.error.empty()) {
    const auto& a = plain.log.samples;
    const auto& b = chunked.log.samples;
    if (a.warnings != b.warnings) die("a 512-byte buffer changes the warnings", "");
    if (a.mag.byte_offsets != b.mag.byte_offsets || a.mag.values != b.mag.values ||
        a.accel.values != b.accel.values || a.attitude.values != b.attitude.values)
      die("a 512-byte buffer changes the samples", "");
  }

  magcal::io::DataflashOptions keep = base;
  keep.autopilot_corrected = true;
  const Outcome kept = read(keep);
  if (plain.error.empty() && !left_out_values(plain) && !left_out_values(kept) &&
      kept.log.samples.mag.byte_offsets != plain.log.samples.mag.byte_offsets)
    die("keeping the correction reads other MAG messages", "");

  magcal::io::DataflashOptions other = base;
  other.instance = 1;
  (void)read(other);
  return 0;
}
