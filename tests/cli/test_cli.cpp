// The magcal command line, end to end: exit codes, messages, JSON, atomic output, pipes.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace {

namespace fs = std::filesystem;
const std::string kExe = MAGCAL_EXE;
const std::string kQmc = MAGCAL_DATA_DIR "/qmc5883l-tumble/filtered_raw_data.csv";

struct Result {
  int code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("magcal_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  // Runs a shell command line; "magcal" at its start is replaced by the binary under test.
  Result run(const std::string& args, const std::string& stdin_from = "") {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    std::string cmd = "'" + kExe + "' " + args;
    if (!stdin_from.empty()) cmd += " < '" + stdin_from + "'";
    cmd += " > '" + out.string() + "' 2> '" + err.string() + "'";
    const int status = std::system(cmd.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), slurp(out),
            slurp(err)};
  }

  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p, std::ios::binary) << text;
    return p;
  }

  fs::path dir_;
};

TEST_F(Cli, FitsTheBundledRecordingWithTheDefaultMethod) {
  const Result r = run("fit '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("method          ml"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("model           full"), std::string::npos);
  EXPECT_NE(r.out.find("model auto chose full"), std::string::npos);
  EXPECT_NE(r.err.find("skipped 2 preamble lines"), std::string::npos) << r.err;
}

TEST_F(Cli, JsonHasTheDocumentedKeys) {
  const Result r = run("fit --json --quiet '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.err.empty()) << r.err;
  const auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j.at("format"), "magcal-calibration");
  EXPECT_EQ(j.at("version"), 1);
  EXPECT_EQ(j.at("model"), "full");
  EXPECT_EQ(j.at("method"), "ml");
  ASSERT_EQ(j.at("hard_iron").size(), 3u);
  ASSERT_EQ(j.at("soft_iron").size(), 3u);
  for (const auto& row : j.at("soft_iron")) ASSERT_EQ(row.size(), 3u);
  const double f = j.at("field_strength");
  EXPECT_NEAR(f, 1075.0, 50.0);
  const auto& q = j.at("quality");
  EXPECT_EQ(q.at("samples"), 22745);
  EXPECT_EQ(q.at("status"), "converged");
  EXPECT_GT(q.at("iterations").get<int>(), 0);
  const double rms = q.at("rms_residual"), pct = q.at("rms_residual_percent");
  EXPECT_NEAR(pct, 100.0 * rms / f, 1e-9);
  EXPECT_LT(pct, 3.0);
}

TEST_F(Cli, FitThenApplyGivesTheFieldStrength) {
  const fs::path cal = dir_ / "cal.json", out = dir_ / "cal.csv";
  ASSERT_EQ(run("fit -q --field-strength 50 -o '" + cal.string() + "' '" + kQmc + "'").code, 0);
  const auto j = nlohmann::json::parse(slurp(cal));
  EXPECT_DOUBLE_EQ(j.at("field_strength").get<double>(), 50.0);
  const Result r = run("apply -c '" + cal.string() + "' -o '" + out.string() + "' '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  std::ifstream csv(out);
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "mx,my,mz,norm");
  int rows = 0;
  double sum = 0;
  while (std::getline(csv, line)) {
    ++rows;
    double x, y, z, n;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &x, &y, &z, &n), 4) << line;
    EXPECT_NEAR(std::sqrt(x * x + y * y + z * z), n, 1e-6 * n);
    sum += n;
  }
  EXPECT_EQ(rows, 22745);
  EXPECT_NEAR(sum / rows, 50.0, 0.5);
}

TEST_F(Cli, EveryMethodIsSelectableByName) {
  const std::pair<const char*, const char*> expected[] = {{"minmax", "offset"},
                                                          {"sphere-newton", "offset"},
                                                          {"ellipsoid-rls", "diagonal"},
                                                          {"ellipsoid", "full"},
                                                          {"ml --model diagonal", "diagonal"}};
  for (const auto& [method, model] : expected) {
    const Result r = run(std::string("fit -q --json --method ") + method + " '" + kQmc + "'");
    ASSERT_EQ(r.code, 0) << method << r.err;
    EXPECT_EQ(nlohmann::json::parse(r.out).at("model"), model) << method;
  }
  const Result cmp = run("fit -q --compare '" + kQmc + "'");
  ASSERT_EQ(cmp.code, 0);
  for (const char* m : {"minmax", "sphere-newton", "ellipsoid-rls", "ellipsoid", "ml"})
    EXPECT_NE(cmp.out.find(m), std::string::npos) << m;
}

TEST_F(Cli, ReadsStandardInput) {
  const Result r = run("fit -q --json -", kQmc);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(nlohmann::json::parse(r.out).at("quality").at("samples"), 22745);
}

TEST_F(Cli, AxisRemapMovesTheOffset) {
  const auto a = nlohmann::json::parse(run("fit -q --json --method minmax '" + kQmc + "'").out);
  const auto b =
      nlohmann::json::parse(run("fit -q --json --method minmax --axes y,-x,-z '" + kQmc + "'").out);
  EXPECT_DOUBLE_EQ(b["hard_iron"][0].get<double>(), a["hard_iron"][1].get<double>());
  EXPECT_DOUBLE_EQ(b["hard_iron"][1].get<double>(), -a["hard_iron"][0].get<double>());
  EXPECT_DOUBLE_EQ(b["hard_iron"][2].get<double>(), -a["hard_iron"][2].get<double>());
}

TEST_F(Cli, RefusesPlanarDataAndKeepsThePreviousCalibration) {
  std::string text = "mx,my,mz\n";
  for (int i = 0; i < 200; ++i) {
    const double t = 2 * M_PI * i / 200;
    text += std::to_string(300 + 50 * std::cos(t)) + "," + std::to_string(-20 + 50 * std::sin(t)) +
            ",40\n";
  }
  const fs::path circle = write("circle.csv", text);
  const fs::path cal = write("cal.json", "previous good calibration");
  const Result r = run("fit '" + circle.string() + "' -o '" + cal.string() + "'");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("refused"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("one plane"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find(circle.string()), std::string::npos) << r.err;
  EXPECT_EQ(slurp(cal), "previous good calibration");
  EXPECT_TRUE(r.out.empty());
}

TEST_F(Cli, BadRowNamesFileAndLine) {
  const fs::path bad = write("bad.csv", "mx,my,mz\n1,2,3\n4,five,6\n");
  const Result r = run("fit '" + bad.string() + "'");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find(bad.string() + ":3"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("five"), std::string::npos) << r.err;
}

TEST_F(Cli, TooFewSamplesIsARefusal) {
  const fs::path few = write("few.csv", "1,2,3\n4,5,6\n7,8,10\n");
  const Result r = run("fit '" + few.string() + "'");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("only 3 usable samples"), std::string::npos) << r.err;
}

TEST_F(Cli, UsageErrorsExitWithTwo) {
  EXPECT_EQ(run("fit --method nonsense '" + kQmc + "'").code, 2);
  EXPECT_EQ(run("fit --field-strength -3 '" + kQmc + "'").code, 2);
  EXPECT_EQ(run("fit --axes x,x,z '" + kQmc + "'").code, 2);
  EXPECT_EQ(run("").code, 2);
  EXPECT_EQ(run("fit --help").code, 0);
}

TEST_F(Cli, UnwritableOutputExitsWithFive) {
  const Result r =
      run("fit -q -o '" + (dir_ / "no/such/dir/cal.json").string() + "' '" + kQmc + "'");
  EXPECT_EQ(r.code, 5);
  EXPECT_NE(r.err.find("No such file or directory"), std::string::npos) << r.err;
}

TEST_F(Cli, ApplyRejectsABadCalibration) {
  const fs::path cal = write("cal.json", "{\"format\": \"magcal-calibration\", \"version\": 7}");
  const Result r = run("apply -c '" + cal.string() + "' '" + kQmc + "'");
  EXPECT_EQ(r.code, 3);
  EXPECT_NE(r.err.find("version"), std::string::npos) << r.err;
}

TEST_F(Cli, ApplyIntoAClosedPipeIsQuiet) {
  const fs::path cal = dir_ / "cal.json";
  ASSERT_EQ(run("fit -q -o '" + cal.string() + "' '" + kQmc + "'").code, 0);
  const std::string cmd = "set -o pipefail; '" + kExe + "' apply -c '" + cal.string() + "' '" +
                          kQmc + "' 2> '" + (dir_ / "err").string() + "' | head -n 2 > /dev/null";
  const int status = std::system(("bash -c \"" + cmd + "\"").c_str());
  EXPECT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  EXPECT_EQ(slurp(dir_ / "err"), "");
}

}  // namespace

namespace {

TEST_F(Cli, MalformedColumnsIsAUsageError) {
  const Result r = run("fit --columns a,b '" + kQmc + "'");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--columns"), std::string::npos) << r.err;
  const Result missing = run("fit --columns a,b,c '" + kQmc + "'");
  EXPECT_EQ(missing.code, 3);
  EXPECT_NE(missing.err.find("no column named 'a'"), std::string::npos) << missing.err;
}

}  // namespace
