// Runs the magcal executable under test (MAGCAL_EXE) from GoogleTest: a fixture with a fresh
// temporary directory per test, the command's exit code, standard output and standard error, and
// the JSON files it writes.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>

#include "files.hpp"

namespace magcal::test {

/// The executable under test.
inline const std::string kExe = MAGCAL_EXE;
/// The bundled recording (data/qmc5883l-tumble): 22745 samples of a QMC5883L tumbled by hand.
inline const std::string kQmc = MAGCAL_DATA_DIR "/qmc5883l-tumble/filtered_raw_data.csv";

struct CliResult {
  int code;  ///< exit status, or 128 + signal
  std::string out, err;
};

/// The exit status of a std::system() or waitpid() status: the code, or 128 + the signal.
inline int exit_status(int status) {
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

/// The JSON in file `p`; a parse error fails the test naming the file.
inline nlohmann::json read_json(const fs::path& p) {
  const std::string text = slurp(p);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    ADD_FAILURE() << p << " is not JSON: " << e.what() << "\n" << text;
    throw;
  }
}

class CliTest : public TempDirTest {
 protected:
  /// Runs `magcal ARGS` through the shell (ARGS may hold quotes and redirections), standard input
  /// from the file stdin_from when given.
  CliResult run(const std::string& args, const std::string& stdin_from = "") const {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    std::string cmd = "'" + kExe + "' " + args;
    if (!stdin_from.empty()) cmd += " < '" + stdin_from + "'";
    cmd += " > '" + out.string() + "' 2> '" + err.string() + "'";
    const int status = std::system(cmd.c_str());
    return {exit_status(status), slurp(out), slurp(err)};
  }
  /// Runs a bash command line with pipefail set, for pipes; "$MAGCAL" is the executable under
  /// test. LINE must not contain single quotes. Returns the exit status (128 + signal when killed).
  int sh(const std::string& line) const {
    const std::string cmd = "MAGCAL='" + kExe + "' bash -c 'set -o pipefail; " + line + "'";
    return exit_status(std::system(cmd.c_str()));
  }
};

}  // namespace magcal::test
