// The fit's quality checks through the command line: data that cannot be calibrated is refused
// with its reason (real and synthetic recordings), planar data falls back to offset-2d, outliers
// are rejected and reported with their row ranges (BROAD trial 32's magnet), the JSON carries the
// uncertainty and the verdict, and a poor calibration exits with 6.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"

namespace {

using magcal::test::CliResult;
using magcal::test::kQmc;
using magcal::test::read_json;
using Json = nlohmann::json;

const std::string kPx4 = MAGCAL_TEST_DATA_DIR "/px4/sample_ulg_sensor_combined_mag.csv";
// The same flight read from its ULog (trimmed to sensor_combined: tests/data/px4/SOURCE.md), and
// the CubeOrange bench log (two sensor_mag instances and a vehicle_magnetometer).
const std::string kPx4Ulog = MAGCAL_TEST_DATA_DIR "/px4/sample_sensor_combined.ulg";
const std::string kPx4Small = MAGCAL_TEST_DATA_DIR "/px4/sample_log_small_mag.ulg";
const std::string kBroad32 =
    MAGCAL_TEST_DATA_DIR "/broad/32_disturbed_attached_magnet_1cm_dec5.csv";

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class QualityCli : public magcal::test::CliTest {
 protected:
  // magcal simulate into NAME.csv (and its truth into NAME.json).
  std::string simulate(const std::string& name, const std::string& options) {
    const std::string csv = path(name + ".csv");
    const CliResult r =
        run("simulate -o '" + csv + "' --truth '" + path(name + ".json") + "' " + options);
    EXPECT_EQ(r.code, 0) << r.err;
    return csv;
  }
  Json truth(const std::string& name) { return read_json(path(name + ".json")); }
};

// The PX4 flight of the shared data (AK8963 in a nearly level 69 s flight): its field moves in one
// plane, over a short arc only: every model is refused with the reason and the advice.
TEST_F(QualityCli, RefusesThePx4Flight) {
  for (const std::string model : {"auto", "full", "offset"}) {
    const CliResult r =
        run("fit --model " + model + " -o '" + path("cal.json") + "' '" + kPx4 + "'");
    EXPECT_EQ(r.code, 4) << model << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "refused (planar)")) << r.err;
    EXPECT_TRUE(contains(r.err, "sample_ulg_sensor_combined_mag.csv")) << r.err;
    EXPECT_TRUE(contains(r.err, "lie in one plane")) << r.err;
    EXPECT_TRUE(contains(r.err, "tilting the device through all orientations")) << r.err;
    EXPECT_FALSE(magcal::test::fs::exists(path("cal.json")));
  }
  // Every other method is refused the same way.
  // Without the ml fit's own noise estimate the algebraic fits' larger one judges the same small
  // spread static rather than planar: refused either way, with its reason.
  const CliResult r = run("fit --method ellipsoid '" + kPx4 + "'");
  EXPECT_EQ(r.code, 4);
  EXPECT_TRUE(contains(r.err, "refused (planar)") || contains(r.err, "refused (identical)"))
      << r.err;
}

// The flight read from the .ulg: its only magnetometer is sensor_combined, already corrected by
// PX4: a warning names it and the log's CAL_MAG0_*OFF values, and the fit is refused as planar as
// from the CSV.
TEST_F(QualityCli, RefusesThePx4FlightFromItsUlog) {
  const CliResult r = run("fit -o '" + path("cal.json") + "' '" + kPx4Ulog + "'");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_TRUE(contains(r.err, "magcal fit: warning: " + kPx4Ulog +
                                  ": the magnetometer is read from sensor_combined[0], which PX4 "
                                  "writes after applying its stored calibration"))
      << r.err;
  EXPECT_TRUE(contains(r.err,
                       "CAL_MAG0_XOFF = 0.0282473, CAL_MAG0_YOFF = -0.200208, "
                       "CAL_MAG0_ZOFF = -0.136905"))
      << r.err;
  EXPECT_TRUE(contains(r.err, "read 6759 magnetometer samples")) << r.err;
  EXPECT_TRUE(contains(r.err, "refused (planar)")) << r.err;
  EXPECT_TRUE(contains(r.err, "lie in one plane")) << r.err;
  EXPECT_FALSE(magcal::test::fs::exists(path("cal.json")));
  // -q drops the note, not the warning.
  const CliResult q = run("fit -q '" + kPx4Ulog + "'");
  EXPECT_EQ(q.code, 4);
  EXPECT_FALSE(contains(q.err, "note:")) << q.err;
  EXPECT_TRUE(contains(q.err, "warning:")) << q.err;
}

// Several magnetometer series and no choice: exit 3, the listing and the options to pass; with
// them, the chosen series is read (the bench log is static: refused as identical).
TEST_F(QualityCli, UlogSeriesChoice) {
  const CliResult r = run("fit '" + kPx4Small + "'");
  EXPECT_EQ(r.code, 3) << r.err;
  EXPECT_TRUE(contains(r.err, "2 instances of topic 'sensor_mag' and none chosen")) << r.err;
  EXPECT_TRUE(contains(r.err, "  sensor_mag instance 1: 6 samples (raw, sensor frame)\n")) << r.err;
  EXPECT_TRUE(contains(r.err, "  vehicle_magnetometer instance 0: 319 samples")) << r.err;
  EXPECT_TRUE(contains(r.err, "choose one with `--topic NAME --instance N`")) << r.err;
  const CliResult vm = run("fit --topic vehicle_magnetometer '" + kPx4Small + "'");
  EXPECT_EQ(vm.code, 4) << vm.err;
  EXPECT_TRUE(contains(vm.err, "read 319 magnetometer samples")) << vm.err;
  EXPECT_TRUE(contains(vm.err, "refused (identical)")) << vm.err;
  const CliResult one = run("fit --topic sensor_mag --instance 1 '" + kPx4Small + "'");
  EXPECT_EQ(one.code, 4) << one.err;
  EXPECT_TRUE(contains(one.err, "magnetometer sensor_mag[1] (6 samples, gauss, sensor frame)"))
      << one.err;
  EXPECT_FALSE(contains(one.err, "stored calibration")) << one.err;  // raw: no warning
  EXPECT_EQ(run("fit --instance 256 '" + kPx4Small + "'").code, 2);
  // heading and apply read the log too: one row per sample, the time kept by name.
  const CliResult h = run("apply -c '" MAGCAL_TEST_DATA_DIR
                          "/../bad_input/calibration_good.json' --topic vehicle_magnetometer "
                          "--keep-columns time_s '" +
                          kPx4Small + "'");
  EXPECT_EQ(h.code, 0) << h.err;
  EXPECT_EQ(std::count(h.out.begin(), h.out.end(), '\n'), 320) << h.out.substr(0, 200);
  EXPECT_EQ(h.out.rfind("time_s,mx,my,mz,norm\n0.001765,", 0), 0u) << h.out.substr(0, 200);
}

// A single circle (yaw only): refused for 3-D models with the advice to use offset-2d; auto falls
// back to offset-2d with a warning and a poor verdict; offset-2d itself recovers the centre.
TEST_F(QualityCli, SingleCirclePlanarFallbackAndOffset2d) {
  const std::string csv = simulate(
      "circle",
      "--motion planar --samples 600 --noise-percent 0.5 --hard-iron 20,-35,12 --soft-iron-ratio 1 "
      "--seed 5");
  {
    const CliResult r = run("fit --model full '" + csv + "'");
    EXPECT_EQ(r.code, 4) << r.err;
    EXPECT_TRUE(contains(r.err, "refused (planar)")) << r.err;
    EXPECT_TRUE(contains(r.err, "lie in one plane")) << r.err;
    EXPECT_TRUE(contains(r.err, "--model offset-2d")) << r.err;
  }
  {
    const CliResult r = run("fit --method sphere-newton '" + csv + "'");
    EXPECT_EQ(r.code, 4) << r.err;
    EXPECT_TRUE(contains(r.err, "refused (planar)")) << r.err;
  }
  {
    const CliResult r = run("fit -o '" + path("cal.json") + "' '" + csv + "'");
    EXPECT_EQ(r.code, 6) << r.err;
    EXPECT_TRUE(contains(r.err, "fell back to offset-2d")) << r.err;
    EXPECT_TRUE(contains(r.err, "verdict poor")) << r.err;
    EXPECT_TRUE(contains(r.err, "--accept-poor")) << r.err;
    EXPECT_TRUE(contains(r.out, "verdict         poor")) << r.out;
    EXPECT_FALSE(magcal::test::fs::exists(path("cal.json")));
  }
  {
    const CliResult r = run("fit --accept-poor -q -o '" + path("cal.json") + "' '" + csv + "'");
    EXPECT_EQ(r.code, 6) << r.err;
    const Json j = read_json(path("cal.json"));
    EXPECT_EQ(j.at("model"), "offset-2d");
    EXPECT_EQ(j.at("quality").at("verdict").at("rating"), "poor");
  }
  {
    const CliResult r = run("fit --model offset-2d --json -q '" + csv + "'");
    ASSERT_EQ(r.code, 0) << r.err;
    const Json j = Json::parse(r.out);
    EXPECT_EQ(j.at("model"), "offset-2d");
    // A level turn about z: the centre's x and y are the hard iron's (z holds the vertical field).
    EXPECT_NEAR(j.at("hard_iron")[0].get<double>(), 20, 0.2);
    EXPECT_NEAR(j.at("hard_iron")[1].get<double>(), -35, 0.2);
    EXPECT_NEAR(std::fabs(j.at("plane").at("normal")[2].get<double>()), 1.0, 1e-3);
    EXPECT_EQ(j.at("quality").at("geometry").at("kind"), "planar");
    EXPECT_NE(j.at("quality").at("verdict").at("rating"), "poor");
  }
}

TEST_F(QualityCli, RefusesStaticAndCollinearData) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> nd;
  std::ostringstream still, line;
  still << "mx,my,mz\n";
  line << "mx,my,mz\n";
  for (int i = 0; i < 300; ++i) {
    still << 312 + nd(rng) << "," << -40 + nd(rng) << "," << 95 + nd(rng) << "\n";
    const double t = (i % 60) * 3.0;
    line << 312 + t + nd(rng) << "," << -40 + 2 * t + nd(rng) << "," << 95 - t + nd(rng) << "\n";
  }
  const CliResult r1 =
      run("fit -o '" + path("a.json") + "' '" + write("still.csv", still.str()).string() + "'");
  EXPECT_EQ(r1.code, 4) << r1.err;
  EXPECT_TRUE(contains(r1.err, "refused (identical)")) << r1.err;
  EXPECT_TRUE(contains(r1.err, "still.csv")) << r1.err;
  const CliResult r2 =
      run("fit -o '" + path("a.json") + "' '" + write("line.csv", line.str()).string() + "'");
  EXPECT_EQ(r2.code, 4) << r2.err;
  EXPECT_TRUE(contains(r2.err, "refused (collinear)")) << r2.err;
  EXPECT_TRUE(contains(r2.err, "one line")) << r2.err;
  EXPECT_FALSE(magcal::test::fs::exists(path("a.json")));
}

// Tilt within +-10 degrees: a volume, but too thin for the fit to fix the hard iron (its
// predicted 1-sigma is most of the field): refused as ill-conditioned, nothing written.
TEST_F(QualityCli, NarrowTiltIsRefusedAsIllConditioned) {
  const std::string csv =
      simulate("cap", "--motion cap --cap-deg 10 --samples 300 --noise-percent 2 --seed 9");
  const CliResult r = run("fit -o '" + path("cal.json") + "' '" + csv + "'");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_TRUE(contains(r.err, "refused (ill_conditioned)")) << r.err;
  EXPECT_TRUE(contains(r.err, "predicted 1-sigma of the hard iron")) << r.err;
  EXPECT_TRUE(contains(r.err, "turning the device through all orientations")) << r.err;
  EXPECT_FALSE(magcal::test::fs::exists(path("cal.json")));
}

TEST_F(QualityCli, JsonHasUncertaintyVerdictAndOutliers) {
  const std::string csv =
      simulate("fig8", "--motion figure8 --samples 2000 --noise-percent 1 --seed 21");
  const CliResult r = run("fit --json -q '" + csv + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json q = Json::parse(r.out).at("quality");
  ASSERT_TRUE(q.contains("coverage_percent"));
  const Json& u = q.at("uncertainty");
  ASSERT_EQ(u.at("b_sigma").size(), 3u);
  ASSERT_EQ(u.at("W_sigma").size(), 3u);
  ASSERT_EQ(u.at("W_sigma")[0].size(), 3u);
  EXPECT_EQ(u.at("dip_deg"), 60.0);
  // Figures of the right size: 1 % noise of F = 50 over 2000 samples.
  for (int k = 0; k < 3; ++k) {
    EXPECT_GT(u.at("b_sigma")[k].get<double>(), 0.005);
    EXPECT_LT(u.at("b_sigma")[k].get<double>(), 0.1);
  }
  EXPECT_NEAR(u.at("noise_sigma").get<double>(), 0.5, 0.05);
  EXPECT_GT(u.at("heading_sigma_deg").get<double>(), 0.005);
  EXPECT_LT(u.at("heading_sigma_deg").get<double>(), 0.5);
  EXPECT_EQ(q.at("outliers").at("loss"), "none");
  EXPECT_EQ(q.at("outliers").at("rejected"), 0);
  EXPECT_EQ(q.at("verdict").at("rating"), "good");
  EXPECT_EQ(q.at("geometry").at("kind"), "volume");
  // The file loads back with the quality block intact.
  const CliResult w = run("fit -q -o '" + path("cal.json") + "' '" + csv + "'");
  ASSERT_EQ(w.code, 0) << w.err;
  const CliResult a = run("apply --calibration '" + path("cal.json") + "' '" + csv +
                          "' --output '" + path("out.csv") + "'");
  EXPECT_EQ(a.code, 0) << a.err;
  // --dip changes the predicted heading error (a steeper field leaves less horizontal field).
  const CliResult steep = run("fit --json -q --dip 80 '" + csv + "'");
  ASSERT_EQ(steep.code, 0) << steep.err;
  const Json us = Json::parse(steep.out).at("quality").at("uncertainty");
  EXPECT_GT(us.at("heading_sigma_deg").get<double>(), 2 * u.at("heading_sigma_deg").get<double>());
}

// 10 % of the samples in bursts of 5 F: the robust loss switches on, rejects them, reports their
// rows, and keeps the hard iron within a few sigma of the truth.
TEST_F(QualityCli, OutlierBurstsAreRejectedAndReported) {
  const std::string csv = simulate("dirty",
                                   "--motion figure8 --samples 2000 --noise-percent 1 "
                                   "--outliers-percent 10 --outlier-burst 50 --seed 4");
  const CliResult r = run("fit --json -q --accept-poor '" + csv + "'");
  ASSERT_TRUE(r.code == 0 || r.code == 6) << r.err;
  const Json j = Json::parse(r.out);
  const Json& o = j.at("quality").at("outliers");
  EXPECT_EQ(o.at("loss"), "cauchy");
  EXPECT_NEAR(o.at("rejected").get<double>(), 200, 10);
  // Bursts of 50 rows: ranges of about that length.
  ASSERT_GE(o.at("row_ranges").size(), 3u);
  for (const auto& range : o.at("row_ranges")) {
    const auto first = range[0].get<std::size_t>(), last = range[1].get<std::size_t>();
    EXPECT_LE(first, last);
    EXPECT_LE(last - first + 1, 2 * 50 + 10u);
  }
  const Json t = truth("dirty");
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(j.at("hard_iron")[k].get<double>(), t.at("hard_iron")[k].get<double>(), 0.3);
  // The text report names the rows.
  const CliResult text = run("fit --accept-poor '" + csv + "'");
  EXPECT_TRUE(contains(text.out, "rejected (robust loss cauchy")) << text.out;
  EXPECT_TRUE(contains(text.out, "rows ")) << text.out;
  // --robust none: least squares is pulled off by the bursts.
  const CliResult ls = run("fit --json -q --robust none --accept-poor '" + csv + "'");
  if (ls.code == 0 || ls.code == 6) {
    const Json jl = Json::parse(ls.out);
    double err = 0;
    for (int k = 0; k < 3; ++k)
      err += std::pow(jl.at("hard_iron")[k].get<double>() - t.at("hard_iron")[k].get<double>(), 2);
    EXPECT_GT(std::sqrt(err), 1.0);
  }
}

// BROAD trial 32: a magnet attached about 40 to 88 s. The default fit finds the window as
// disturbed; fitting the window alone with --rows gives the magnet's offset, about
// (-7, -1, +58) uT, relative to the clean fit after it was removed.
TEST_F(QualityCli, Broad32MagnetWindowIsRejectedAndItsOffsetMeasured) {
  std::vector<double> time_s;
  {
    std::ifstream f(kBroad32);
    std::string line;
    std::getline(f, line);
    while (std::getline(f, line)) time_s.push_back(std::stod(line.substr(0, line.find(','))));
  }
  ASSERT_EQ(time_s.size(), 9528u);
  const CliResult r = run("fit --json -q --accept-poor '" + kBroad32 + "'");
  ASSERT_EQ(r.code, 6) << r.err;  // a third of the recording disturbed: poor
  const Json q = Json::parse(r.out).at("quality");
  EXPECT_EQ(q.at("verdict").at("rating"), "poor");
  double inside = 0, outside = 0;
  for (const auto& range : q.at("outliers").at("row_ranges"))
    for (auto row = range[0].get<std::size_t>(); row <= range[1].get<std::size_t>(); ++row) {
      const double t = time_s[row - 1];
      (t >= 40 && t <= 88 ? inside : outside) += 1;
      EXPECT_TRUE(t > 30 && t < 105) << "rejected row " << row << " at " << t << " s";
    }
  std::size_t window = 0;
  for (double t : time_s) window += t >= 40 && t <= 88 ? 1 : 0;
  EXPECT_GT(inside, 0.8 * static_cast<double>(window)) << "of " << window << " rows in 40-88 s";
  // --rows: the window against the clean end of the trial.
  auto hard_iron = [&](const std::string& rows) {
    const CliResult f = run("fit --json -q --accept-poor --rows " + rows + " '" + kBroad32 + "'");
    EXPECT_TRUE(f.code == 0 || f.code == 6) << f.err;
    return Json::parse(f.out).at("hard_iron");
  };
  const Json magnet = hard_iron("2400:4900"), clean = hard_iron("6000:");
  const double expected[3] = {-7, -1, 58};
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(magnet[k].get<double>() - clean[k].get<double>(), expected[k], 3.0) << k;
}

TEST_F(QualityCli, MalformedRowsOptionIsAUsageError) {
  for (const std::string bad : {"10", "a:5", "0:5", "50:10", "99999:"}) {
    const CliResult r = run("fit --rows " + bad + " '" + kQmc + "'");
    EXPECT_EQ(r.code, 2) << bad << ": " << r.err;
    EXPECT_TRUE(contains(r.err, "--rows")) << r.err;
  }
}

TEST_F(QualityCli, BundledRecordingIsAcceptable) {
  const CliResult r = run("fit --json -q '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json q = Json::parse(r.out).at("quality");
  // Residual std 2.8 % of F: above "good" (2 %), within "acceptable" (5 %); the reason says so.
  EXPECT_EQ(q.at("verdict").at("rating"), "acceptable");
  ASSERT_EQ(q.at("verdict").at("reasons").size(), 1u);
  EXPECT_TRUE(contains(q.at("verdict").at("reasons")[0].get<std::string>(), "residual std"));
}

}  // namespace

namespace {

// A fit that stops at the iteration limit, and data whose field strength differs from the
// geomagnetic model's at the given place and date, still succeed, with a warning saying so.
TEST_F(QualityCli, WarningsForIterationLimitAndFieldMismatch) {
  const CliResult it = run("fit --max-iterations 1 --json '" + kQmc + "'");
  EXPECT_EQ(it.code, 0) << it.err;
  EXPECT_TRUE(contains(it.err, "warning: stopped at the iteration limit (1)")) << it.err;
  const Json q = Json::parse(it.out).at("quality");
  EXPECT_EQ(q.at("status"), "max_iterations");
  bool named = false;
  for (const auto& reason : q.at("verdict").at("reasons"))
    named = named || contains(reason.get<std::string>(), "iteration limit");
  EXPECT_TRUE(named) << q.dump();
  // A 50 uT recording against the model's field at 0 N 0 E (about 32 uT).
  const std::string csv = simulate("f50", "--field 50 --samples 500 --seed 2");
  const CliResult f = run("fit --location 0,0 --date 2025-06-01 '" + csv + "'");
  EXPECT_EQ(f.code, 0) << f.err;
  EXPECT_TRUE(contains(f.err, "warning: the data's field strength")) << f.err;
  EXPECT_TRUE(contains(f.err, "differs from the model's")) << f.err;
}

}  // namespace

namespace {

// --max-samples: the bounded-memory mode. The streaming method sees every row (identical result);
// ml on the coverage-balanced selection stays within its statistical uncertainty; the selection
// is deterministic.
TEST_F(QualityCli, MaxSamplesBoundsMemoryAndKeepsTheAnswer) {
  auto fit = [&](const std::string& args) {
    const CliResult r = run("fit --json -q " + args + " '" + kQmc + "'");
    EXPECT_EQ(r.code, 0) << args << ": " << r.err;
    return Json::parse(r.out);
  };
  const Json rls_all = fit("--method ellipsoid-rls"),
             rls_few = fit("--method ellipsoid-rls --max-samples 5000");
  EXPECT_EQ(rls_all.at("hard_iron"), rls_few.at("hard_iron"));
  EXPECT_EQ(rls_all.at("soft_iron"), rls_few.at("soft_iron"));
  EXPECT_EQ(rls_few.at("quality").at("samples"), 5000);
  const Json ml_all = fit(""), ml_few = fit("--max-samples 5000");
  const Json again = fit("--max-samples 5000");
  EXPECT_EQ(ml_few.at("hard_iron"), again.at("hard_iron"));
  // Within 0.5 % of F (1070 counts): measured 2.3 counts at most. More than the selection's
  // statistical 1-sigma (about 0.6 counts), because this sensor's residual is model error, which
  // the balanced selection weights differently from the whole recording.
  const double field = ml_all.at("field_strength").get<double>();
  for (int k = 0; k < 3; ++k)
    EXPECT_NEAR(ml_few.at("hard_iron")[k].get<double>(), ml_all.at("hard_iron")[k].get<double>(),
                0.005 * field)
        << k;
  const CliResult small = run("fit --max-samples 50 '" + kQmc + "'");
  EXPECT_EQ(small.code, 2);
  EXPECT_TRUE(
      contains(small.err, "--max-samples: expected 0 (keep all) or a whole number of at least 100"))
      << small.err;
}

}  // namespace

namespace {

// fit --report: the page, with the rejected samples counted in its summary.
TEST_F(QualityCli, FitReportMarksRejectedSamples) {
  const std::string csv = simulate("dirty",
                                   "--motion figure8 --samples 2000 --noise-percent 1 "
                                   "--outliers-percent 10 --outlier-burst 50 --seed 4");
  const CliResult r =
      run("fit -q --accept-poor --json --report '" + path("r.html") + "' '" + csv + "'");
  ASSERT_TRUE(r.code == 0 || r.code == 6) << r.err;
  const auto rejected = Json::parse(r.out).at("quality").at("outliers").at("rejected").get<int>();
  const std::string html = magcal::test::slurp(path("r.html"));
  ASSERT_FALSE(html.empty());
  EXPECT_TRUE(contains(html, "<svg")) << html.substr(0, 200);
  EXPECT_TRUE(contains(html, "rejected")) << "no rejected samples shown";
  EXPECT_TRUE(contains(html, std::to_string(rejected))) << rejected;
  // A report path that cannot be written: exit 5, named.
  const CliResult bad = run("fit -q --report '" + path("no/such/dir/r.html") + "' '" + csv + "'");
  EXPECT_EQ(bad.code, 5) << bad.err;
  EXPECT_TRUE(contains(bad.err, "r.html")) << bad.err;
}

}  // namespace
