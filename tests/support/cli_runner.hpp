// Runs the magcal executable under test (MAGCAL_EXE) from GoogleTest: a fixture with a fresh
// temporary directory per test, the command's exit code, standard output and standard error.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace magcal::test {

namespace fs = std::filesystem;

struct CliResult {
  int code;  ///< exit status, or 128 + signal
  std::string out, err;
};

inline std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class CliTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("magcal_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  /// Runs `magcal ARGS` through the shell (ARGS may hold quotes and redirections), standard input
  /// from the file stdin_from when given.
  CliResult run(const std::string& args, const std::string& stdin_from = "") const {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    std::string cmd = "'" + std::string(MAGCAL_EXE) + "' " + args;
    if (!stdin_from.empty()) cmd += " < '" + stdin_from + "'";
    cmd += " > '" + out.string() + "' 2> '" + err.string() + "'";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), slurp(out),
            slurp(err)};
  }
  fs::path write(const std::string& name, const std::string& text) const {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }
  std::string path(const std::string& name) const { return (dir_ / name).string(); }
  fs::path dir_;
};

}  // namespace magcal::test
