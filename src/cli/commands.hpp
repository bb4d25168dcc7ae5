// The magcal subcommands and the exit codes they share (docs/cli.md lists them).
#pragma once

#include <CLI/CLI.hpp>

namespace magcal::cli {

/// Exit codes. Stable: scripts depend on them.
enum ExitCode : int {
  kExitOk = 0,
  kExitInternal = 1,  ///< a bug: an unexpected exception
  kExitUsage = 2,     ///< bad command line
  kExitInput = 3,     ///< unreadable input: file, row, header, calibration JSON
  kExitRefused = 4,   ///< the data cannot support the requested calibration
  kExitOutput = 5,    ///< an output could not be written (previous file left untouched)
  kExitPoor = 6,      ///< fit: fitted, but the verdict is poor (output only with --accept-poor)
};

/// Registers `fit`; its callback stores the command's exit code in *exit_code.
void add_fit_command(CLI::App& app, int* exit_code);
/// Registers `apply`.
void add_apply_command(CLI::App& app, int* exit_code);
/// Registers `field` (the WMM / IGRF main field at a place and date).
void add_field_command(CLI::App& app, int* exit_code);
/// Registers `heading`.
void add_heading_command(CLI::App& app, int* exit_code);
/// Registers `simulate` (synthetic recordings with a known truth).
void add_simulate_command(CLI::App& app, int* exit_code);
/// Registers `batch` (many files fitted at once, a calibration each and a summary CSV).
void add_batch_command(CLI::App& app, int* exit_code);
/// Registers `report` (the HTML report with plots).
void add_report_command(CLI::App& app, int* exit_code);
/// Registers `live` (a device's serial port, the coverage filling in, the calibration saved and
/// written back to it).
void add_live_command(CLI::App& app, int* exit_code);
/// Registers `export` (a calibration as ArduPilot / PX4 parameters, MotionCal's packet, C).
void add_export_command(CLI::App& app, int* exit_code);
/// Registers `help [SUBCOMMAND]`, after the other subcommands: prints the help that
/// `magcal SUBCOMMAND --help` (or, without one, `magcal --help`) prints.
void add_help_command(CLI::App& app);

/// Prints a command-line error, "magcal SUBCOMMAND: error: ..." and the subcommand's --help to
/// run (the one being parsed, else the top level's), to standard error; returns kExitUsage.
int print_parse_error(const CLI::App& app, const CLI::ParseError& e);

}  // namespace magcal::cli
