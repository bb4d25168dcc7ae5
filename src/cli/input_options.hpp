// The input options every subcommand that reads samples shares: FILE, --columns, --axes,
// --skip-bad-rows, and for a log (PX4 ULog, ...) --topic and --instance.
#pragma once

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <optional>
#include <stdexcept>
#include <string>

#include "input_hints.hpp"
#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

struct InputArgs {
  std::string file = "-";
  std::string columns;
  std::string axes;
  bool skip_bad_rows = false;
  std::string topic;                 ///< a log's magnetometer topic ("" = the reader's choice)
  std::optional<unsigned> instance;  ///< its instance (ULog multi_id, DataFlash MAG.I)
  bool autopilot_corrected = false;  ///< DataFlash: keep ArduPilot's correction of MAG

  /// The reader's options. Throws std::invalid_argument (a usage error, its message naming the
  /// flag) for a malformed --columns or --axes, or when the input is standard input and that is a
  /// terminal (nobody is piping samples in).
  io::ReaderOptions reader_options() const {
    if (file == "-" && ::isatty(STDIN_FILENO))
      throw std::invalid_argument(
          "no input: give a FILE, or pipe samples into standard input (e.g. 'cat log.csv | "
          "magcal fit -')");
    io::ReaderOptions ro;
    check_column_list("--columns", columns);
    ro.columns = columns;
    ro.skip_bad_rows = skip_bad_rows;
    if (!axes.empty()) ro.axes = parse_axes("--axes", axes);
    ro.log.topic = topic;
    ro.log.instance = instance;
    ro.log.autopilot_corrected = autopilot_corrected;
    return ro;
  }

  /// `<stdin>` or the path, as messages name the input.
  std::string display_name() const { return file == "-" ? "<stdin>" : file; }
};

inline void add_input_options(CLI::App* cmd, InputArgs* a) {
  cmd->add_option("file", a->file, "Input file, or - for standard input")->capture_default_str();
  cmd->add_option("--columns", a->columns,
                  "Magnetometer columns: three header names or 1-based indices, e.g.\n"
                  "mag_x,mag_y,mag_z or 3,4,5");
  cmd->add_option("--axes", a->axes,
                  "Remap sensor axes: the i-th item names the input axis (with sign) that\n"
                  "becomes axis i, e.g. x,-y,-z. A calibration is in the remapped frame; it\n"
                  "records the remap, and 'apply' and 'heading' repeat it.");
  cmd->add_flag("--skip-bad-rows", a->skip_bad_rows,
                "Skip and count unreadable rows instead of stopping at the first");
  cmd->add_option("--topic", a->topic,
                  "A log's magnetometer topic: sensor_mag (raw), vehicle_magnetometer or\n"
                  "sensor_combined (PX4 ULog); needed when the log holds several.\n"
                  "An ArduPilot DataFlash log has one: MAG");
  cmd->add_option("--instance", a->instance,
                  "The instance of that topic (ULog multi_id, 0 = the first); needed when\n"
                  "the log holds several. DataFlash: the MAG instance (default 0, ArduPilot's\n"
                  "first compass)")
      ->check(CLI::Range(0, 255));
  cmd->add_flag("--autopilot-corrected", a->autopilot_corrected,
                "ArduPilot DataFlash: read MAG as logged, with ArduPilot's stored calibration\n"
                "(COMPASS_OFS*, DIA*, ODI*, SCALE*, motor compensation) applied, instead of\n"
                "undoing it with the log's parameters");
}

}  // namespace magcal::cli
