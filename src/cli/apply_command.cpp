// magcal apply: calibrated samples as CSV (mx,my,mz,norm), streaming.
#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>

#include "commands.hpp"
#include "input_options.hpp"
#include "kept_columns.hpp"
#include "load_samples.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct ApplyArgs {
  std::string calibration;
  InputArgs in;
  std::string output;
  std::string keep_columns;
  bool quiet = false;  ///< apply prints no notices; accepted like every subcommand's -q
};

// The calibrated samples' mean |m_cal| far from the calibration's field strength: the calibration
// is for other units or another device.
void warn_field_strength(const ApplyArgs& a, const io::CalibrationRecord& rec, std::size_t rows,
                         double norm_sum) {
  if (rows == 0 || !(rec.calibration.field_strength > 0)) return;
  const double ratio = norm_sum / static_cast<double>(rows) / rec.calibration.field_strength;
  if (ratio > 0.5 && ratio < 2.0) return;
  fmt::print(stderr,
             "magcal apply: warning: the calibrated samples' mean |m_cal| is {:.3g} times the "
             "field strength {:.4g} of {}: the calibration is for other units or another device "
             "(fit one to these samples with 'magcal fit')\n",
             ratio, rec.calibration.field_strength, a.calibration);
}

int run_apply(const ApplyArgs& a) {
  if (const int rc = check_output_paths("apply", {{"-c", a.calibration}, {"input FILE", a.in.file}},
                                        {{"-o", a.output}});
      rc >= 0)
    return rc;
  io::CalibrationRecord rec;
  try {
    rec = io::load_calibration(a.calibration);
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal apply: error: {}\n", e.what());
    return kExitInput;
  }
  io::ReaderOptions ro;
  std::optional<KeptColumns> kept;
  try {
    kept.emplace(a.keep_columns);
    ro = a.in.reader_options();
    // The calibration lives in the frame it was fitted in: repeat fit's --axes unless given.
    if (a.in.axes.empty() && rec.extra.contains("input") && rec.extra["input"].contains("axes"))
      ro.axes = parse_axes(fmt::format("{}: \"input\".\"axes\"", a.calibration),
                           rec.extra["input"]["axes"].get<std::string>());
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "magcal apply: error: {}\n", e.what());
    return kExitUsage;
  }
  std::optional<io::AtomicFileWriter> file;
  std::FILE* out = stdout;
  try {
    if (!a.output.empty()) {
      file.emplace(a.output);
      out = file->stream();
    }
    io::InputReader reader(a.in.file, ro);
    print_input_warnings("apply", reader, true);
    io::Row row;
    bool header = false;
    double norm_sum = 0;
    std::size_t rows = 0;
    while (reader.next(row)) {
      if (!header) {
        kept->resolve(reader.info(), triad_columns(reader.info(), false), reader.name());
        fmt::print(out, "{}mx,my,mz,norm\n", kept->header());
        header = true;
      }
      kept->write_fields(out, row.text);
      const Eigen::Vector3d m = rec.calibration.apply(row.mag);
      fmt::print(out, "{:.9g},{:.9g},{:.9g},{:.9g}\n", m.x(), m.y(), m.z(), m.norm());
      norm_sum += m.norm();
      ++rows;
      if (std::ferror(out)) break;
    }
    if (std::fflush(out) != 0 || std::ferror(out)) {
      if (errno == EPIPE) return kExitOk;  // the reader went away (| head): not an error
      fmt::print(stderr, "magcal apply: error: writing {}: {}\n",
                 a.output.empty() ? "<stdout>" : a.output, std::strerror(errno));
      return kExitOutput;
    }
    if (file) file->commit();
    warn_field_strength(a, rec, rows, norm_sum);
  } catch (const io::InputError& e) {
    fmt::print(stderr, "magcal apply: error: {}\n", input_error_message(e));
    return kExitInput;
  } catch (const std::invalid_argument& e) {  // e.g. a malformed --columns, --keep-columns
    fmt::print(stderr, "magcal apply: error: {}\n", e.what());
    return kExitUsage;
  } catch (const std::system_error& e) {
    if (e.code().value() == EPIPE) return kExitOk;  // the reader went away (| head)
    fmt::print(stderr, "magcal apply: error: writing {}: {}\n",
               a.output.empty() ? "<stdout>" : a.output, e.code().message());
    return kExitOutput;
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal apply: error: {}\n", e.what());
    return kExitOutput;
  }
  return kExitOk;
}

}  // namespace

void add_apply_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ApplyArgs>();
  CLI::App* cmd = app.add_subcommand(
      "apply",
      "Apply a calibration: m_cal = W (m_raw - b) for every sample, written as CSV with the\n"
      "columns mx,my,mz,norm (standard output, or --output written atomically), after the\n"
      "input columns --keep-columns names.");
  cmd->add_option("-c,--calibration", args->calibration, "Calibration JSON from 'magcal fit -o'")
      ->required();
  add_input_options(cmd, &args->in);
  cmd->add_option("-o,--output", args->output, "Write the CSV here instead of standard output");
  add_keep_columns_option(cmd, &args->keep_columns);
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([args, exit_code]() { *exit_code = run_apply(*args); });
}

}  // namespace magcal::cli
