// magcal report: one self-contained HTML page with the calibration and its plots.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "commands.hpp"
#include "fit_flags.hpp"
#include "input_hints.hpp"
#include "input_options.hpp"
#include "load_samples.hpp"
#include "magcal/core/coverage.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/record.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {

namespace {

struct ReportArgs {
  InputArgs in;
  std::string calibration, compare_calibration, output;
  FitFlags fit;
  double dip_deg = 60;
  std::string units;
  std::string time_column, truth_column;
  bool quiet = false;
  std::size_t max_samples = 0;  ///< 0 = keep every row in memory
};

// With --max-samples: where the kept samples came from, and the streaming fit over every row.
struct Selection {
  std::vector<std::size_t> rows;  ///< 1-based sample row of each kept sample (empty: all kept)
  std::size_t rows_read = 0;
  std::optional<pipeline::MethodRun> streamed;  ///< minmax / ellipsoid-rls, fed every row
};

// The "quality" object exactly as the file holds it, keys the loader does not know included.
std::optional<nlohmann::json> raw_quality(const std::string& path) {
  if (path == "-") return std::nullopt;
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  const auto j = nlohmann::json::parse(ss.str(), nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("quality") || !j["quality"].is_object()) return std::nullopt;
  return j["quality"];
}

// Rejected samples in the quality block: "outliers": {"row_ranges": [[first, last], ..]} (1-based
// sample rows, as magcal fit writes them), or by input line, "rejected_lines": [..] or
// "outliers": {"lines": [..]} (1-based lines, as the reader counts them).
// `rows`: the 1-based sample row of each sample (empty: index + 1).
std::optional<std::vector<bool>> rejected_flags(const nlohmann::json& quality,
                                                std::span<const std::size_t> lines,
                                                std::span<const std::size_t> rows) {
  if (quality.contains("outliers") && quality["outliers"].is_object() &&
      quality["outliers"].contains("row_ranges") && quality["outliers"]["row_ranges"].is_array()) {
    // magcal fit's form: [[first, last], ...], 1-based sample rows.
    std::vector<bool> by_row(rows.empty() ? lines.size() : rows.back(), false);
    for (const auto& r : quality["outliers"]["row_ranges"]) {
      if (!r.is_array() || r.size() != 2 || !r[0].is_number_unsigned() ||
          !r[1].is_number_unsigned())
        continue;
      const auto first = r[0].get<std::size_t>(), last = r[1].get<std::size_t>();
      for (std::size_t row = std::max<std::size_t>(first, 1); row <= last && row <= by_row.size();
           ++row)
        by_row[row - 1] = true;
    }
    if (rows.empty()) return by_row;
    std::vector<bool> flags(lines.size(), false);
    for (std::size_t i = 0; i < rows.size() && i < flags.size(); ++i)
      flags[i] = by_row[rows[i] - 1];
    return flags;
  }
  const nlohmann::json* list = nullptr;
  if (quality.contains("rejected_lines") && quality["rejected_lines"].is_array())
    list = &quality["rejected_lines"];
  else if (quality.contains("outliers") && quality["outliers"].is_object() &&
           quality["outliers"].contains("lines") && quality["outliers"]["lines"].is_array())
    list = &quality["outliers"]["lines"];
  if (list == nullptr) return std::nullopt;
  std::vector<std::size_t> wanted;
  for (const auto& e : *list)
    if (e.is_number_unsigned()) wanted.push_back(e.get<std::size_t>());
  std::sort(wanted.begin(), wanted.end());
  std::vector<bool> flags(lines.size(), false);
  for (std::size_t i = 0; i < lines.size(); ++i)
    flags[i] = std::binary_search(wanted.begin(), wanted.end(), lines[i]);
  return flags;
}

std::optional<Eigen::Matrix3d> alignment_of(const io::CalibrationRecord& rec) {
  if (!rec.extra.contains("alignment")) return std::nullopt;
  try {
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = rec.extra["alignment"].at(i).at(j).get<double>();
    if (r.allFinite()) return r;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

// Heading of every sample with this calibration, NED body frame as `magcal heading` computes it
// by default (tilt-compensated with an accelerometer, level without).
std::vector<double> headings(const io::CalibrationRecord& rec, const LoadedSamples& s) {
  const auto alignment = alignment_of(rec);
  std::vector<double> out(s.mag.size());
  for (std::size_t i = 0; i < s.mag.size(); ++i) {
    Eigen::Vector3d m = rec.calibration.apply(s.mag[i]);
    if (alignment) m = *alignment * m;
    const core::Heading h = s.accel.empty() ? core::level_heading<double>(m)
                                            : core::tilt_compensated_heading<double>(m, s.accel[i]);
    out[i] = h.reliable ? h.heading_deg : std::numeric_limits<double>::quiet_NaN();
  }
  return out;
}

// A failure with its exit code, thrown by the steps of run_report and printed there.
struct ReportFailure {
  std::string message;
  int code;
};

// The calibrations given on the command line (-c, --compare-calibration), and the frame of -c.
void load_given(const ReportArgs& a, io::ReaderOptions* ro,
                std::optional<io::CalibrationRecord>* given,
                std::optional<io::CalibrationRecord>* second) {
  try {
    if (!a.calibration.empty()) *given = io::load_calibration(a.calibration);
    if (!a.compare_calibration.empty()) *second = io::load_calibration(a.compare_calibration);
  } catch (const std::runtime_error& e) {
    throw ReportFailure{e.what(), kExitInput};
  }
  // A calibration fitted with --axes applies in that frame: repeat its remap, as apply does.
  if (*given && a.in.axes.empty() && (*given)->extra.contains("input") &&
      (*given)->extra["input"].contains("axes")) {
    try {
      ro->axes = io::AxisRemap::parse((*given)->extra["input"]["axes"].get<std::string>());
    } catch (const std::exception& e) {
      throw ReportFailure{fmt::format("{}: \"input\".\"axes\": {}", a.calibration, e.what()),
                          kExitInput};
    }
  }
}

// Every row (with --max-samples, a bounded selection, noted in *sel), with the time (extra column
// 0) and the truth heading (1) read with it; `fit`: a streaming method sees every row.
LoadedSamples read_samples(const ReportArgs& a, const io::ReaderOptions& ro, bool fit,
                           Selection* sel) {
  const auto names = [](const std::string& given, std::vector<std::string> defaults) {
    return given.empty() ? defaults : std::vector<std::string>{given};
  };
  std::vector<io::ExtraColumn> extra(2);
  extra[0].names =
      names(a.time_column, {"seconds_elapsed", "time_s", "t", "time", "timestamp", "elapsed"});
  extra[0].label = "time";
  extra[1].names = names(a.truth_column, {"heading_deg"});
  extra[1].label = "truth heading";
  try {
    if (a.max_samples == 0) return load_samples(a.in.file, ro, std::move(extra), "report", a.quiet);
    std::optional<pipeline::StreamingFit> stream;
    if (fit) stream.emplace(a.fit.options());
    const bool streaming = stream && stream->active();
    BoundedLoad b = load_samples_bounded(
        a.in.file, ro, std::move(extra), a.max_samples,
        [&](const Eigen::Vector3d& x) {
          if (streaming) stream->update(x);
        },
        "report", a.quiet);
    sel->rows_read = b.rows_read;
    if (b.thinned) sel->rows = std::move(b.rows);
    if (streaming) sel->streamed = stream->result();
    return std::move(b.samples);
  } catch (const pipeline::OptionsError& e) {
    throw ReportFailure{flag_message(e), kExitUsage};
  } catch (const io::InputError& e) {
    throw ReportFailure{input_error_message(e), kExitInput};
  } catch (const std::invalid_argument& e) {
    throw ReportFailure{e.what(), kExitUsage};
  }
}

// Without -c: the pipeline's record of the samples, its notes, and the samples it rejected.
io::CalibrationRecord fitted_record(const ReportArgs& a, const LoadedSamples& s,
                                    const io::ReaderOptions& ro, const Selection& sel,
                                    std::vector<std::string>* notes,
                                    std::optional<std::vector<bool>>* rejected,
                                    std::optional<io::QualitySummary>* summary) {
  const std::string display = a.in.display_name();
  pipeline::CalibrateOptions o;
  o.fit = a.fit.options();
  o.dip_deg = a.dip_deg;
  o.rows = sel.rows;
  pipeline::Outcome out;
  try {
    out = pipeline::calibrate(s.mag, o, sel.streamed ? &*sel.streamed : nullptr);
  } catch (const pipeline::OptionsError& e) {
    throw ReportFailure{flag_message(e), kExitUsage};
  }
  if (!out.accepted())
    throw ReportFailure{
        fmt::format("refused ({}): {}: {}", pipeline::to_string(out.refusal.kind), display,
                    refusal_message(out.refusal, Command::kReport, o.fit.method)),
        kExitRefused};
  if (!out.warning.empty()) notes->push_back(fmt::format("Warning: {}: {}.", display, out.warning));
  if (!out.outliers.rejected.empty()) *rejected = out.outliers.rejected;
  *summary = pipeline::quality_summary(out);
  if (!out.run.note.empty()) notes->push_back(fmt::format("Model: {}.", out.run.note));
  notes->push_back(
      fmt::format("Fitted here with --method {} (no --calibration given).", a.fit.method));
  return pipeline::make_record(out, {display, s.info.mag_column_names, ro.axes});
}

// The time axis: the time column, from its first value (kept in *time, which `in` points at).
void add_time(const ReportArgs& a, LoadedSamples* s, std::vector<double>* time,
              io::ReportInput* in) {
  const io::ExtraColumnInfo& col = s->info.extra_columns[0];
  if (!a.time_column.empty() && !col.column)
    throw ReportFailure{fmt::format("{}: --time-column: no column named '{}' in the header",
                                    a.in.display_name(), a.time_column),
                        kExitUsage};
  if (!col.column) return;
  std::vector<double>& t = s->extra[0];
  const auto first = std::find_if(t.begin(), t.end(), [](double v) { return std::isfinite(v); });
  if (first == t.end()) return;
  const double t0 = *first;
  for (double& v : t) v -= t0;
  *time = std::move(t);
  in->time = *time;
  in->time_label = fmt::format("{} - first value (column '{}')", col.name, col.name);
}

// Heading, with a second calibration's or the truth column's as the reference.
void add_heading(const ReportArgs& a, LoadedSamples* s, const io::CalibrationRecord& rec,
                 const std::optional<io::CalibrationRecord>& second, io::ReportInput* in) {
  std::optional<std::vector<double>> truth;
  const io::ExtraColumnInfo& truth_col = s->info.extra_columns[1];
  if (!a.truth_column.empty() && !truth_col.column)
    throw ReportFailure{fmt::format("{}: --truth-column: no column named '{}' in the header",
                                    a.in.display_name(), a.truth_column),
                        kExitUsage};
  if (truth_col.column && !second) truth = std::move(s->extra[1]);
  if (s->accel.empty() && !second && !truth) return;
  io::HeadingSeries hs;
  hs.heading_deg = headings(rec, *s);
  hs.label = s->accel.empty() ? "level heading" : "heading";
  if (second) {
    hs.reference_deg = headings(*second, *s);
    hs.reference_label = fmt::format("with {}", a.compare_calibration);
  } else if (truth) {
    hs.reference_deg = std::move(truth);
    hs.reference_label = fmt::format("truth ({})", truth_col.name);
  }
  if (s->accel.empty())
    in->notes.push_back(
        "No accelerometer columns: the heading is the level formula (the device assumed flat).");
  else
    in->notes.push_back(
        "Heading: tilt-compensated, NED body frame (x forward, y right, z down), magnetic north, "
        "as 'magcal heading' computes it by default; unreliable samples (|pitch| > 80 deg) "
        "are left out.");
  in->heading = std::move(hs);
}

// The page's input: the record (given or fitted), its quality block and rejected samples, time,
// heading; then the page.
void write_page(const ReportArgs& a, const io::ReaderOptions& ro) {
  std::optional<io::CalibrationRecord> given, second;
  io::ReaderOptions reader = ro;
  load_given(a, &reader, &given, &second);
  Selection sel;
  LoadedSamples s = read_samples(a, reader, !given, &sel);
  const std::string display = a.in.display_name();
  std::vector<std::string> notes;
  notes.push_back(fmt::format(
      "{} samples read from {} (columns {}, {}, {}{}).",
      sel.rows.empty() ? s.mag.size() : sel.rows_read, display, s.info.mag_column_names[0],
      s.info.mag_column_names[1], s.info.mag_column_names[2],
      s.info.bad_rows_skipped ? fmt::format("; {} unreadable rows skipped, the first at line {}",
                                            s.info.bad_rows_skipped, s.info.first_bad_line)
                              : ""));
  if (!sel.rows.empty())
    notes.push_back(fmt::format(
        "Kept a coverage-balanced selection of {} of them (--max-samples){}; the plots show it.",
        s.mag.size(), sel.streamed ? fmt::format("; {} saw every row", a.fit.method) : ""));
  std::optional<std::vector<bool>> fitted_rejected;  // from the robust fit made here
  std::optional<io::QualitySummary> fitted_summary;  // ... and its verdict, as computed
  io::CalibrationRecord rec =
      given ? *given : fitted_record(a, s, reader, sel, &notes, &fitted_rejected, &fitted_summary);
  if (given) notes.push_back(fmt::format("Calibration from {}.", a.calibration));
  if (!a.units.empty()) rec.units = a.units;
  io::ReportInput in = pipeline::report_input(rec, s.mag, display);
  if (in.coverage) rec.quality.coverage_percent = in.coverage->percent();
  if (given) {
    if (auto q = raw_quality(a.calibration)) in.quality = *q;
  } else {
    in.quality = io::to_json(rec).value("quality", nlohmann::json::object());
  }
  in.lines = s.lines;
  in.notes = notes;
  if (in.quality) in.rejected = rejected_flags(*in.quality, s.lines, sel.rows);
  if (fitted_rejected) in.rejected = fitted_rejected;
  if (fitted_summary) in.quality_summary = fitted_summary;
  std::vector<double> time;
  add_time(a, &s, &time, &in);
  add_heading(a, &s, rec, second, &in);
  try {
    io::write_report(a.output, in);
  } catch (const std::invalid_argument& e) {
    throw ReportFailure{e.what(), kExitRefused};
  } catch (const std::runtime_error& e) {
    throw ReportFailure{e.what(), kExitOutput};
  }
}

int run_report(const ReportArgs& a) {
  if (const int rc = check_output_paths("report",
                                        {{"input FILE", a.in.file},
                                         {"-c", a.calibration},
                                         {"--compare-calibration", a.compare_calibration}},
                                        {{"-o", a.output}});
      rc >= 0)
    return rc;
  try {
    write_page(a, a.in.reader_options());
  } catch (const std::invalid_argument& e) {  // a malformed input option
    fmt::print(stderr, "magcal report: error: {}\n", e.what());
    return kExitUsage;
  } catch (const ReportFailure& f) {
    fmt::print(stderr, "magcal report: error: {}\n", f.message);
    return f.code;
  }
  if (!a.quiet) fmt::print(stderr, "magcal report: written to {}\n", a.output);
  return kExitOk;
}

}  // namespace

void add_report_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ReportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "report",
      "Write one self-contained HTML page with the calibration and its plots: raw and\n"
      "calibrated samples on the XY, YZ and XZ planes with the fitted ellipse and circle,\n"
      "the residual histogram, |m_cal| along the recording, the coverage of the sphere of\n"
      "directions, and the heading (when the file has accelerometer or heading columns).\n"
      "Without --calibration the samples are fitted first (--method, default ml).\n"
      "One inline script (a 3-D view), no network: it opens offline and prints.\n"
      "See docs/report.md.");
  add_input_options(cmd, &args->in);
  cmd->add_option("-c,--calibration", args->calibration,
                  "Calibration JSON to show (from 'magcal fit -o'); default: fit the file");
  cmd->add_option("-o,--output", args->output, "The HTML file to write (atomically)")->required();
  add_method_option(cmd, &args->fit.method, "Fitting method when there is no --calibration");
  add_model_option(cmd, &args->fit.model);
  add_dip_option(cmd, &args->dip_deg,
                 "Inclination (deg) for the predicted heading error (as in 'magcal fit')")
      ->capture_default_str();
  add_units_option(cmd, &args->units,
                   "Units of the raw samples, for the axis labels: nT, uT, mT, T, gauss, mG or\n"
                   "counts; default: the calibration's \"units\", else 'input units'");
  cmd->add_option("--compare-calibration", args->compare_calibration,
                  "A second calibration JSON: plot the heading difference against it");
  cmd->add_option("--time-column", args->time_column,
                  "Header name of the time column (default: seconds_elapsed, time_s, t, time,\n"
                  "timestamp or elapsed when present; else the row index)");
  cmd->add_option("--truth-column", args->truth_column,
                  "Header name of a reference heading column in degrees (default: heading_deg\n"
                  "when present, e.g. from 'magcal simulate')");
  add_max_samples_option(
      cmd, &args->max_samples,
      "Bounded memory: keep at most N samples (a coverage-balanced selection once\n"
      "the input has more rows; minmax and ellipsoid-rls still see every row);\n"
      "0 = keep all (default). About 180 bytes per kept sample");
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([args, exit_code]() { *exit_code = run_report(*args); });
}

}  // namespace magcal::cli
