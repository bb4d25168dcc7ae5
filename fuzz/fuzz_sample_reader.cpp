// libFuzzer target: magcal::io::SampleReader on arbitrary bytes, under several option sets.
//
// Beyond "no crash, no hang, no leak, no undefined behaviour", it checks properties the reader
// documents (docs/formats.md), so that a wrong answer is a finding too:
//   - the only exception for bad input is InputError, and its what() starts with the file name;
//   - every row returned has finite magnetometer (and accelerometer) values and increasing lines;
//   - the chunk size does not change the result: a 64 KiB buffer and a 7-byte buffer give the same
//     rows and the same error (lines straddling chunks are split the same way);
//   - --axes y,-x,-z returns the remapped rows of the default reading, and the same error;
//   - --skip-bad-rows returns a subsequence of lines of at least the default's rows;
//   - extra columns (by name and by number, present or not) change no row and no error, and every
//     row carries one value for each.
// The input reaches the reader as a file: a memfd opened through /proc/self/fd, so that nothing
// touches the disk.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"

#include "memfd_input.hpp"

namespace {

using magcal::fuzz::input_path;
using magcal::fuzz::set_input;

struct Outcome {
  std::vector<magcal::io::Row> rows;
  std::string error;  // what() of the final InputError, "" when the input was read to the end
};

[[noreturn]] void die(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_sample_reader: property violated: %s\n%s\n", what, detail.c_str());
  std::abort();
}

Outcome read_all(const magcal::io::ReaderOptions& options) {
  Outcome out;
  const std::string& path = input_path();
  try {
    magcal::io::SampleReader reader(path, options);
    magcal::io::Row row;
    std::size_t last_line = 0;
    for (int guard = 0;; ++guard) {
      if (!reader.next(row)) break;
      if (!row.mag.allFinite() || !row.accel.allFinite())
        die("a row with a non-finite value", std::to_string(row.line));
      if (row.line <= last_line) die("row lines do not increase", std::to_string(row.line));
      last_line = row.line;
      out.rows.push_back(row);
      if (guard > 10'000'000) die("more rows than the input can hold", "");
    }
  } catch (const magcal::io::InputError& e) {
    out.error = e.what();
    if (out.error.rfind(path, 0) != 0) die("an error that does not name the file", out.error);
  }
  return out;
}

void same(const Outcome& a, const Outcome& b, const char* what, bool remap) {
  if (a.error != b.error) die(what, "errors differ:\n  " + a.error + "\n  " + b.error);
  if (a.rows.size() != b.rows.size())
    die(what, "row counts differ: " + std::to_string(a.rows.size()) + " and " +
                  std::to_string(b.rows.size()));
  for (std::size_t i = 0; i < a.rows.size(); ++i) {
    const auto& r = a.rows[i];
    const Eigen::Vector3d m = remap ? Eigen::Vector3d(r.mag.y(), -r.mag.x(), -r.mag.z()) : r.mag;
    // Bitwise equality except for the sign of zero, which the remap may flip.
    if (r.line != b.rows[i].line || !(m.array() == b.rows[i].mag.array()).all() ||
        !(r.accel.array() == b.rows[i].accel.array()).all())
      die(what, "row " + std::to_string(i) + " differs (line " + std::to_string(r.line) + ")");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  set_input(data, size);
  using magcal::io::ReaderOptions;

  // Buffers far below the default 1 MiB keep an execution fast (a fresh 1 MiB buffer per
  // reader costs more than parsing the input); 64 KiB holds any input of -max_len=65536, the
  // others make lines straddle chunks and the buffer grow.
  ReaderOptions base;
  base.buffer_size = std::size_t{1} << 16;
  const Outcome plain = read_all(base);

  ReaderOptions tiny = base;
  tiny.buffer_size = 7;
  same(plain, read_all(tiny), "a 7-byte buffer changes the result", false);

  ReaderOptions remap = base;
  remap.axes = magcal::io::AxisRemap::parse("y,-x,-z");
  same(plain, read_all(remap), "--axes y,-x,-z is not the remapped default", true);

  ReaderOptions extra = base;
  extra.buffer_size = 16;
  extra.extra_columns.resize(3);
  extra.extra_columns[0].names = {"time", "t"};
  extra.extra_columns[1].index = 2;
  extra.extra_columns[2].index = 9;
  const Outcome with_extra = read_all(extra);
  same(plain, with_extra, "extra columns change the result", false);
  for (const auto& row : with_extra.rows)
    if (row.extra.size() != 3) die("a row without its extra values", std::to_string(row.line));

  ReaderOptions skip = base;
  skip.skip_bad_rows = true;
  skip.buffer_size = 64;
  const Outcome skipped = read_all(skip);
  // Skipping bad rows never loses a row the default returned before its first error.
  if (skipped.rows.size() < plain.rows.size() && skipped.error.empty())
    die("--skip-bad-rows returned fewer rows", std::to_string(skipped.rows.size()));
  for (std::size_t i = 0; i < plain.rows.size() && i < skipped.rows.size(); ++i)
    if (plain.rows[i].line != skipped.rows[i].line ||
        !(plain.rows[i].mag.array() == skipped.rows[i].mag.array()).all())
      die("--skip-bad-rows changed a good row", std::to_string(plain.rows[i].line));

  for (const char* columns : {"1,2,3", "3,1,2", "mx,my,mz", "mag_x,2,z"}) {
    ReaderOptions c = base;
    c.buffer_size = 512;
    c.columns = columns;
    c.accel_columns = columns[0] == '1' ? "4,5,6" : "";
    c.skip_bad_rows = columns[0] == '3';
    (void)read_all(c);
  }
  return 0;
}
