// magcal: magnetometer calibration from the command line.
#include <fmt/format.h>

#include <csignal>
#include <cstdio>
#include <exception>
#include <system_error>

#include "commands.hpp"
#include "magcal/io/atomic_file.hpp"
#include "std_streams.hpp"

namespace {

// Parses the command line and runs the subcommand; the exit code.
int parse_and_run(CLI::App& app, int argc, char** argv, const int& exit_code) {
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForAllHelp& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == 0) return app.exit(e);
    return magcal::cli::print_parse_error(app, e);
  } catch (const std::system_error& e) {
    // fmt::print(stdout, ...) throws when standard output cannot be written.
    if (magcal::cli::standard_output_failed())
      return magcal::cli::finish_standard_output(magcal::cli::kExitOk, e.code().value());
    fmt::print(stderr, "magcal: internal error: {}\n", e.what());
    return magcal::cli::kExitInternal;
  } catch (const std::exception& e) {
    fmt::print(stderr, "magcal: internal error: {}\n", e.what());
    return magcal::cli::kExitInternal;
  }
  return exit_code;
}

}  // namespace

int main(int argc, char** argv) {
  // Before anything is opened: closed descriptors 0-2 taken, standard error that never throws.
  magcal::cli::guard_standard_streams();
  // A closed pipe (magcal apply ... | head) ends the program quietly through a failed write
  // instead of a signal.
  std::signal(SIGPIPE, SIG_IGN);
  // SIGINT, SIGTERM and SIGHUP remove the temporary of an output being written.
  magcal::io::remove_temporaries_on_signals();
  CLI::App app{
      "magcal calibrates magnetometers (hard and soft iron) and turns them into a compass.\n\n"
      "  magcal fit data.csv                  fit the default model (ml, model chosen by BIC)\n"
      "  magcal fit data.csv --compare        every method side by side\n"
      "  magcal fit data.csv -o cal.json      save the calibration (written atomically)\n"
      "  magcal batch logs/*.csv -d cals/     every file on every core, a summary CSV\n"
      "  magcal apply -c cal.json data.csv    calibrated samples as CSV\n"
      "  magcal heading -c cal.json data.csv  tilt-compensated compass heading as CSV\n"
      "  magcal report data.csv -o report.html  an HTML page with the plots\n"
      "  magcal export cal.json -f ardupilot  the calibration as autopilot parameters\n\n"
      "Model: m_cal = W (m_raw - b), b subtracted, W symmetric positive definite, det(W) = 1\n"
      "unless --field-strength rescales it. Run 'magcal SUBCOMMAND --help' for details.",
      "magcal"};
  // MAGCAL_VERSION: the CMake project's version (CMakeLists.txt).
  app.set_version_flag("--version", "magcal " MAGCAL_VERSION,
                       "Print the version (magcal X.Y.Z) and exit");
  app.require_subcommand(1);
  int exit_code = magcal::cli::kExitOk;
  magcal::cli::add_fit_command(app, &exit_code);
  magcal::cli::add_batch_command(app, &exit_code);
  magcal::cli::add_apply_command(app, &exit_code);
  magcal::cli::add_field_command(app, &exit_code);
  magcal::cli::add_heading_command(app, &exit_code);
  magcal::cli::add_simulate_command(app, &exit_code);
  magcal::cli::add_report_command(app, &exit_code);
  magcal::cli::add_live_command(app, &exit_code);
  magcal::cli::add_export_command(app, &exit_code);
  magcal::cli::add_help_command(app);
  // Every write to standard output checked: a failure is exit 5 (a closed pipe stays quiet).
  return magcal::cli::finish_standard_output(parse_and_run(app, argc, argv, exit_code));
}
