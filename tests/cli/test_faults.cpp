// Faults around the magcal executable: pipes (standard input from a pipe, standard output into a
// closed pipe) and outputs that fail or are interrupted mid-write, which must leave the previous
// file untouched (docs/cli.md: outputs are written to a temporary file, then renamed).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "../support/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using magcal::test::kExe;
using magcal::test::kQmc;
using magcal::test::slurp;
using magcal::test::write_file;

// Runs the commands with sh() ("$MAGCAL" is the executable) or fork and exec, in a fresh folder
// per test; entries() lists what a run left behind there.
class Faults : public magcal::test::CliTest {
 protected:
  /// A calibration to apply (fitted once from the bundled recording).
  std::string calibration() {
    const std::string cal = path("cal.json");
    EXPECT_EQ(sh("\"$MAGCAL\" fit -q --method ellipsoid -o " + cal + " " + kQmc), 0);
    return cal;
  }

  /// `copies` concatenated copies of the bundled recording's rows under one header: a large
  /// input, so that apply runs for a while.
  std::string big_input(int copies) {
    const std::string in = path("big_in.csv");
    std::ifstream src(kQmc);
    std::string line, rows;
    while (std::getline(src, line))
      if (!line.empty() && (line[0] == '-' || (line[0] >= '0' && line[0] <= '9')))
        rows += line + "\n";
    std::ofstream out(in, std::ios::binary);
    out << "mx,my,mz\n";
    for (int i = 0; i < copies; ++i) out << rows;
    return in;
  }
};

TEST_F(Faults, FitReadsSamplesFromAPipe) {
  // A pipe, not a redirected file: reads come back short and the input cannot be rewound.
  const std::string out = path("out.json");
  ASSERT_EQ(sh("cat " + kQmc + " | \"$MAGCAL\" fit -q --json - > " + out), 0);
  const std::string json = slurp(out);
  EXPECT_NE(json.find("\"samples\": 22745"), std::string::npos) << json;
  EXPECT_NE(json.find("\"file\": \"<stdin>\""), std::string::npos) << json;
}

TEST_F(Faults, ApplyIntoAClosedPipeEndsQuietly) {
  const std::string cal = calibration();
  const std::string err = path("err");
  // head -1 closes the pipe after one line while apply still has about 1 MB to write.
  EXPECT_EQ(sh("\"$MAGCAL\" apply -c " + cal + " " + kQmc + " 2> " + err + " | head -1 > " +
               path("first")),
            0);
  EXPECT_EQ(slurp(err), "");
  EXPECT_EQ(slurp(path("first")), "mx,my,mz,norm\n");
}

TEST_F(Faults, HeadingIntoAClosedPipeEndsQuietly) {
  const std::string cal = calibration();
  const std::string err = path("err");
  EXPECT_EQ(sh("\"$MAGCAL\" heading -c " + cal + " " + kQmc + " 2> " + err + " | head -1 > " +
               path("first")),
            0);
  // The note about missing accelerometer columns may be printed; no error.
  EXPECT_EQ(slurp(err).find("error"), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(path("first")).substr(0, 12), "heading_deg,");
}

TEST_F(Faults, FitIntoAClosedPipeEndsQuietly) {
  // 'true' exits without reading: the report meets a closed pipe.
  const std::string err = path("err");
  EXPECT_EQ(sh("\"$MAGCAL\" fit --json " + kQmc + " 2> " + err + " | true"), 0);
  EXPECT_EQ(slurp(err).find("error"), std::string::npos) << slurp(err);
}

TEST_F(Faults, KilledMidWriteLeavesThePreviousFile) {
  const std::string cal = calibration();
  const std::string in = big_input(40);  // 909,800 rows, about 38 MB of output
  const std::string out = path("big.csv");
  const std::string previous = "mx,my,mz,norm\n1,2,3,3.74165739\n";
  write_file(out, previous);

  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl(kExe.c_str(), kExe.c_str(), "apply", "-c", cal.c_str(), "-o", out.c_str(), in.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  // Wait until the temporary has some megabytes in it, then kill the run mid-write.
  std::string temporary;
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < deadline) {
    for (const auto& e : fs::directory_iterator(dir_)) {
      const std::string n = e.path().filename().string();
      if (n.rfind("big.csv.tmp-", 0) == 0 && fs::file_size(e.path()) > (4u << 20))
        temporary = e.path().string();
    }
    if (!temporary.empty()) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_FALSE(temporary.empty()) << "apply finished or never wrote a temporary big.csv.tmp-*";
  ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << "apply was not killed";

  // The previous file is whole; the partial output is only in the recognisable temporary.
  EXPECT_EQ(slurp(out), previous);
  ASSERT_TRUE(fs::exists(temporary));
  const std::string partial = slurp(temporary);
  EXPECT_GT(partial.size(), 4u << 20);
  EXPECT_EQ(partial.substr(0, 14), "mx,my,mz,norm\n");

  // The next run replaces the file in full.
  fs::remove(temporary);
  ASSERT_EQ(sh("\"$MAGCAL\" apply -c " + cal + " -o " + out + " " + kQmc), 0);
  const std::string replaced = slurp(out);
  EXPECT_EQ(replaced.substr(0, 14), "mx,my,mz,norm\n");
  EXPECT_EQ(std::count(replaced.begin(), replaced.end(), '\n'), 22746);
}

TEST_F(Faults, WriteFailingMidFileLeavesThePreviousFile) {
  // A file size limit makes the writes fail part-way (EFBIG), as a full disk would (ENOSPC).
  const std::string cal = calibration();
  const std::string out = path("big.csv");
  const std::string previous = "previous output\n";
  write_file(out, previous);
  const std::string err = path("err");

  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    const rlimit limit{256 * 1024, 256 * 1024};
    ::setrlimit(RLIMIT_FSIZE, &limit);
    ::signal(SIGXFSZ, SIG_IGN);  // a failed write instead of a signal, as on a full disk
    const int fd = ::open(err.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(fd, 2);
    ::execl(kExe.c_str(), kExe.c_str(), "apply", "-c", cal.c_str(), "-o", out.c_str(), kQmc.c_str(),
            static_cast<char*>(nullptr));
    ::_exit(127);
  }
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status)) << "killed by signal " << WTERMSIG(status);
  EXPECT_EQ(WEXITSTATUS(status), 5) << slurp(err);
  EXPECT_NE(slurp(err).find(out), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(out), previous);
  EXPECT_EQ(entries(), (std::vector<std::string>{"big.csv", "cal.json", "err"}))
      << "a temporary was left behind";
}

TEST_F(Faults, OutputInAFolderThatIsAFileFails) {
  write("plain", "not a folder\n");
  const std::string err = path("err");
  EXPECT_EQ(sh("\"$MAGCAL\" fit -q -o " + path("plain/cal.json") + " " + kQmc + " 2> " + err), 5);
  EXPECT_NE(slurp(err).find("Not a directory"), std::string::npos) << slurp(err);
  EXPECT_EQ(slurp(path("plain")), "not a folder\n");
}

TEST_F(Faults, OutputThatIsAFolderIsLeftAlone) {
  fs::create_directory(path("cal.json"));
  write("cal.json/keep", "x");
  const std::string err = path("err");
  EXPECT_EQ(sh("\"$MAGCAL\" fit -q -o " + path("cal.json") + " " + kQmc + " 2> " + err), 5);
  EXPECT_NE(slurp(err).find("cannot write '" + path("cal.json") + "'"), std::string::npos)
      << slurp(err);
  EXPECT_TRUE(fs::is_directory(path("cal.json")));
  EXPECT_EQ(slurp(path("cal.json/keep")), "x");
  EXPECT_EQ(entries(), (std::vector<std::string>{"cal.json", "err"}));
}

}  // namespace
