// magcal export end to end: a calibration fitted by magcal fit, exported to each target, read
// back from the exported file and applied with the consumer's own formula
// (support/consumers.hpp), reproduces what magcal apply prints for the same samples, to 1e-6 F
// per component in the consumer's units; and the command's refusals and exit codes.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"
#include "../support/consumers.hpp"
#include "../support/motioncal_decode.hpp"

namespace {

using Eigen::Vector3d;
using Result = magcal::test::CliResult;

class ExportCli : public magcal::test::CliTest {
 protected:
  // Raw samples in uT of a known distortion (b, W^-1 on a 48 uT sphere, 0.05 uT noise), written
  // as raw.csv and fitted with --units uT into cal.json.
  void SetUp() override {
    CliTest::SetUp();
    Eigen::Matrix3d distortion;
    distortion << 1.08, 0.04, -0.02, 0.04, 0.93, 0.03, -0.02, 0.03, 1.0;
    const Vector3d b(21.5, -13.0, 37.25);
    std::mt19937 rng(11);
    std::normal_distribution<double> g;
    std::string csv = "mx,my,mz\n";
    for (int i = 0; i < 600; ++i) {
      const Vector3d u = Vector3d(g(rng), g(rng), g(rng)).normalized();
      const Vector3d m = b + distortion * u * 48.0 + 0.05 * Vector3d(g(rng), g(rng), g(rng));
      char line[96];
      std::snprintf(line, sizeof line, "%.6f,%.6f,%.6f\n", m.x(), m.y(), m.z());
      csv += line;
      Vector3d as_written;  // the samples as magcal reads them
      ASSERT_EQ(std::sscanf(line, "%lf,%lf,%lf", &as_written.x(), &as_written.y(), &as_written.z()),
                3);
      raw_.push_back(as_written);
    }
    write("raw.csv", csv);
    const Result fit =
        run("fit -q --units uT -o '" + path("cal.json") + "' '" + path("raw.csv") + "'");
    ASSERT_EQ(fit.code, 0) << fit.err;
    const Result apply = run("apply -c '" + path("cal.json") + "' -o '" + path("cal.csv") + "' '" +
                             path("raw.csv") + "'");
    ASSERT_EQ(apply.code, 0) << apply.err;
    std::istringstream in(magcal::test::slurp(path("cal.csv")));
    std::string line;
    std::getline(in, line);
    EXPECT_EQ(line, "mx,my,mz,norm");
    double x = 0, y = 0, z = 0, n = 0;
    char c1 = 0, c2 = 0, c3 = 0;
    while (in >> x >> c1 >> y >> c2 >> z >> c3 >> n) applied_.emplace_back(x, y, z);
    ASSERT_EQ(applied_.size(), raw_.size());
    field_ut_ = magcal::test::read_json(path("cal.json")).at("field_strength");
  }

  // Checks consumer(raw * k) against magcal apply * k for every sample, to 1e-6 F (F * k).
  template <typename Consumer>
  void expect_round_trip(double k, const Consumer& consumer, const std::string& what) {
    double worst = 0;
    for (std::size_t n = 0; n < raw_.size(); ++n) {
      const Vector3d got = consumer(raw_[n] * k);
      worst = std::max(worst, (got - applied_[n] * k).cwiseAbs().maxCoeff() / (field_ut_ * k));
    }
    EXPECT_LT(worst, 1e-6) << what << ": worst component error " << worst << " F";
  }

  std::vector<Vector3d> raw_, applied_;
  double field_ut_ = 0;
};

TEST_F(ExportCli, FitRecordsTheUnitsGiven) {
  EXPECT_EQ(magcal::test::read_json(path("cal.json")).at("units"), "uT");
  const Result r = run("fit -q --json '" + path("raw.csv") + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_FALSE(nlohmann::json::parse(r.out).contains("units")) << "units only when known";
  const Result c =
      run("fit -q --json --units counts --counts-per-gauss 1090 '" + path("raw.csv") + "'");
  ASSERT_EQ(c.code, 0) << c.err;
  EXPECT_EQ(nlohmann::json::parse(c.out).at("counts_per_gauss"), 1090.0);
  const Result bad = run("fit -q --counts-per-gauss 1090 '" + path("raw.csv") + "'");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("pass it with --units counts"), std::string::npos) << bad.err;
}

TEST_F(ExportCli, ArdupilotAndPX4ReproduceApply) {
  for (const int instance : {1, 3}) {
    const std::string out = path("ap" + std::to_string(instance) + ".param");
    const Result r = run("export '" + path("cal.json") +
                         "' -f ardupilot --frame ardupilot-body "
                         "--instance " +
                         std::to_string(instance) + " -o '" + out + "'");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out, "");
    const auto p = magcal::test::ardupilot_params(magcal::test::slurp(out));
    const std::string sfx = instance == 1 ? "" : std::to_string(instance);
    expect_round_trip(
        10.0, [&](const Vector3d& mg) { return magcal::test::ardupilot_apply(p, sfx, mg); },
        "ardupilot");  // 10 mG per uT
  }
  const Result r = run("export '" + path("cal.json") + "' -f px4 --frame sensor --instance 2");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto p = magcal::test::px4_params(r.out);
  expect_round_trip(
      0.01, [&](const Vector3d& g) { return magcal::test::px4_apply(p, 2, g); },
      "px4");  // 0.01 gauss per uT
}

TEST_F(ExportCli, MotionCalPacketAndHexReproduceApply) {
  const Result bin =
      run("export '" + path("cal.json") + "' -f motioncal -o '" + path("cal.bin") + "'");
  ASSERT_EQ(bin.code, 0) << bin.err;
  const std::string bytes = magcal::test::slurp(path("cal.bin"));
  ASSERT_EQ(bytes.size(), 68u);
  const Result hex = run("export '" + path("cal.json") + "' -f motioncal");  // hex on stdout
  ASSERT_EQ(hex.code, 0) << hex.err;
  std::istringstream in(hex.out);
  std::string byte, from_hex;
  while (in >> byte) from_hex += static_cast<char>(std::stoul(byte, nullptr, 16));
  EXPECT_EQ(from_hex, bytes);
  std::vector<std::uint8_t> p(bytes.begin(), bytes.end());
  const auto d = magcal::test::decode_motioncal(p.data());
  EXPECT_EQ(d.signature[0], 117);
  EXPECT_EQ(d.signature[1], 84);
  expect_round_trip(
      1.0,
      [&](const Vector3d& ut) {
        Vector3d out;
        for (int i = 0; i < 3; ++i) {
          out[i] = 0;
          for (int j = 0; j < 3; ++j) out[i] += double(d.w[i][j]) * (ut[j] - double(d.v_ut[j]));
        }
        return out;
      },
      "motioncal");
}

TEST_F(ExportCli, RefusalsAndExitCodes) {
  const Result fit = run("fit -q -o '" + path("nounits.json") + "' '" + path("raw.csv") + "'");
  ASSERT_EQ(fit.code, 0) << fit.err;
  Result r = run("export '" + path("nounits.json") + "' -f px4 -o '" + path("x.params") + "'");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_NE(r.err.find("the calibration records no units, and --format px4 needs them"),
            std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("pass --units U"), std::string::npos) << r.err;
  EXPECT_FALSE(magcal::test::fs::exists(path("x.params")));
  r = run("export '" + path("nounits.json") + "' -f px4 --units uT");
  EXPECT_EQ(r.code, 0) << r.err;
  r = run("export '" + path("cal.json") + "' -f px4 --units gauss");
  EXPECT_EQ(r.code, 4);
  EXPECT_NE(r.err.find("contradicts"), std::string::npos) << r.err;
  r = run("export '" + path("cal.json") + "' -f bogus");
  EXPECT_EQ(r.code, 2);
  r = run("export '" + path("cal.json") + "' -f ardupilot --orientation sideways");
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("--orientation: orientation 'sideways'"), std::string::npos) << r.err;
  r = run("export '" + path("nounits.json") + "' -f ardupilot --instance 0");
  EXPECT_EQ(r.code, 2) << "a usage error before the refusal";
  EXPECT_NE(r.err.find("--instance 0: ardupilot has instances 1 to 3"), std::string::npos) << r.err;
  r = run("export '" + path("cal.json") + "' -f ardupilot --orientation yaw-90");
  EXPECT_EQ(r.code, 2) << "an orientation without the calibration's frame";
  EXPECT_NE(r.err.find("pass --frame sensor or --frame ardupilot-body"), std::string::npos)
      << r.err;
  r = run("export '" + path("missing.json") + "' -f c");
  EXPECT_EQ(r.code, 3);
  r = run("export '" + path("cal.json") + "' -f c -o '" + path("no/such/dir/cal.h") + "'");
  EXPECT_EQ(r.code, 5);
  r = run("export '" + path("cal.json") + "' -f json -o '" + path("cal.json") + "'");
  EXPECT_EQ(r.code, 2) << "the output is the input";
  r = run("export '" + path("cal.json") + "' -f ardupilot");
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.err.find("note: the calibration records no frame"), std::string::npos) << r.err;
}

}  // namespace
