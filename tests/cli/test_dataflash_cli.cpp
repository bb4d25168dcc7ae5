// `magcal fit` on ArduPilot DataFlash logs: a log the test writes (a known raw field under a known
// old ArduPilot calibration) is fitted to its truth, detected by content whatever its name, with
// the notice that names the parameters undone; --autopilot-corrected and --instance choose what
// is read; the real bench log is refused as it should be.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <string>

#include "../support/cli_runner.hpp"
#include "../support/dataflash_writer.hpp"

namespace {

using magcal::test::CliTest;
using magcal::test::read_json;

bool contains(const std::string& s, const std::string& part) {
  return s.find(part) != std::string::npos;
}

class DataflashCli : public CliTest {
 protected:
  Eigen::Vector3d hard_iron(const std::string& json) const {
    const auto j = read_json(json);
    return {j.at("hard_iron")[0].get<double>(), j.at("hard_iron")[1].get<double>(),
            j.at("hard_iron")[2].get<double>()};
  }
};

TEST_F(DataflashCli, FitOfALogWithAnOldCalibrationRecoversTheRawFieldsTruth) {
  const auto s = magcal::test::make_dataflash_log('h', 600);
  const std::string log = path("00000042.BIN");
  magcal::test::write_file(log, s.bytes);
  const auto r = run("fit -o " + path("cal.json") + " " + log);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(contains(r.err, "MAG[0] is logged after ArduPilot's calibration; it is undone"))
      << r.err;
  EXPECT_TRUE(contains(r.err, "COMPASS_OFS2_X/Y/Z = (35.5, -210.25, 99.75)")) << r.err;
  // Whole-mG MagX/Y/Z and 0.3 mG of noise in a 500 mG field.
  EXPECT_LT((hard_iron(path("cal.json")) - s.truth.hard_iron).norm(), 1.0);
  const auto j = read_json(path("cal.json"));
  Eigen::Matrix3d w;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) w(i, k) = j.at("soft_iron")[i][k].get<double>();
  EXPECT_LT(magcal::test::rel_err(w, s.truth.soft_iron), 5e-3);
  EXPECT_NEAR(j.at("field_strength").get<double>(), 500, 1.5);

  // The same bytes under another name are still a DataFlash log (detected by content).
  const std::string renamed = path("flight.csv");
  magcal::test::write_file(renamed, s.bytes);
  const auto again = run("fit -q -o " + path("cal2.json") + " " + renamed);
  ASSERT_EQ(again.code, 0) << again.err;
  EXPECT_EQ(hard_iron(path("cal2.json")), hard_iron(path("cal.json")));

  // The second compass, by its instance.
  const auto second = run("fit -q --instance 1 -o " + path("cal3.json") + " " + log);
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_LT((hard_iron(path("cal3.json")) - s.truth2.hard_iron).norm(), 1.0);

  // Kept as logged, the fit is of the corrected field, far from the raw field's offset.
  const auto kept = run("fit -q --autopilot-corrected -o " + path("cal4.json") + " " + log);
  ASSERT_EQ(kept.code, 0) << kept.err;
  EXPECT_TRUE(contains(kept.err, "is read as logged, with ArduPilot's calibration")) << kept.err;
  EXPECT_GT((hard_iron(path("cal4.json")) - s.truth.hard_iron).norm(), 100);

  const auto absent = run("fit -q --instance 4 " + log);
  EXPECT_EQ(absent.code, 3) << absent.err;
  EXPECT_TRUE(contains(absent.err, "found no MAG instance 4, expected one the log holds: 0"))
      << absent.err;
}

TEST_F(DataflashCli, TheStaticBenchLogIsReadAndRefused) {
  const auto r = run("fit " MAGCAL_TEST_DATA_DIR "/dataflash/ardusub_log_tools_small.BIN");
  EXPECT_EQ(r.code, 4) << r.err;
  EXPECT_TRUE(contains(r.err, "magnetometer MAG[0] (237 samples, mG, ardupilot-body frame)"))
      << r.err;
  EXPECT_TRUE(contains(r.err, "refused (collinear)")) << r.err;
}

}  // namespace
