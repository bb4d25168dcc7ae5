// magcal heading: compass heading for every sample (seed eq. 1 and 2, corrected).
#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>

#include "accel_file.hpp"
#include "advice.hpp"
#include "commands.hpp"
#include "geomag_options.hpp"
#include "heading_orientation.hpp"
#include "input_hints.hpp"
#include "input_options.hpp"
#include "kept_columns.hpp"
#include "load_samples.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct HeadingArgs {
  std::string calibration;
  InputArgs in;  ///< FILE, --columns, --axes (the input remap, as in apply), --skip-bad-rows
  std::string accel_columns;
  std::string frame = "ned";
  std::string mag_axes, accel_axes;
  std::string tilt = "standard";
  std::optional<double> declination_deg;
  std::string location, date, model = "wmm2025";
  std::string output;
  std::string keep_columns, accel_file, time_column;
  bool quiet = false;
  bool geomag_model_given = false;  ///< --geomag-model given (ignored without --location)
  OrientationArgs orient;           ///< --gyro-columns, --gyro-units, --filter, --rate, --dip
};

// The remap from the sensor's (calibrated) axes to the NED body frame: an explicit --*-axes, or
// the --frame preset (enu: x right, y forward, z up -> NED x = y, y = x, z = -z).
io::AxisRemap body_remap(std::string_view flag, const std::string& explicit_axes,
                         const std::string& frame) {
  if (!explicit_axes.empty()) return parse_axes(flag, explicit_axes);
  return frame == "enu" ? io::AxisRemap::parse("y,x,-z") : io::AxisRemap{};
}

// What the heading loop needs, worked out from the arguments and the calibration file.
struct HeadingSetup {
  io::CalibrationRecord rec;
  io::ReaderOptions ro;
  io::AxisRemap mag_to_body, accel_to_body;
  std::optional<Eigen::Matrix3d> alignment;  ///< magnetometer to accelerometer frame
  core::TiltMethod method = core::TiltMethod::kStandard;
  std::optional<io::TimedSeries> accel_file;  ///< --accel-file (s.ro then reads the time too)
  std::size_t orientation_extra = 0;          ///< ro.extra_columns index of the gyroscope's x
};

// Rows written, how many of them have an unreliable heading, and how many of those an
// accelerometer that does not read gravity (core::gravity_plausible).
struct HeadingCounts {
  std::size_t rows = 0, unreliable = 0, not_gravity = 0;
  std::size_t outside = 0;  ///< --accel-file: rows outside the accelerometer's time span
  std::string span;         ///< --accel-file: that span, for the warning
  std::size_t tilted = 0, upside_down = 0;  ///< rows with a roll, and with |roll| >= 150 deg
  std::size_t fast_gyro = 0;  ///< rows with a gyroscope above 35 rad/s (probably deg/s)
};

// --location with --date: the declination from the geomagnetic model into a->declination_deg.
// -1 to go on, else the exit code.
int resolve_declination(HeadingArgs* a) {
  if (a->location.empty() && a->date.empty()) return -1;
  try {
    if (a->location.empty() || a->date.empty())
      throw std::invalid_argument(
          "--location and --date go together (the declination "
          "depends on both)");
    if (a->declination_deg)
      throw std::invalid_argument("give either --declination or --location with --date");
    const core::FieldResult f =
        local_field("heading", parse_location(a->location), a->date, a->model);
    a->declination_deg = f.value.declination_deg;
    if (!a->orient.dip_deg) a->orient.dip_deg = f.value.inclination_deg;
    if (!a->quiet)
      fmt::print(stderr, "magcal heading: declination {:.2f} deg from {} at {} on {}\n",
                 *a->declination_deg, a->model, a->location, a->date);
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitUsage;
  }
  return -1;
}

// The calibration record of -c into s->rec. -1 to go on, else the exit code.
int load_record(const HeadingArgs& a, HeadingSetup* s) {
  try {
    s->rec = io::load_calibration(a.calibration);
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitInput;
  }
  return -1;
}

// The reader options (in the calibration's frame) and the remaps to the body frame into s.
// -1 to go on, else the exit code.
int setup_reader(const HeadingArgs& a, HeadingSetup* s) {
  try {
    s->ro = a.in.reader_options();
    check_column_list("--accel-columns", a.accel_columns);
    (void)KeptColumns(a.keep_columns);  // a malformed --keep-columns is refused before reading
    if (a.accel_file.empty()) s->ro.accel_columns = a.accel_columns;  // else they are its
    if (!a.accel_file.empty()) s->ro.extra_columns = {time_columns(a.time_column)[0]};
    s->orientation_extra = add_orientation_columns(a.orient, a.time_column, &s->ro.extra_columns);
    // The calibration applies in the frame it was fitted in: repeat fit's --axes unless given.
    auto& extra = s->rec.extra;
    if (a.in.axes.empty() && extra.contains("input") && extra["input"].contains("axes"))
      s->ro.axes = parse_axes(fmt::format("{}: \"input\".\"axes\"", a.calibration),
                              extra["input"]["axes"].get<std::string>());
    s->mag_to_body = body_remap("--mag-axes", a.mag_axes, a.frame);
    s->accel_to_body = body_remap("--accel-axes", a.accel_axes, a.frame);
  } catch (const std::exception& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitUsage;
  }
  return -1;
}

// The calibration's "alignment" rotation into s, when it has one. With an alignment the
// calibrated field is first rotated into the accelerometer frame and then shares the
// accelerometer's remap to the body frame. -1 to go on, else the exit code.
int load_alignment(const HeadingArgs& a, HeadingSetup* s) {
  if (!s->rec.extra.contains("alignment")) return -1;
  try {
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = s->rec.extra["alignment"].at(i).at(j).get<double>();
    if (!r.allFinite() || (r.transpose() * r - Eigen::Matrix3d::Identity()).norm() > 1e-6 ||
        r.determinant() < 0)
      throw std::invalid_argument("not a rotation");
    s->alignment = r;
    s->mag_to_body = s->accel_to_body;
  } catch (const std::exception& e) {
    fmt::print(stderr,
               "magcal heading: error: {}: \"alignment\" must be a 3x3 rotation matrix ({}); "
               "fit it again with 'magcal fit --align'\n",
               a.calibration, e.what());
    return kExitInput;
  }
  return -1;
}

// --accel-file: that file's accelerometer and times into s. -1 to go on, else the exit code.
int load_accel_file(const HeadingArgs& a, HeadingSetup* s) {
  if (a.accel_file.empty()) return -1;
  try {
    s->accel_file = read_accel_file(a.accel_file, a.accel_columns, time_columns(a.time_column)[1],
                                    a.in.skip_bad_rows);
  } catch (const io::InputError& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", time_input_error_message(e, true));
    return kExitInput;
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitUsage;
  }
  return -1;
}

// The CSV header, after a notice on standard error when the input has no accelerometer.
// `prefix`: the kept and interpolated columns' names, each followed by a comma.
void print_heading_header(std::FILE* out, const io::InputReader& reader, bool accel,
                          bool declination, const std::string& prefix) {
  if (!accel)
    fmt::print(stderr,
               "magcal heading: no accelerometer columns in {}: level heading only (seed "
               "eq. 1), tilt is not compensated; pitch_deg and roll_deg are left empty\n",
               reader.name());
  fmt::print(out, "{}heading_deg,pitch_deg,roll_deg,dip_deg{},reliable\n", prefix,
             declination ? ",true_heading_deg" : "");
}

// The row's calibrated field in the body frame.
Eigen::Vector3d body_field(const HeadingSetup& s, const io::Row& row) {
  const Eigen::Vector3d m_cal = s.rec.calibration.apply(row.mag);
  return s.mag_to_body.apply(s.alignment ? (*s.alignment * m_cal).eval() : m_cal);
}

// The heading of one row: calibrated, remapped to the body frame, tilt-compensated with the
// accelerometer when there is one.
core::Heading row_heading(const HeadingSetup& s, const io::Row& row, bool accel) {
  const Eigen::Vector3d m_body = body_field(s, row);
  return accel ? core::tilt_compensated_heading<double>(m_body, s.accel_to_body.apply(row.accel),
                                                        s.method)
               : core::level_heading<double>(m_body);
}

// One CSV row: heading, pitch, roll (empty without accelerometer), dip, the true heading with a
// declination, reliable.
void print_heading_row(std::FILE* out, const core::Heading& h, bool accel,
                       std::optional<double> declination_deg) {
  if (accel)
    fmt::print(out, "{:.3f},{:.3f},{:.3f},{:.3f}", h.heading_deg, h.attitude.pitch_deg,
               h.attitude.roll_deg, h.dip_deg);
  else
    fmt::print(out, "{:.3f},,,{:.3f}", h.heading_deg, h.dip_deg);
  if (declination_deg) fmt::print(out, ",{:.3f}", core::wrap_360(h.heading_deg + *declination_deg));
  fmt::print(out, ",{}\n", h.reliable ? 1 : 0);
}

// Reads every row of the input and writes the header and its heading to out, counting the rows;
// throws on unreadable input or a failed write.
HeadingCounts write_headings(const HeadingArgs& a, const HeadingSetup& s, std::FILE* out) {
  HeadingCounts counts;
  io::InputReader reader(a.in.file, s.ro);
  print_input_warnings("heading", reader, a.quiet);
  io::Row row;
  KeptColumns kept(a.keep_columns);
  std::optional<AccelByTime> by_time;
  bool first = true, accel = false;
  std::optional<HeadingOrientation> orient;
  while (reader.next(row)) {
    if (first) {
      accel = s.accel_file || reader.info().has_accel;
      kept.resolve(reader.info(), triad_columns(reader.info(), !s.accel_file), reader.name());
      if (s.accel_file) by_time.emplace(*s.accel_file, reader.info(), reader.name());
      orient.emplace(a.orient, s.orientation_extra, s.rec.calibration.field_strength,
                     s.accel_to_body);
      if (!orient->resolve(reader.info(), accel, reader.name())) orient.reset();
      print_heading_header(out, reader, accel, a.declination_deg.has_value(),
                           kept.header() + (by_time ? "accel_x,accel_y,accel_z," : "") +
                               (orient ? HeadingOrientation::header() : ""));
      first = false;
    }
    kept.write_fields(out, row.text);
    bool in_span = true;
    if (by_time) {  // the accelerometer at this row's time, printed before the heading
      const io::SeriesInterpolator::Sample at = by_time->at(row);
      row.accel = at.value;
      in_span = at.inside;
      fmt::print(out, "{:.9g},{:.9g},{:.9g},", at.value.x(), at.value.y(), at.value.z());
    }
    core::Heading h = row_heading(s, row, accel);
    if (orient) {  // the gyro-aided orientation replaces the per-sample compass's angles
      h = orient->update(row, body_field(s, row), s.accel_to_body.apply(row.accel), h);
      fmt::print(out, "{}", orient->fields());
    }
    if (accel && !core::gravity_plausible<double>(row.accel)) {
      h.reliable = false;
      ++counts.not_gravity;
    }
    if (!h.reliable) ++counts.unreliable;
    if (!in_span) h.reliable = false;
    print_heading_row(out, h, accel, a.declination_deg);
    ++counts.rows;
    if (accel) {
      ++counts.tilted;
      if (std::fabs(h.attitude.roll_deg) >= 150.0) ++counts.upside_down;
    }
  }
  if (orient && orient->gyro_units() == "rad/s") counts.fast_gyro = orient->fast_rows();
  if (by_time) {
    by_time->finish();
    counts.outside = by_time->rows_outside();
    counts.span = by_time->span();
  }
  if (std::fflush(out) != 0) throw std::system_error(errno, std::generic_category(), "write");
  return counts;
}

// The headings to -o (atomically) or standard output, counted into *counts. -1 when written,
// else the exit code (0 when standard output was closed early).
int write_output(const HeadingArgs& a, const HeadingSetup& s, HeadingCounts* counts) {
  std::optional<io::AtomicFileWriter> file;
  std::FILE* out = stdout;
  try {
    if (!a.output.empty()) {
      file.emplace(a.output);
      out = file->stream();
    }
    *counts = write_headings(a, s, out);
    if (file) file->commit();
  } catch (const io::InputError& e) {
    const bool gyro = e.kind() == io::InputErrorKind::kMissingExtraColumn &&
                      std::string_view(e.what()).find("no gyroscope column") != std::string::npos;
    fmt::print(stderr, "magcal heading: error: {}\n",
               gyro ? std::string(e.what()) + " (check --gyro-columns)"
                    : time_input_error_message(e, false));
    return kExitInput;
  } catch (const std::invalid_argument& e) {  // --keep-columns naming no column of the file
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitUsage;
  } catch (const std::system_error& e) {
    if (e.code().value() == EPIPE) return kExitOk;
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitOutput;
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal heading: error: {}\n", e.what());
    return kExitOutput;
  }
  return -1;
}

// Most rows rolled near +-180 degrees: an upside-down device, or an ENU accelerometer (level reads
// +g on z) read as NED; the other --frame undoes it (unless explicit remaps were given).
void warn_upside_down(const HeadingArgs& a, const HeadingCounts& counts) {
  if (counts.tilted == 0 || 2 * counts.upside_down <= counts.tilted) return;
  const bool explicit_axes = !a.accel_axes.empty() || !a.mag_axes.empty();
  const std::string frame = option_name(Opt::kFrame, Command::kHeading).data();
  fmt::print(
      stderr,
      "magcal heading: warning: {} of {} rows have a roll within 30 degrees of 180: the "
      "device was upside down, or its axes are {} read as {}{}\n",
      counts.upside_down, counts.tilted, a.frame == "ned" ? "ENU (z up)" : "NED (z down)",
      a.frame == "ned" ? "NED" : "ENU",
      explicit_axes
          ? ""
          : fmt::format(" (try {})",
                        suggestion(fmt::format("{} {}", frame, a.frame == "ned" ? "enu" : "ned"))));
}

// magcal heading: the exit code.
int run_heading(HeadingArgs a) {
  if (const int rc = check_output_paths(
          "heading",
          {{"-c", a.calibration}, {"input FILE", a.in.file}, {"--accel-file", a.accel_file}},
          {{"-o", a.output}});
      rc >= 0)
    return rc;
  if (a.geomag_model_given && a.location.empty())
    fmt::print(stderr, "magcal heading: warning: {} is used only with {} and {}; ignored\n",
               option_name(Opt::kGeomagModel, Command::kHeading),
               option_name(Opt::kLocation, Command::kHeading),
               option_name(Opt::kDate, Command::kHeading));
  if (!a.time_column.empty() && a.accel_file.empty() && a.orient.gyro_columns.empty() &&
      a.orient.filter != "orientation") {
    fmt::print(stderr,
               "magcal heading: error: --time-column is used with --accel-file or the "
               "orientation filter (--gyro-columns or --filter orientation)\n");
    return kExitUsage;
  }
  if (const int rc = resolve_declination(&a); rc >= 0) return rc;
  HeadingSetup s;
  if (const int rc = load_record(a, &s); rc >= 0) return rc;
  if (const int rc = setup_reader(a, &s); rc >= 0) return rc;
  if (const int rc = load_alignment(a, &s); rc >= 0) return rc;
  if (const int rc = load_accel_file(a, &s); rc >= 0) return rc;
  s.method = a.tilt == "seed" ? core::TiltMethod::kSeed : core::TiltMethod::kStandard;
  HeadingCounts counts;
  if (const int rc = write_output(a, s, &counts); rc >= 0) return rc;
  warn_upside_down(a, counts);
  if (counts.fast_gyro > 0)
    fmt::print(stderr,
               "magcal heading: warning: {} of {} rows have a gyroscope rate above 35 rad/s "
               "(2000 deg/s): its units are probably deg/s (pass --gyro-units deg/s)\n",
               counts.fast_gyro, counts.rows);
  if (counts.not_gravity > 0)
    fmt::print(stderr,
               "magcal heading: warning: {} of {} rows have a specific force |a| outside {} to {} "
               "g (in g or m/s^2): the accelerometer is dead, stuck or saturated, or the device "
               "accelerates, so its tilt is not the attitude; their heading is unreliable (column "
               "reliable = 0); check the accelerometer columns (--accel-columns) and their units\n",
               counts.not_gravity, counts.rows, core::kMinGravityRatio, core::kMaxGravityRatio);
  if (counts.unreliable > counts.not_gravity)
    fmt::print(stderr,
               "magcal heading: warning: {} of {} rows have |pitch| > {:.0f} degrees or almost "
               "no horizontal field; their heading is unreliable (column reliable = 0)\n",
               counts.unreliable - counts.not_gravity, counts.rows, core::kMaxReliablePitchDeg);
  if (counts.outside > 0)
    fmt::print(stderr,
               "magcal heading: warning: {} of {} rows lie outside the accelerometer's time span "
               "{}: the accelerometer is held at its first or last sample there, and the rows "
               "are marked reliable = 0\n",
               counts.outside, counts.rows, counts.span);
  return kExitOk;
}

}  // namespace

void add_heading_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<HeadingArgs>();
  CLI::App* cmd = app.add_subcommand(
      "heading",
      "Compass heading for every sample: applies the calibration (in the frame it was fitted\n"
      "in), remaps to the NED body frame (x forward, y right, z down), and compensates tilt with\n"
      "roll and pitch from the accelerometer (specific force: level and still reads 0,0,-g).\n"
      "Writes CSV heading_deg (magnetic, clockwise from north, [0, 360)), pitch_deg, roll_deg,\n"
      "dip_deg, true_heading_deg (with --declination) and reliable (0 when |pitch| > 80 deg).\n"
      "Conventions: docs/conventions.md.");
  cmd->add_option("-c,--calibration", args->calibration, "Calibration JSON from 'magcal fit -o'")
      ->required();
  add_input_options(cmd, &args->in);
  cmd->add_option("--accel-columns", args->accel_columns,
                  "Accelerometer columns (names or 1-based indices); default: by header name");
  auto* accel_file = cmd->add_option(
      "--accel-file", args->accel_file,
      "The accelerometer from this file (one file per sensor, like phone exports),\n"
      "linearly interpolated at each magnetometer time; --accel-columns names its columns.\n"
      "Rows outside its time span get reliable = 0");
  cmd->add_option(
      "--time-column", args->time_column,
      "With --accel-file: the time column of both files, or MAG,ACCEL (header names\n"
      "or 1-based numbers; default: seconds_elapsed, time_s, t, time, timestamp, ...).\n"
      "Both on the same clock and unit; times must increase. Also the time of the\n"
      "orientation filter (seconds; _us, _ms, _ns names in those units)");
  (void)accel_file;
  add_keep_columns_option(cmd, &args->keep_columns);
  cmd->add_option("--filter", args->orient.filter,
                  "auto: the gyro-aided orientation filter when the input has gyroscope\n"
                  "columns (docs/ahrs.md), else the per-sample compass; orientation: require it;\n"
                  "none: the per-sample compass. The filter adds q_w..q_z (body NED to east-\n"
                  "north-up), gyro_bias_*_rad_s and mag_disturbed before heading_deg")
      ->check(CLI::IsMember({"auto", "orientation", "none"}))
      ->capture_default_str();
  cmd->add_option("--gyro-columns", args->orient.gyro_columns,
                  "Gyroscope columns (names or 1-based indices); default: by header name\n"
                  "(gyr_x, gyro_x, gx, wx, ..., with _rad_s, _deg_s or _dps)");
  cmd->add_option("--gyro-units", args->orient.gyro_units,
                  "rad/s, deg/s, or auto (deg/s when the column's name says deg or dps)")
      ->check(CLI::IsMember({"auto", "rad/s", "deg/s"}))
      ->capture_default_str();
  cmd->add_option("--rate", args->orient.rate_hz,
                  "Rows per second, for the filter, instead of the time column")
      ->check(number_within({0, 1e6, true, false}, "rows per second"));
  add_dip_option(cmd, &args->orient.dip_deg,
                 "Local inclination in degrees, positive down, for the filter's disturbance\n"
                 "test (default: learned from the data; --location with --date gives it)");
  cmd->add_option("--frame", args->frame,
                  "Sensor axes convention: ned (x forward, y right, z down) or enu (x right,\n"
                  "y forward, z up; the accelerometer then reads +g on z when level)")
      ->check(CLI::IsMember({"ned", "enu"}))
      ->capture_default_str();
  cmd->add_option("--mag-axes", args->mag_axes,
                  "Remap the calibrated magnetometer to the body frame, e.g. x,-y,-z (item i\n"
                  "names the sensor axis, with sign, that becomes body axis i); overrides --frame");
  cmd->add_option("--accel-axes", args->accel_axes,
                  "Remap the accelerometer to the body frame; overrides --frame");
  cmd->add_option("--tilt", args->tilt,
                  "standard (roll then pitch undone, the default) or seed (the seed document's\n"
                  "eq. 2 rotation, which undoes pitch first)")
      ->check(CLI::IsMember({"standard", "seed"}))
      ->capture_default_str();
  add_declination_option(cmd, &args->declination_deg,
                         "Magnetic declination in degrees (east positive): adds true_heading_deg");
  add_place_options(cmd, {&args->location, &args->date, &args->model},
                    "LAT,LON[,ALT_KM]: with --date, the declination from the geomagnetic model",
                    /*old_model_alias=*/true);
  cmd->add_option("-o,--output", args->output, "Write the CSV here (atomically)");
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([cmd, args, exit_code]() {
    // --geomag-model or its old spelling --model (a hidden alias)
    args->geomag_model_given = cmd->count("--geomag-model") + cmd->count("--model") > 0;
    *exit_code = run_heading(*args);
  });
}

}  // namespace magcal::cli
