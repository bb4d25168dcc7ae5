// magcal fit: read samples, fit a calibration, report it, optionally save it.
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "advice.hpp"
#include "commands.hpp"
#include "coverage_report.hpp"
#include "fit_flags.hpp"
#include "geomag_options.hpp"
#include "input_hints.hpp"
#include "input_options.hpp"
#include "load_samples.hpp"
#include "magcal/core/alignment.hpp"
#include "magcal/core/coverage.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/bounded_samples.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/record.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct FitArgs {
  InputArgs in;
  FitFlags fit;  ///< -F goes to fit.field_strength
  std::string location, date, geomag_model = "wmm2025";
  std::string units;  ///< --units: the input's units, recorded when given ("" = unknown)
  std::optional<double> counts_per_gauss;
  std::string sensor = "mag";
  bool align = false;
  std::string accel_columns;
  std::string output;
  bool json = false;
  bool compare = false;
  bool quiet = false;
  std::string rows;           ///< FIRST:LAST, 1-based sample rows
  std::optional<double> dip;  ///< for the predicted heading error
  bool accept_poor = false;
  std::string report;           ///< HTML report path
  std::size_t max_samples = 0;  ///< 0 = keep every row in memory
  /// Options given on the command line (by option_name), for the warnings about ignored ones.
  std::vector<Opt> given;
  bool was_given(Opt o) const { return std::find(given.begin(), given.end(), o) != given.end(); }
};

// --rows FIRST:LAST (1-based sample rows, inclusive; either side may be empty).
struct RowRange {
  std::size_t first = 1, last = SIZE_MAX;
};

RowRange parse_rows(const std::string& spec) {
  RowRange r;
  if (spec.empty()) return r;
  const auto colon = spec.find(':');
  if (colon == std::string::npos)
    throw std::invalid_argument(
        fmt::format("--rows '{}': expected FIRST:LAST (1-based sample rows, e.g. 100:2500)", spec));
  auto number = [&](const std::string& t, std::size_t dflt) -> std::size_t {
    if (t.empty()) return dflt;
    std::size_t pos = 0;
    unsigned long long v = 0;
    try {
      v = std::stoull(t, &pos);
    } catch (const std::exception&) {
      pos = 0;
    }
    if (pos != t.size() || v == 0 || t.find_first_not_of("0123456789") != std::string::npos)
      throw std::invalid_argument(
          fmt::format("--rows '{}': '{}' is not a row number (1, 2, ...)", spec, t));
    return static_cast<std::size_t>(v);
  };
  r.first = number(spec.substr(0, colon), 1);
  r.last = number(spec.substr(colon + 1), SIZE_MAX);
  if (r.first > r.last)
    throw std::invalid_argument(fmt::format("--rows {}: FIRST must not exceed LAST", spec));
  return r;
}

// The range is within an input of `rows` sample rows.
void check_rows(const std::string& spec, const RowRange& r, std::size_t rows) {
  if (!spec.empty() && r.first > rows)
    throw std::invalid_argument(fmt::format(
        "--rows {}: the input has {} sample rows; give FIRST <= LAST within them", spec, rows));
}

// Keeps the rows of the range in samples and accel (those read whole).
void select_rows(const std::string& spec, const RowRange& r, std::vector<Eigen::Vector3d>* samples,
                 std::vector<Eigen::Vector3d>* accel) {
  check_rows(spec, r, samples->size());
  const std::size_t end = std::min(r.last, samples->size());
  auto cut = [&](std::vector<Eigen::Vector3d>* v) {
    if (v->empty()) return;
    v->erase(v->begin() + static_cast<std::ptrdiff_t>(end), v->end());
    v->erase(v->begin(), v->begin() + static_cast<std::ptrdiff_t>(r.first - 1));
  };
  cut(samples);
  cut(accel);
}

std::string matrix_rows(const Eigen::Matrix3d& w, const char* indent) {
  std::string out;
  for (int i = 0; i < 3; ++i)
    out += fmt::format("{}[{:14.7g} {:14.7g} {:14.7g} ]\n", i == 0 ? "" : indent, w(i, 0), w(i, 1),
                       w(i, 2));
  return out;
}

void print_text(const io::CalibrationRecord& rec, const pipeline::Outcome& out) {
  const auto& c = rec.calibration;
  const auto& q = rec.quality;
  fmt::print("method          {}\n", rec.method);
  fmt::print("model           {}\n", core::to_string(c.model));
  if (!out.run.note.empty()) fmt::print("                ({})\n", out.run.note);
  const bool accel = rec.extra.value("sensor", "") == "accelerometer";
  fmt::print("{}[{:.7g}, {:.7g}, {:.7g}]   (input units, subtracted)\n",
             accel ? "bias b          " : "hard iron b     ", c.hard_iron.x(), c.hard_iron.y(),
             c.hard_iron.z());
  fmt::print("{}{}", accel ? "scale W         " : "soft iron W     ",
             matrix_rows(c.soft_iron, "                "));
  fmt::print("field strength  {:.7g}   (|m_cal| = W (m_raw - b))\n", c.field_strength);
  fmt::print("residual        rms {:.4g} ({:.3f} % of F), std {:.4g} ({:.3f} %), max {:.4g}\n",
             q.rms_residual, q.rms_residual_percent, q.residual_std, q.residual_std_percent,
             q.residual_max);
  if (q.coverage_percent) {
    fmt::print(
        "coverage        {:.0f} % of the sphere of directions ({} of 100 equal-area cells)\n",
        *q.coverage_percent, out.coverage.covered_cells());
    fmt::print("{}", coverage_map_text(out.coverage, "                "));
    for (const auto& m : missing_directions(out.coverage)) fmt::print("                {}\n", m);
  }
  fmt::print("samples         {}\n", q.samples);
  fmt::print("iterations      {}, status {}\n", q.iterations, q.status);
}

void print_quality(const pipeline::Outcome& out) {
  const pipeline::MethodRun& run = out.run;
  if (run.loss != core::RobustLoss::kNone)
    fmt::print("outliers        {} rejected (robust loss {}, sigma {:.4g}, |r| > {:.4g})\n",
               out.outliers.count, core::to_string(run.loss), run.loss_scale,
               run.rejection_threshold);
  if (!out.outliers.ranges.empty()) {
    std::string r;
    for (std::size_t i = 0; i < out.outliers.ranges.size() && i < 8; ++i)
      r += fmt::format("{}{}-{}", i ? ", " : "", out.outliers.ranges[i].first,
                       out.outliers.ranges[i].second);
    if (out.outliers.ranges.size() > 8)
      r += fmt::format(", ... ({} ranges)", out.outliers.ranges.size());
    fmt::print("                rows {}\n", r);
  }
  if (run.uncertainty && run.uncertainty->valid) {
    const auto& u = run.uncertainty->hard_iron_sigma;
    fmt::print("uncertainty     b 1-sigma [{:.3g}, {:.3g}, {:.3g}]", u.x(), u.y(), u.z());
    if (out.heading_sigma_deg)
      fmt::print(", heading {:.3f} deg RMS at dip {:.0f} deg", *out.heading_sigma_deg, out.dip_deg);
    fmt::print("\n");
  }
  fmt::print("verdict         {}\n", pipeline::to_string(out.verdict.rating));
  for (std::size_t i = 0; i < out.verdict.reasons.size(); ++i)
    fmt::print("                - {}\n",
               reason_message(out.verdict, i, Command::kFit, out.run.method));
}

// The samples as read, with where they came from.
struct FitInput {
  std::vector<Eigen::Vector3d> samples, accel;  // accel only with --align
  io::ReaderInfo info;
  std::array<std::string, 3> columns;
  RowRange range;
  std::optional<pipeline::MethodRun> streamed;  // minmax / ellipsoid-rls, fed every row
  std::vector<std::size_t> kept_rows;           // rows of a --max-samples selection (else empty)
  /// The units and frame the input's format fixes (io::LogSamples::mag_units, mag_frame: a
  /// ULog, a DataFlash log, a serial capture); unset for delimited text, which says neither.
  std::optional<std::string> mag_units, mag_frame;
};

// The unit and frame the input's format fixes, from its reader (nothing for delimited text).
void take_log_units(const io::InputReader& reader, FitInput* in) {
  if (const io::LogSamples* log = reader.log()) {
    in->mag_units = log->mag_units;
    in->mag_frame = log->mag_frame;
  }
}

// --sensor accel: the accelerometer triad, found by header name or --accel-columns; in a file
// that has only the accelerometer, --columns names it. --axes applies to it.
std::vector<Eigen::Vector3d> read_accelerometer(const FitArgs& a, io::ReaderOptions ro,
                                                io::ReaderInfo* info,
                                                std::array<std::string, 3>* columns) {
  const io::AxisRemap axes = ro.axes;
  ro.axes = io::AxisRemap{};
  ro.accel_axes = axes;
  ro.accel_columns = a.accel_columns;
  io::InputReader reader(a.in.file, ro);
  print_input_warnings("fit", reader, a.quiet);
  std::vector<Eigen::Vector3d> out;
  io::Row row;
  bool first = true, has_accel = false;
  while (reader.next(row)) {
    if (first) {
      first = false;
      has_accel = reader.info().has_accel;
      if (!has_accel && a.in.columns.empty())
        throw io::InputError(
            reader.name(), 0, 0,
            "no accelerometer columns: the header names none (like ax,ay,az, acc_x or "
            "'Accelerometer X (g)'); name them with --accel-columns, or with --columns in a file "
            "that holds only the accelerometer");
    }
    out.push_back(has_accel ? row.accel : axes.apply(row.mag));
  }
  *info = reader.info();
  *columns = has_accel ? info->accel_column_names : info->mag_column_names;
  return out;
}

// --align: the magnetometer and, row for row, the accelerometer (both must be in the file).
std::vector<Eigen::Vector3d> read_both(const FitArgs& a, io::ReaderOptions ro, FitInput* in) {
  std::vector<Eigen::Vector3d>* accel = &in->accel;
  ro.accel_columns = a.accel_columns;
  io::InputReader reader(a.in.file, ro);
  print_input_warnings("fit", reader, a.quiet);
  std::vector<Eigen::Vector3d> mag;
  io::Row row;
  while (reader.next(row)) {
    if (mag.empty() && !reader.info().has_accel)
      throw io::InputError(reader.name(), 0, 0,
                           "--align needs accelerometer columns next to the magnetometer's (like "
                           "ax,ay,az or acc_x); name them with --accel-columns");
    mag.push_back(row.mag);
    accel->push_back(row.accel);
  }
  in->info = reader.info();
  take_log_units(reader, in);
  return mag;
}

// Adds the magnetometer-to-accelerometer rotation to the record, and prints it unless quiet.
bool add_alignment(io::CalibrationRecord* rec, std::span<const Eigen::Vector3d> mag,
                   std::span<const Eigen::Vector3d> accel, bool print) {
  std::vector<Eigen::Vector3d> m_cal(mag.size());
  for (std::size_t i = 0; i < mag.size(); ++i) m_cal[i] = rec->calibration.apply(mag[i]);
  const core::AlignmentResult al = core::fit_alignment(m_cal, accel);
  if (!core::usable(al.status)) {
    fmt::print(stderr,
               "magcal fit: refused ({}): the mag-accel alignment needs varied attitudes (tilt "
               "the device in all directions, not only a flat turn)\n",
               core::to_string(al.status));
    return false;
  }
  const auto& r = al.r_accel_mag;
  rec->extra["alignment"] = {
      {r(0, 0), r(0, 1), r(0, 2)}, {r(1, 0), r(1, 1), r(1, 2)}, {r(2, 0), r(2, 1), r(2, 2)}};
  rec->extra["alignment_quality"] = {{"dip_deg", al.dip_deg},
                                     {"dip_std_deg", al.dip_std_deg},
                                     {"dip_std_unaligned_deg", al.dip_std_identity_deg},
                                     {"iterations", al.iterations},
                                     {"status", core::to_string(al.status)}};
  if (!al.r_axis_aligned.isIdentity()) {
    // v_accel[i] = sign * v_mag[source]: the magnetometer remap that matches the accelerometer.
    std::string remap;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j)
        if (al.r_axis_aligned(i, j) != 0)
          remap +=
              fmt::format("{}{}{}", i ? "," : "", al.r_axis_aligned(i, j) < 0 ? "-" : "", "xyz"[j]);
    fmt::print(stderr,
               "magcal fit: note: the magnetometer's axes are flipped or swapped against the "
               "accelerometer's (common on ICM-20948 and LSM9DS1 boards); the alignment includes "
               "it, or fit with {} to put the magnetometer in the accelerometer's frame\n",
               suggestion(fmt::format("{} {}", option_name(Opt::kAxes), remap)));
    rec->extra["alignment_quality"]["axis_remap"] = remap;
  }
  if (print)
    fmt::print(stderr,
               "magcal fit: alignment (v_accel = R v_mag) found: dip {:.2f} deg, spread {:.3f} deg "
               "(without it {:.3f} deg)\n",
               al.dip_deg, al.dip_std_deg, al.dip_std_identity_deg);
  return true;
}

// What run_fit knows once the command line is checked: the reader's options and, with --location
// and --date, the geomagnetic model's field strength and inclination.
struct Prepared {
  io::ReaderOptions reader;
  pipeline::FitOptions fit;
  std::optional<double> model_field;  ///< the model's F, in --units
  std::optional<double> model_dip;    ///< its inclination, degrees
  /// The units the model's field is given in: --units, else the unit the input's format fixes
  /// (a ULog's gauss, a DataFlash log's mG, a capture's uT), else uT.
  std::string model_units = "uT";
};

// The units the geomagnetic model's field is given in: --units, else the unit the input's format
// fixes (detected from its first bytes, before it is read: the samples are then in it), else uT
// (the field strength's units then, not the input's: W is scaled to it).
std::string model_units(const FitArgs& a) {
  if (!a.units.empty()) return a.units;
  if (a.sensor == "mag")
    if (const auto u = format_units(io::detect_file_format(a.in.file))) return *u;
  return "uT";
}

// Warnings for options given that the method or the other options leave unused.
void warn_ignored(const FitArgs& a, pipeline::Method method) {
  using M = pipeline::Method;
  const char* name = pipeline::to_string(method);
  const std::string_view m = option_name(Opt::kMethod);
  const auto only = [&](Opt o, bool applies, const std::string& where) {
    if (a.was_given(o) && !applies)
      fmt::print(stderr, "magcal fit: warning: {} applies only to {}; ignored with {} {}\n",
                 option_name(o), where, m, name);
  };
  only(Opt::kRobust, method == M::kMl, fmt::format("{} ml", m));
  only(Opt::kModel, method == M::kMl, fmt::format("{} ml", m));
  only(Opt::kFixRadius, method == M::kSphereNewton, fmt::format("{} sphere-newton", m));
  only(Opt::kForgettingFactor, method == M::kEllipsoidRls, fmt::format("{} ellipsoid-rls", m));
  only(Opt::kMaxIterations, method == M::kMl || method == M::kSphereNewton,
       fmt::format("{} ml and sphere-newton", m));
  for (const Opt o : {Opt::kGeomagModel})
    if (a.was_given(o) && a.location.empty())
      fmt::print(stderr, "magcal fit: warning: {} is used only with {} and {}; ignored\n",
                 option_name(o), option_name(Opt::kLocation), option_name(Opt::kDate));
}

// Checks the command line; returns an exit code, or -1 to go on.
int prepare(FitArgs& a, Prepared* p) {
  const auto usage = [](const std::string& m) {
    fmt::print(stderr, "magcal fit: error: {}\n", m);
    return kExitUsage;
  };
  if (a.counts_per_gauss && a.units != "counts")
    return usage("--counts-per-gauss is the scale of raw counts: pass it with --units counts");
  if (a.compare && (!a.output.empty() || !a.report.empty()))
    return usage(fmt::format(
        "{} writes no calibration and no report: drop {}, or fit with one method to write it",
        "--compare", a.output.empty() ? "--report" : "-o"));
  try {
    p->reader = a.in.reader_options();
    check_column_list("--accel-columns", a.accel_columns);
    (void)parse_rows(a.rows);
    if (!a.location.empty() || !a.date.empty()) {
      static const std::map<std::string, double> per_nt = {
          {"nT", 1.0}, {"uT", 1e-3}, {"mT", 1e-6}, {"T", 1e-9}, {"gauss", 1e-5}, {"mG", 1e-2}};
      if (a.location.empty() || a.date.empty())
        throw std::invalid_argument("--location and --date go together");
      if (a.fit.field_strength)
        throw std::invalid_argument("give either --field-strength or --location with --date");
      if (a.units == "counts" && !a.counts_per_gauss)
        throw std::invalid_argument(
            "--units counts: the geomagnetic model's field strength has no value in counts "
            "without the sensor's scale; pass --counts-per-gauss N (its datasheet's "
            "sensitivity), give the units the samples are in (nT, uT, mT, T, gauss, mG), or -F F "
            "instead of --location");
      p->model_units = model_units(a);
      const core::FieldResult f =
          local_field("fit", parse_location(a.location), a.date, a.geomag_model);
      p->model_field = a.units == "counts" ? f.value.f_nt * 1e-5 * *a.counts_per_gauss
                                           : f.value.f_nt * per_nt.at(p->model_units);
      p->model_dip = f.value.inclination_deg;
      a.fit.field_strength = *p->model_field;
      if (!a.quiet)
        fmt::print(stderr, "magcal fit: field strength {:.6g} {} from {} at {} on {}\n",
                   *p->model_field, p->model_units, a.geomag_model, a.location, a.date);
    }
  } catch (const std::invalid_argument& e) {
    return usage(e.what());
  }
  if (a.sensor == "accel" && !a.location.empty())
    fmt::print(stderr,
               "magcal fit: note: --location sets a magnetic field strength; ignored for "
               "--sensor accel\n");
  // The fitting options are checked by the pipeline (one set of rules); flag_message names the
  // flags.
  p->fit = a.fit.options();
  if (!a.compare) warn_ignored(a, p->fit.method);
  try {
    pipeline::validate(p->fit);
  } catch (const pipeline::OptionsError& e) {
    return usage(flag_message(e));
  }
  return -1;
}

// Streamed: the rows of --rows only, at most --max-samples of them kept (a coverage-balanced
// selection beyond that), the streaming methods updated on every row.
void read_streamed(const FitArgs& a, const Prepared& p, FitInput* in) {
  io::InputReader reader(a.in.file, p.reader);
  print_input_warnings("fit", reader, a.quiet);
  io::BoundedSampleSet set(a.max_samples);
  pipeline::StreamingFit stream(p.fit);
  io::Row row;
  std::size_t rows_read = 0;
  while (reader.next(row)) {
    ++rows_read;
    if (rows_read < in->range.first) continue;
    if (rows_read > in->range.last) break;
    set.add(row.mag);
    if (stream.active()) stream.update(row.mag);
  }
  in->info = reader.info();
  in->columns = in->info.mag_column_names;
  take_log_units(reader, in);
  check_rows(a.rows, in->range, rows_read);
  if (set.thinned()) {
    in->kept_rows = set.rows();
    for (auto& r : in->kept_rows) r += in->range.first - 1;
    if (!a.quiet)
      fmt::print(stderr,
                 "magcal fit: note: {} rows read; kept a coverage-balanced selection of {} "
                 "(--max-samples){}\n",
                 set.seen(), set.samples().size(),
                 stream.active() ? fmt::format("; {} saw every row", a.fit.method) : "");
  }
  in->samples = std::move(set.samples());
  if (stream.active()) in->streamed = stream.result();
}

// Reads the input as the options ask. Throws io::InputError, std::invalid_argument.
void read_input(const FitArgs& a, const Prepared& p, FitInput* in) {
  in->range = parse_rows(a.rows);
  if (a.sensor == "accel") {
    in->samples = read_accelerometer(a, p.reader, &in->info, &in->columns);
    select_rows(a.rows, in->range, &in->samples, &in->accel);
  } else if (a.align) {
    in->samples = read_both(a, p.reader, in);
    in->columns = in->info.mag_column_names;
    select_rows(a.rows, in->range, &in->samples, &in->accel);
  } else if (a.max_samples == 0 && a.rows.empty()) {
    // Every row, in one bulk read (split over the cores for a regular file).
    io::InputReader reader(a.in.file, p.reader);
    print_input_warnings("fit", reader, a.quiet);
    reader.read_all(&in->samples);
    in->info = reader.info();
    take_log_units(reader, in);
    in->columns = in->info.mag_column_names;
  } else {
    read_streamed(a, p, in);
  }
}

void print_read_note(const FitArgs& a, const FitInput& in) {
  const auto& info = in.info;
  fmt::print(stderr, "magcal fit: read {} {} samples from {} (columns {}, {}, {}",
             in.samples.size(), a.sensor == "accel" ? "accelerometer" : "magnetometer",
             a.in.display_name(), in.columns[0], in.columns[1], in.columns[2]);
  if (info.preamble_lines > 0)
    fmt::print(stderr, "; skipped {} preamble line{}", info.preamble_lines,
               info.preamble_lines == 1 ? "" : "s");
  if (info.bad_rows_skipped > 0)
    fmt::print(stderr, "; skipped {} unreadable row{} (first at line {})", info.bad_rows_skipped,
               info.bad_rows_skipped == 1 ? "" : "s", info.first_bad_line);
  if (!a.rows.empty())
    fmt::print(stderr, "; kept rows {} to {}", in.range.first,
               in.range.first + in.samples.size() - 1);
  fmt::print(stderr, ")\n");
}

// Notices about the accepted fit: the accelerometer's scale, the iteration limit, and the data's
// field strength against the geomagnetic model's.
void print_fit_notes(const FitArgs& a, const Prepared& p, const pipeline::Outcome& out) {
  const pipeline::MethodRun& run = out.run;
  if (a.sensor == "accel" && !a.fit.field_strength && !a.quiet)
    fmt::print(stderr, "magcal fit: accelerometer: |a| = {} ({}); --field-strength G to change\n",
               out.accelerometer_in_g ? 1.0 : 9.80665,
               out.accelerometer_in_g ? "the data are in g" : "standard gravity, m/s^2");
  if (run.status == core::FitStatus::kMaxIterations) {
    pipeline::Remedy more;
    for (const auto& f : out.verdict.findings)
      if (f.criterion == pipeline::Verdict::Criterion::kIterationLimit) more = f.remedy;
    fmt::print(stderr,
               "magcal fit: warning: stopped at the iteration limit ({}) before the stopping "
               "rule was met{}\n",
               run.iterations, remedy_hint(more, Command::kFit, run.method));
  }
  if (!p.model_field) return;
  // The fit's own scale (det W = 1) is the field in the input's units: when the input is already
  // in --units it should agree with the model.
  const double ratio = run.fitted_field_strength / *p.model_field;
  if (std::fabs(ratio - 1.0) > 0.1 && ratio > 0.5 && ratio < 2.0)
    fmt::print(stderr,
               "magcal fit: warning: the data's field strength {:.4g} differs from the model's "
               "{:.4g} {} by {:.0f} %: a magnetically disturbed site, the wrong --units, or a "
               "sensor scale error\n",
               run.fitted_field_strength, *p.model_field, p.model_units, 100.0 * (ratio - 1.0));
  else if (!(ratio > 0.5 && ratio < 2.0) && !a.units.empty())
    fmt::print(stderr,
               "magcal fit: warning: the data's field strength {:.4g} is {:.3g} times the "
               "model's {:.4g} {}: the samples are not in --units {} (check the units, or "
               "--counts-per-gauss); W is scaled to the model's field\n",
               run.fitted_field_strength, ratio, *p.model_field, a.units, a.units);
  else if (!(ratio > 0.5 && ratio < 2.0) && !a.quiet)
    fmt::print(stderr,
               "magcal fit: note: the input is not in {0} (field {1:.4g} against {2:.4g}); W is "
               "scaled so that the output is in {0}, |m_cal| = {2:.4g}\n",
               p.model_units, run.fitted_field_strength, *p.model_field);
}

// Writes --report and -o; returns an exit code, or -1 to go on.
int write_outputs(const FitArgs& a, const io::CalibrationRecord& rec, const pipeline::Outcome& out,
                  std::span<const Eigen::Vector3d> samples, bool write) {
  try {
    if (!a.report.empty()) {
      io::ReportInput ri = pipeline::report_input(rec, samples, a.in.display_name());
      ri.coverage = out.coverage;
      ri.quality_summary = pipeline::quality_summary(out);
      if (!out.outliers.rejected.empty()) ri.rejected = out.outliers.rejected;
      io::write_report(a.report, ri);
    }
    if (write) io::write_file_atomically(a.output, io::to_json_string(rec) + "\n");
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal fit: error: {}\n", e.what());
    return kExitOutput;
  }
  return -1;
}

// The pipeline's options for the samples read.
pipeline::CalibrateOptions calibrate_options(const FitArgs& a, const Prepared& p,
                                             const FitInput& in) {
  pipeline::CalibrateOptions o;
  o.fit = p.fit;
  o.sensor =
      a.sensor == "accel" ? pipeline::Sensor::kAccelerometer : pipeline::Sensor::kMagnetometer;
  o.dip_deg = a.dip ? *a.dip : p.model_dip ? *p.model_dip : 60.0;
  o.first_row = in.range.first;
  o.rows = in.kept_rows;
  return o;
}

// The input's units and frame, recorded in the calibration only when known: --units given, or
// fixed by the input's format (--units wins, with a warning when they differ).
// `warn`: say so when they differ (once per run: --compare records every method).
void record_units(const FitArgs& a, const FitInput& in, io::CalibrationRecord* rec,
                  bool warn = true) {
  if (in.mag_frame) rec->frame = *in.mag_frame;
  if (warn && in.mag_units && !a.units.empty() && *in.mag_units != a.units)
    fmt::print(stderr,
               "magcal fit: warning: {}: the input's format gives its samples in {}, and --units "
               "says {}; recording {} (drop --units to record the format's)\n",
               a.in.display_name(), *in.mag_units, a.units, a.units);
  if (a.units.empty() && in.mag_units) rec->units = *in.mag_units;
  if (a.units.empty()) return;
  rec->units = a.units;
  rec->counts_per_gauss = a.counts_per_gauss;
}

// --compare: every method through the whole pipeline (gate and verdict included), as a table or
// with --json as {"format": "magcal-compare", "methods": [...]}: each method's calibration record,
// or its refusal. Exit code: 0 when a method is accepted and not poor, 6 when the best is poor, 4
// when every method is refused.
int run_compare(const FitArgs& a, const Prepared& p, const FitInput& in) {
  const std::span<const Eigen::Vector3d> samples(in.samples);
  nlohmann::json methods = nlohmann::json::array();
  if (!a.json)
    fmt::print("{:<14} {:<9} {:>34} {:>11} {:>9} {:>9} {:>5}  {:<16} {}\n", "method", "model",
               "hard iron b", "F", "rms %", "std %", "iter", "status", "verdict");
  int best = 3;         // 0 good, 1 acceptable, 2 poor, 3 refused
  bool warned = false;  // about --units against the format's, once
  for (const auto method : pipeline::kAllMethods) {
    pipeline::CalibrateOptions o = calibrate_options(a, p, in);
    o.fit.method = method;
    o.find_remedies = false;
    const pipeline::Outcome out = pipeline::calibrate(samples, o);
    const char* name = pipeline::to_string(method);
    if (!out.accepted()) {
      const std::string verdict =
          fmt::format("refused ({})", pipeline::to_string(out.refusal.kind));
      methods.push_back(
          {{"method", name},
           {"refusal",
            {{"kind", pipeline::to_string(out.refusal.kind)}, {"message", out.refusal.message}}}});
      if (!a.json)
        fmt::print("{:<14} {:<9} {:>34} {:>11} {:>9} {:>9} {:>5}  {:<16} {}\n", name, "-", "-", "-",
                   "-", "-", out.run.iterations, core::to_string(out.run.status), verdict);
      continue;
    }
    best = std::min(best, static_cast<int>(out.verdict.rating));
    const pipeline::InputDescription desc{a.in.display_name(), in.columns, p.reader.axes, o.sensor};
    io::CalibrationRecord rec = pipeline::make_record(out, desc);
    record_units(a, in, &rec, /*warn=*/!warned);
    warned = true;
    methods.push_back(io::to_json(rec));
    if (a.json) continue;
    const auto& c = out.calibration();
    fmt::print(
        "{:<14} {:<9} {:>34} {:>11.5g} {:>9.3f} {:>9.3f} {:>5}  {:<16} {}\n", name,
        core::to_string(c.model),
        fmt::format("[{:.5g}, {:.5g}, {:.5g}]", c.hard_iron.x(), c.hard_iron.y(), c.hard_iron.z()),
        c.field_strength, out.residuals.rms_percent, out.residuals.std_percent, out.run.iterations,
        core::to_string(out.run.status), pipeline::to_string(out.verdict.rating));
  }
  if (a.json)
    fmt::print(
        "{}\n",
        nlohmann::json{{"format", "magcal-compare"}, {"version", 1}, {"methods", methods}}.dump(2));
  return best == 3 ? kExitRefused : best == 2 ? kExitPoor : kExitOk;
}

// The pipeline on the samples read, then the outputs.
int fit_and_report(const FitArgs& a, const Prepared& p, const FitInput& in) {
  const std::string display = a.in.display_name();
  const std::span<const Eigen::Vector3d> span(in.samples);
  const pipeline::CalibrateOptions o = calibrate_options(a, p, in);
  const pipeline::Outcome out = pipeline::calibrate(span, o, in.streamed ? &*in.streamed : nullptr);
  if (!out.warning.empty())
    fmt::print(stderr, "magcal fit: warning: {}: {}\n", display, out.warning);
  if (!out.accepted()) {
    fmt::print(stderr, "magcal fit: refused ({}): {}: {}\n", pipeline::to_string(out.refusal.kind),
               display, refusal_message(out.refusal, Command::kFit, o.fit.method));
    return kExitRefused;
  }
  print_fit_notes(a, p, out);
  pipeline::InputDescription desc{display, in.columns, p.reader.axes, o.sensor};
  io::CalibrationRecord rec = pipeline::make_record(out, desc);
  record_units(a, in, &rec);
  if (a.align && !add_alignment(&rec, span, in.accel, !a.quiet)) return kExitRefused;
  const bool poor = out.verdict.rating == pipeline::Verdict::Rating::kPoor;
  const bool write = !a.output.empty() && (!poor || a.accept_poor);
  if (const int rc = write_outputs(a, rec, out, span, write); rc >= 0) return rc;
  if (a.json) {
    fmt::print("{}\n", io::to_json_string(rec));
  } else {
    print_text(rec, out);
    print_quality(out);
    if (write) fmt::print("written to      {}\n", a.output);
  }
  if (!poor) return kExitOk;
  if (!a.quiet)
    fmt::print(stderr, "magcal fit: verdict poor: {}: {}\n", display,
               reason_message(out.verdict, out.verdict.worst(), Command::kFit, out.run.method));
  if (!a.output.empty() && !a.accept_poor)
    fmt::print(stderr,
               "magcal fit: {} not written: the calibration is poor (pass --accept-poor to "
               "write it anyway)\n",
               a.output);
  return kExitPoor;
}

int run_fit(FitArgs a) {
  if (const int rc = check_output_paths("fit", {{"input FILE", a.in.file}},
                                        {{"-o", a.output}, {"--report", a.report}});
      rc >= 0)
    return rc;
  Prepared p;
  if (const int rc = prepare(a, &p); rc >= 0) return rc;
  FitInput in;
  try {
    read_input(a, p, &in);
  } catch (const io::InputError& e) {
    fmt::print(stderr, "magcal fit: error: {}\n", input_error_message(e));
    return kExitInput;
  } catch (const std::invalid_argument& e) {  // e.g. a malformed --columns or --rows
    fmt::print(stderr, "magcal fit: error: {}\n", e.what());
    return kExitUsage;
  }
  if (!a.quiet) print_read_note(a, in);
  try {
    if (a.compare) return run_compare(a, p, in);
    return fit_and_report(a, p, in);
  } catch (const pipeline::OptionsError& e) {
    fmt::print(stderr, "magcal fit: error: {}\n", flag_message(e));
    return kExitUsage;
  }
}

// Registers -o, the sensor and alignment options and the geomagnetic model for F, in the --help
// order.
void add_sensor_and_field_options(CLI::App* cmd, FitArgs* args) {
  cmd->add_option("-o,--output", args->output,
                  "Write the calibration JSON here (atomically: a failed run leaves an existing\n"
                  "file untouched)");
  cmd->add_option("--sensor", args->sensor,
                  "mag (default) or accel: calibrate the accelerometer with the same fitters\n"
                  "(|a| = g: 9.80665, or 1 for data in g, or --field-strength)")
      ->check(CLI::IsMember({"mag", "accel"}))
      ->capture_default_str();
  cmd->add_flag("--align", args->align,
                "Also estimate the rotation from the magnetometer to the accelerometer frame\n"
                "(needs both sensors' columns and varied attitudes); written as \"alignment\"\n"
                "and applied by 'magcal heading'");
  cmd->add_option(
      "--accel-columns", args->accel_columns,
      "Accelerometer columns for --sensor accel and --align (names or 1-based indices)");
  add_place_options(cmd, {&args->location, &args->date, &args->geomag_model},
                    "LAT,LON[,ALT_KM]: with --date, take the field strength from the geomagnetic\n"
                    "model (in --units) and warn when the data disagree with it",
                    /*old_model_alias=*/false);
  add_units_option(cmd, &args->units,
                   "Units of the raw samples, recorded in the calibration (\"units\") for\n"
                   "'magcal export'; with --location the model's field strength is given in\n"
                   "them (default there: uT, the output's units; counts: with --counts-per-gauss)");
  add_counts_per_gauss_option(cmd, &args->counts_per_gauss,
                              "With --units counts: the sensor's raw counts per gauss (its\n"
                              "datasheet's sensitivity), recorded as \"counts_per_gauss\"");
}

// Registers --robust, the sample selection (--rows, --max-samples), --dip and the output and
// report switches, in the --help order.
void add_selection_and_output_options(CLI::App* cmd, FitArgs* args) {
  add_robust_option(cmd, &args->fit.robust);
  cmd->add_option("--rows", args->rows,
                  "FIRST:LAST: fit only these sample rows (1-based, inclusive; either side may be\n"
                  "empty), e.g. a window before or after a disturbance");
  add_max_samples_option(
      cmd, &args->max_samples,
      "Bounded memory: keep at most N samples (a coverage-balanced selection once\n"
      "the input has more rows; minmax and ellipsoid-rls still see every row);\n"
      "0 = keep all (default). About 40 bytes per kept sample");
  add_dip_option(cmd, &args->dip,
                 "Inclination (deg) for the predicted heading error; default: from --location\n"
                 "and --date, else 60");
  cmd->add_flag("--accept-poor", args->accept_poor,
                "Write -o even when the verdict is poor (the exit code is still 6)");
  cmd->add_option("--report", args->report,
                  "Also write an HTML report with plots (self-contained; docs/report.md)");
  cmd->add_flag("--json", args->json, "Print the calibration as JSON instead of text");
  cmd->add_flag("--compare", args->compare, "Run every method and print a comparison table");
  add_quiet_flag(cmd, &args->quiet);
}

}  // namespace

void add_fit_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<FitArgs>();
  CLI::App* cmd = app.add_subcommand(
      "fit",
      "Fit a calibration to raw magnetometer samples.\n\n"
      "Input: CSV, TSV, semicolon or whitespace separated; a header row is recognised by names\n"
      "such as mx,my,mz / mag_x / magX / 'Magnetometer X (uT)' (or x,y,z); headerless 3-column\n"
      "files are x,y,z. Leading preamble lines, '#' comments and blank lines are skipped.\n\n"
      "Methods: ml (default; maximum-likelihood geometric fit, Levenberg-Marquardt),\n"
      "ellipsoid (algebraic, full soft iron), ellipsoid-rls (the seed's recursive least\n"
      "squares, axis-aligned), sphere-newton (hard iron only, Gauss-Newton), minmax (per-axis\n"
      "extremes). Exit codes: 0 ok, 2 usage, 3 bad input, 4 refused (data cannot support the\n"
      "fit; the message says why), 5 output not written, 6 fitted but the verdict is poor\n"
      "(the output is written only with --accept-poor).\n\n"
      "Quality: the report lists coverage, rejected samples (robust loss), the 1-sigma\n"
      "uncertainty of b and W, the predicted heading error and a verdict (good, acceptable,\n"
      "poor) with its reasons (docs/quality.md).");
  add_input_options(cmd, &args->in);
  add_fitting_options(cmd, &args->fit);
  add_sensor_and_field_options(cmd, args.get());
  add_selection_and_output_options(cmd, args.get());
  cmd->callback([cmd, args, exit_code]() {
    // The options given, for the warnings about those the method ignores.
    for (const Opt o : {Opt::kRobust, Opt::kModel, Opt::kFixRadius, Opt::kForgettingFactor,
                        Opt::kMaxIterations, Opt::kGeomagModel, Opt::kUnits})
      if (cmd->count(std::string(option_name(o))) > 0) args->given.push_back(o);
    *exit_code = run_fit(*args);
  });
}

}  // namespace magcal::cli
