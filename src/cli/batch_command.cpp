// magcal batch: many logs at once, on every core. Each file is read, fitted by the pipeline as
// `magcal fit FILE -o DIR/NAME.json` fits it (the same record, byte for byte), and written
// atomically; a summary CSV lists every file with its verdict or why it failed. One bad file never
// stops the others; the exit code says whether any failed (docs/cli.md, docs/fleet.md).
#include <fmt/format.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "commands.hpp"
#include "fit_flags.hpp"
#include "input_hints.hpp"
#include "input_options.hpp"
#include "load_samples.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/read_input.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/record.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct BatchArgs {
  std::vector<std::string> files;
  std::string output_dir, summary;
  unsigned jobs = 0;
  InputArgs in;  ///< --columns, --axes, --skip-bad-rows; `file` set per input
  FitFlags fit;
  std::optional<double> dip;
  bool accept_poor = false;
  bool quiet = false;
};

// One file's outcome, as the summary lists it.
struct FileResult {
  std::string file, output;
  int code = kExitOk;
  std::string status;  ///< written, poor, refused, unreadable, not_written, error
  std::optional<io::CalibrationRecord> record;
  std::string verdict, refusal, reason;
};

// The calibration's path for an input: DIR/STEM.json.
std::string output_for(const std::string& dir, const std::string& file) {
  return (std::filesystem::path(dir) / std::filesystem::path(file).stem()).string() + ".json";
}

FileResult fit_one(const BatchArgs& a, const io::ReaderOptions& ro,
                   const pipeline::CalibrateOptions& o, const std::string& file) {
  FileResult r;
  r.file = file;
  r.output = output_for(a.output_dir, file);
  try {
    io::InputReader reader(file, ro);  // any format the dispatch reads (docs/formats.md)
    print_input_warnings("batch", reader, /*quiet=*/true);  // a log's warnings, not its note
    std::vector<Eigen::Vector3d> samples;
    reader.read_all(&samples, nullptr, nullptr, 1);  // the files are the parallel unit
    const pipeline::Outcome out = pipeline::calibrate(samples, o);
    if (!out.accepted()) {
      r.code = kExitRefused;
      r.status = "refused";
      r.refusal = pipeline::to_string(out.refusal.kind);
      r.reason = out.refusal.message;
      r.output.clear();
      return r;
    }
    const pipeline::InputDescription desc{file, reader.info().mag_column_names, ro.axes, o.sensor};
    r.record = pipeline::make_record(out, desc);
    record_log_units(reader, &*r.record);
    r.verdict = pipeline::to_string(out.verdict.rating);
    const bool poor = out.verdict.rating == pipeline::Verdict::Rating::kPoor;
    if (poor) r.reason = out.verdict.reasons[out.verdict.worst()];
    if (poor && !a.accept_poor) {
      r.code = kExitPoor;
      r.status = "poor";
      r.output.clear();
      return r;
    }
    io::write_file_atomically(r.output, io::to_json_string(*r.record) + "\n");
    r.code = poor ? kExitPoor : kExitOk;
    r.status = "written";
  } catch (const io::InputError& e) {
    r = FileResult{file, "", kExitInput, "unreadable", std::nullopt, "", "", e.what()};
  } catch (const std::runtime_error& e) {  // the calibration could not be written
    r.code = kExitOutput;
    r.status = "not_written";
    r.reason = e.what();
    r.output.clear();
  }
  return r;
}

// A CSV field, quoted when it holds a comma, a quote or a line end.
std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\r\n") == std::string::npos) return s;
  std::string q = "\"";
  for (const char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string summary_csv(const std::vector<FileResult>& results) {
  std::string out =
      "file,status,verdict,hard_iron_x,hard_iron_y,hard_iron_z,field_strength,"
      "residual_std_percent,coverage_percent,refusal,reason,calibration\n";
  for (const auto& r : results) {
    std::string numbers = ",,,,,";
    if (r.record) {
      const auto& c = r.record->calibration;
      const auto& q = r.record->quality;
      numbers = fmt::format("{},{},{},{},{},{}", c.hard_iron.x(), c.hard_iron.y(), c.hard_iron.z(),
                            c.field_strength, q.residual_std_percent,
                            q.coverage_percent ? fmt::format("{}", *q.coverage_percent) : "");
    }
    out += fmt::format("{},{},{},{},{},{},{}\n", csv_field(r.file), r.status, r.verdict, numbers,
                       r.refusal, csv_field(r.reason), csv_field(r.output));
  }
  return out;
}

void print_failure(const FileResult& r) {
  if (r.status == "refused")
    fmt::print(stderr, "magcal batch: refused ({}): {}: {}\n", r.refusal, r.file, r.reason);
  else if (r.status == "poor")
    fmt::print(stderr,
               "magcal batch: verdict poor, not written (--accept-poor writes it): {}: {}\n",
               r.file, r.reason);
  else if (r.status == "unreadable" || r.status == "not_written")
    fmt::print(stderr, "magcal batch: error: {}\n", r.reason);
}

// Checks the command line; the reader's and the pipeline's options. Returns an exit code, or -1.
int prepare(BatchArgs& a, io::ReaderOptions* ro, pipeline::CalibrateOptions* o) {
  const auto usage = [](const std::string& m) {
    fmt::print(stderr, "magcal batch: error: {}\n", m);
    return kExitUsage;
  };
  std::map<std::string, std::string> outputs;
  for (const auto& f : a.files) {
    if (f == "-") return usage("batch reads files, not standard input: give FILE paths");
    const auto [it, fresh] = outputs.emplace(output_for(a.output_dir, f), f);
    if (!fresh)
      return usage(
          fmt::format("{} and {} would both be written to {}: give inputs whose names "
                      "(without the extension) differ, or run batch once per folder",
                      it->second, f, it->first));
  }
  try {
    a.in.file = a.files.front();
    *ro = a.in.reader_options();
  } catch (const std::invalid_argument& e) {
    return usage(e.what());
  }
  o->fit = a.fit.options();
  o->dip_deg = a.dip.value_or(60.0);
  try {
    pipeline::validate(o->fit);
  } catch (const pipeline::OptionsError& e) {
    return usage(flag_message(e));
  }
  std::error_code ec;
  std::filesystem::create_directories(a.output_dir, ec);
  if (ec || !std::filesystem::is_directory(a.output_dir)) {
    fmt::print(stderr, "magcal batch: error: --output-dir {}: cannot create the folder ({})\n",
               a.output_dir, ec ? ec.message() : "a file of that name exists");
    return kExitOutput;
  }
  if (a.summary.empty()) a.summary = (std::filesystem::path(a.output_dir) / "summary.csv").string();
  return -1;
}

int run_batch(BatchArgs a) {
  io::ReaderOptions ro;
  pipeline::CalibrateOptions o;
  if (const int rc = prepare(a, &ro, &o); rc >= 0) return rc;
  const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
  const std::size_t workers = std::min<std::size_t>(a.jobs ? a.jobs : hw, a.files.size());
  std::vector<FileResult> results(a.files.size());
  std::atomic<std::size_t> next{0};
  auto work = [&] {
    for (std::size_t i = next++; i < a.files.size(); i = next++)
      results[i] = fit_one(a, ro, o, a.files[i]);
  };
  std::vector<std::thread> pool;
  for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(work);
  work();
  for (auto& t : pool) t.join();

  int code = kExitOk;
  std::map<std::string, int> counts;
  for (const auto& r : results) {
    code = std::max(code, r.code);
    ++counts[r.status == "written" ? r.verdict : r.status];
    print_failure(r);
  }
  try {
    io::write_file_atomically(a.summary, summary_csv(results));
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal batch: error: the summary: {}\n", e.what());
    return kExitOutput;
  }
  if (!a.quiet) {
    std::string parts;
    for (const auto& [k, n] : counts)
      parts += fmt::format("{}{} {}", parts.empty() ? "" : ", ", n, k);
    fmt::print(stderr, "magcal batch: {} files on {} workers: {}; summary {}\n", a.files.size(),
               workers, parts, a.summary);
  }
  return code;
}

}  // namespace

void add_batch_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<BatchArgs>();
  CLI::App* cmd = app.add_subcommand(
      "batch",
      "Fit a calibration to each of many sample files, on every core: each file as\n"
      "'magcal fit FILE -o DIR/NAME.json' fits it (NAME: the file name without its extension),\n"
      "written atomically, and a summary CSV of every file (verdict, b, F, residual, coverage,\n"
      "or why it failed). One bad file never stops the others. Exit codes: 0 every file\n"
      "written with a verdict better than poor; otherwise the highest of the files' codes\n"
      "(3 unreadable, 4 refused, 5 not written, 6 poor); 2 usage; 5 summary not written.");
  cmd->add_option("files", args->files, "Input files")->required();
  cmd->add_option("-d,--output-dir", args->output_dir,
                  "Write each calibration here (created when missing)")
      ->required();
  cmd->add_option("--summary", args->summary, "The summary CSV (default DIR/summary.csv)");
  cmd->add_option("-j,--jobs", args->jobs, "Files fitted at once (default 0: one per core)")
      ->check(whole_number_within(0, 4096, "0: one per core"));
  cmd->add_option("--columns", args->in.columns,
                  "Magnetometer columns of every file: three header names or 1-based indices");
  cmd->add_option("--axes", args->in.axes, "Remap sensor axes, as in fit (e.g. x,-y,-z)");
  cmd->add_flag("--skip-bad-rows", args->in.skip_bad_rows,
                "Skip and count unreadable rows instead of failing the file");
  add_fitting_options(cmd, &args->fit);
  add_robust_option(cmd, &args->fit.robust);
  add_dip_option(cmd, &args->dip, "Inclination (deg) for the predicted heading error (60)");
  cmd->add_flag("--accept-poor", args->accept_poor,
                "Write a calibration even when its verdict is poor (the exit code is still 6)");
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([args, exit_code]() { *exit_code = run_batch(*args); });
}

}  // namespace magcal::cli
