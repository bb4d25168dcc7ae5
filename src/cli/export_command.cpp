// magcal export: a calibration file in the form an autopilot, a board or a program loads
// (io/exports.hpp does the conversion; this file parses the command line and writes).
#include <fmt/format.h>

#include <cerrno>
#include <cstdio>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>

#include "commands.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/exports.hpp"
#include "magcal/io/frames.hpp"
#include "output_paths.hpp"
#include "shared_options.hpp"

namespace magcal::cli {
namespace {

struct ExportArgs {
  std::string calibration;
  std::string format;
  std::string output;
  std::optional<int> instance;
  std::string units;
  std::optional<double> counts_per_gauss;
  std::string frame;
  std::string orientation;
  bool hex = false;
  bool quiet = false;
};

// The options as io::ExportOptions; throws std::invalid_argument for a bad --orientation.
io::ExportOptions export_options(const ExportArgs& a, const std::string& source) {
  io::ExportOptions o;
  o.format = *io::parse_export_format(a.format);  // CLI11 checked the name
  o.instance = a.instance;
  o.units = a.units;
  o.counts_per_gauss = a.counts_per_gauss;
  o.frame = a.frame;
  if (!a.orientation.empty()) {
    try {
      o.orientation = io::parse_orientation(a.orientation);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("--orientation: {}", e.what()));
    }
  }
  // Binary to a terminal or a pipe helps no one: standard output gets the hex form.
  o.hex = a.hex || a.output.empty();
  o.source_name = source;
  return o;
}

// Writes the export to -o (atomically) or standard output; an exit code.
int write_export(const ExportArgs& a, const io::ExportResult& res) {
  try {
    if (!a.output.empty()) {
      io::write_file_atomically(a.output, res.contents);
      return kExitOk;
    }
    std::fwrite(res.contents.data(), 1, res.contents.size(), stdout);
    if (std::fflush(stdout) != 0 || std::ferror(stdout)) {
      if (errno == EPIPE) return kExitOk;  // the reader went away (| head): not an error
      throw std::system_error(errno, std::generic_category());
    }
  } catch (const std::system_error& e) {
    if (e.code().value() == EPIPE) return kExitOk;
    fmt::print(stderr, "magcal export: error: writing <stdout>: {}\n", e.code().message());
    return kExitOutput;
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal export: error: {}\n", e.what());
    return kExitOutput;
  }
  return kExitOk;
}

int run_export(const ExportArgs& a) {
  if (const int rc =
          check_output_paths("export", {{"calibration FILE", a.calibration}}, {{"-o", a.output}});
      rc >= 0)
    return rc;
  io::CalibrationRecord rec;
  try {
    rec = io::load_calibration(a.calibration);
  } catch (const std::runtime_error& e) {
    fmt::print(stderr, "magcal export: error: {}\n", e.what());
    return kExitInput;
  }
  io::ExportResult res;
  try {
    res = io::export_calibration(
        rec, export_options(a, a.calibration == "-" ? "<stdin>" : a.calibration));
  } catch (const io::ExportRefused& e) {
    fmt::print(stderr, "magcal export: error: {}\n", e.what());
    return kExitRefused;
  } catch (const std::invalid_argument& e) {
    fmt::print(stderr, "magcal export: error: {}\n", e.what());
    return kExitUsage;
  }
  for (const std::string& w : res.warnings) fmt::print(stderr, "magcal export: warning: {}\n", w);
  if (!a.quiet)
    for (const std::string& n : res.notes) fmt::print(stderr, "magcal export: note: {}\n", n);
  return write_export(a, res);
}

}  // namespace

void add_export_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<ExportArgs>();
  CLI::App* cmd = app.add_subcommand(
      "export",
      "Write a calibration in the form another program loads (docs/formats.md, \"Exports\"):\n"
      "  ardupilot  COMPASS_OFS/DIA/ODI/SCALE parameter file (Mission Planner, MAVProxy)\n"
      "  px4        CAL_MAGn_* parameter file (QGroundControl)\n"
      "  motioncal  the 68-byte calibration packet of MotionCal / Adafruit / PJRC (hex on\n"
      "             standard output or with --hex, else the bytes)\n"
      "  c          a C99 header with b, W, F and magcal_apply() (the calibration's units)\n"
      "  arduino    the same header in microtesla\n"
      "  json       the calibration file, with --units / --frame recorded\n"
      "Exit codes: 0 ok, 2 usage, 3 bad calibration file, 4 refused (the calibration lacks\n"
      "units or the frame the target needs: the message says what to pass), 5 output not\n"
      "written.");
  cmd->add_option("calibration", args->calibration,
                  "Calibration JSON from 'magcal fit -o' (- = stdin)")
      ->required();
  cmd->add_option("-f,--format", args->format, "ardupilot, px4, motioncal, c, arduino or json")
      ->required()
      ->check(CLI::IsMember({"ardupilot", "px4", "motioncal", "c", "arduino", "json"}));
  cmd->add_option("-o,--output", args->output,
                  "Write here (atomically) instead of standard output");
  cmd->add_option("--instance", args->instance,
                  "ardupilot: compass 1-3 (COMPASS_OFS_X, COMPASS_OFS2_X, ...; default 1);\n"
                  "px4: calibration slot 0-3 (CAL_MAG0_XOFF, ...; default 0)")
      ->check(CLI::Range(0, 3));
  add_units_option(cmd, &args->units,
                   "The units of the samples the calibration was fitted to, when it records\n"
                   "none (nT, uT, mT, T, gauss, mG, counts)");
  add_counts_per_gauss_option(cmd, &args->counts_per_gauss,
                              "With units counts: the sensor's raw counts per gauss (its\n"
                              "datasheet's sensitivity), when the calibration records none");
  cmd->add_option("--frame", args->frame,
                  "The frame of the samples, when the calibration records none: sensor (the\n"
                  "chip's axes) or ardupilot-body (after COMPASS_ORIENT / AHRS_ORIENTATION)")
      ->check(CLI::IsMember({std::string(io::kFrameSensor), std::string(io::kFrameArdupilotBody)}));
  cmd->add_option("--orientation", args->orientation,
                  "NAME|R: the rotation from the sensor to ArduPilot's body frame\n"
                  "(COMPASS_ORIENT or AHRS_ORIENTATION: none, yaw-90, roll-180, roll-180-yaw-90,\n"
                  "...; or r00,r01,...,r22), to move a calibration between the two frames");
  cmd->add_flag("--hex", args->hex, "motioncal: write the packet as hex text");
  add_quiet_flag(cmd, &args->quiet);
  cmd->callback([args, exit_code]() { *exit_code = run_export(*args); });
}

}  // namespace magcal::cli
