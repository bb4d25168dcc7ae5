// Internal to magcal::io: SampleReader's state, shared by the row reader (sample_reader.cpp) and
// the parallel bulk reader (bulk_reader_posix.cpp).
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdio>
#include <limits>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "header_columns.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"
#include "row_parser.hpp"

namespace magcal::io {

struct SampleReader::Impl {
  std::string name;
  ReaderOptions options;
  ReaderInfo info;
  std::FILE* fp = nullptr;
  bool owns_fp = false;

  // Chunk buffer: [begin, end) not yet consumed.
  std::vector<char> buf;
  std::size_t begin = 0, end = 0;
  bool eof = false;
  std::size_t line_no = 0;

  enum class State { kDetect, kData, kDone, kFailed } state = State::kDetect;
  std::optional<InputError> failure;

  detail::ColumnOptions columns;         // the column options, lists split
  detail::RowPlan plan;                  // complete once detection found the first data row
  std::vector<double> extra_values;      // the row being parsed: one per distinct extra column
  std::vector<std::string_view> fields;  // scratch for detection and error reports
  std::size_t cur_line = 0;              // line of the row being parsed
  std::string first_row_copy;            // first data row, when it had to wait for the next
  std::string_view pending;              // a line read ahead during detection (in buf)
  std::size_t pending_line = 0;
  bool have_pending = false;
  bool remap_mag = false, remap_accel = false;

  /// read_all's outputs.
  struct Sink {
    std::vector<Eigen::Vector3d>* mag;
    std::vector<Eigen::Vector3d>* accel;      // may be null
    std::vector<std::size_t>* lines;          // may be null
    std::vector<std::vector<double>>* extra;  // may be null; one vector per extra column
    void push(const Row& r, bool has_accel) const {
      mag->push_back(r.mag);
      if (accel && has_accel) accel->push_back(r.accel);
      if (lines) lines->push_back(r.line);
      if (extra)
        for (std::size_t k = 0; k < extra->size(); ++k) (*extra)[k].push_back(r.extra[k]);
    }
  };

  ~Impl() {
    if (fp && owns_fp) std::fclose(fp);
  }

  /// Records a final error (later calls throw it again) and throws it.
  [[noreturn]] void fail(InputErrorKind kind, std::size_t line, std::size_t col, std::string msg);

  // sample_reader.cpp: lines, detection, rows and their errors.
  bool next_line(std::string_view& line);
  bool skip_line(std::string_view line);
  struct Detection;
  void check_encoding(std::string_view line);
  [[noreturn]] void no_data(const Detection& d);
  void detect(std::string_view& data_line, std::size_t& data_line_no);
  std::string column_label(std::size_t c) const;
  void bad_row(std::size_t col, std::string msg);
  char other_separator(std::string_view f) const;
  void report_field(std::string_view line, std::size_t col, detail::NumStatus st);
  void report_too_few(std::size_t found);
  bool parse_line(std::string_view line, std::size_t number, Row& row);
  bool next(Row& row);
  void read_all(const Sink& out, unsigned threads);

  // bulk_reader_posix.cpp: the rest of a regular file on several threads.
  struct Bulk;
  void read_bulk(const Sink& out, unsigned threads);

  Eigen::Vector3d mag_of(const std::array<double, 6>& vals) const {
    const Eigen::Vector3d m(vals[0], vals[1], vals[2]);
    return remap_mag ? options.axes.apply(m) : m;
  }
  Eigen::Vector3d accel_of(const std::array<double, 6>& vals) const {
    const Eigen::Vector3d a(vals[3], vals[4], vals[5]);
    return remap_accel ? options.accel_axes.apply(a) : a;
  }
  /// The value of extra column request k from a row's distinct extra values.
  double extra_of(std::size_t k, const double* values) const {
    const int slot = plan.request_slot[k];
    return slot < 0 ? std::numeric_limits<double>::quiet_NaN() : values[slot];
  }
};

}  // namespace magcal::io
