// One vocabulary across the subcommands (docs/cli.md, "Options shared by the subcommands"): a
// shared option parses the same value to the same outcome in every subcommand that has it, the
// old spellings are hidden aliases that behave like the new names, and every numeric option
// rejects absurd values with a usage error that names the option and its range.
#include <gtest/gtest.h>

#include <cctype>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"

namespace {

namespace fs = std::filesystem;
using magcal::test::slurp;
using Result = magcal::test::CliResult;

// A small simulated recording (magnetometer and accelerometer, field 50, dip 60) and a calibration
// fitted to it: what every subcommand below runs on.
class Vocabulary : public magcal::test::CliTest {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    sim_ = path("sim.csv");
    cal_ = path("cal.json");
    ASSERT_EQ(run("simulate --samples 400 --seed 3 -o " + sim_).code, 0);
    ASSERT_EQ(run("fit -q -o " + cal_ + " " + sim_).code, 0);
  }

  // The command line of `sub` that works without the option under test (its outputs in the
  // temporary folder).
  std::string base(const std::string& sub) const {
    if (sub == "fit") return "fit -q " + sim_;
    if (sub == "apply") return "apply -c " + cal_ + " " + sim_ + " -o " + path("out.csv");
    if (sub == "heading") return "heading -c " + cal_ + " " + sim_ + " -o " + path("out.csv");
    if (sub == "report") return "report -q " + sim_ + " -o " + path("r.html");
    if (sub == "simulate") return "simulate --samples 200 -o " + path("s.csv");
    if (sub == "field") return "field";
    ADD_FAILURE() << "no subcommand " << sub;
    return sub;
  }

  std::string sim_, cal_;
};

// The first line of standard error without its "magcal SUB: error: " prefix ("" when absent).
std::string error_text(const Result& r, const std::string& sub) {
  const std::string prefix = "magcal " + sub + ": error: ";
  const auto at = r.err.find(prefix);
  if (at == std::string::npos) return "";
  const auto from = at + prefix.size();
  return r.err.substr(from, r.err.find('\n', from) - from);
}

// --- A shared option: the same value, the same outcome, in every subcommand that has it -------

struct SharedCase {
  std::string label;
  std::vector<std::string> subcommands;
  std::string args;   ///< the option and its value, and what it needs (e.g. --date for --location)
  std::string error;  ///< the error text after "magcal SUB: error: "; "" = accepted (exit 0)
};

void PrintTo(const SharedCase& c, std::ostream* os) {
  *os << c.label;
}

const std::vector<std::string> kReaders = {"fit", "apply", "heading", "report"};
const std::vector<std::string> kPlaces = {"fit", "heading", "field"};
const std::vector<std::string> kEvery = {"fit", "apply", "heading", "report", "simulate", "field"};

const SharedCase kShared[] = {
    {"quiet_short", kEvery, "-q --location 47.4,8.5 --date 2026-01-01", ""},
    {"quiet_long", kEvery, "--quiet --location 47.4,8.5 --date 2026-01-01", ""},
    {"axes_ok", kReaders, "--axes x,y,z", ""},
    {"axes_repeated", kReaders, "--axes x,x,z",
     "--axes: expected three items like x,-y,-z each naming x, y or z once, found 'x,x,z'"},
    {"columns_ok", kReaders, "--columns mx,my,mz", ""},
    {"columns_repeated", kReaders, "--columns 1,1,1",
     "--columns: expected three different columns (one per axis), found '1,1,1' with '1' twice"},
    {"columns_two", kReaders, "--columns 1,2",
     "--columns: expected three comma-separated column names or 1-based column numbers, like "
     "mag_x,mag_y,mag_z or 3,4,5, found '1,2'"},
    {"method_ok", {"fit", "report"}, "--method ellipsoid", ""},
    {"method_unknown",
     {"fit", "report"},
     "--method kalman",
     "--method: kalman not in {minmax,sphere-newton,ellipsoid-rls,ellipsoid,ml}"},
    {"model_ok", {"fit", "report"}, "--model full", ""},
    {"model_geomag_name",
     {"fit", "report"},
     "--model wmm2025",
     "--model: wmm2025 not in {auto,offset,diagonal,full,offset-2d}"},
    {"units_counts", {"fit", "report"}, "--units counts", ""},
    {"units_gauss", {"fit", "report"}, "--units gauss", ""},
    {"units_unknown",
     {"fit", "report"},
     "--units furlongs",
     "--units: furlongs not in {nT,uT,mT,T,gauss,mG,counts}"},
    {"dip_ok", {"fit", "report", "simulate", "heading"}, "--dip -45.5", ""},
    {"dip_nan",
     {"fit", "report", "simulate", "heading"},
     "--dip nan",
     "--dip: expected a number within [-90, 90] (degrees, positive down), got 'nan'"},
    {"dip_1000",
     {"fit", "report", "simulate", "heading"},
     "--dip 1000",
     "--dip: expected a number within [-90, 90] (degrees, positive down), got '1000'"},
    {"field_strength_ok", {"fit", "simulate"}, "-F 48.5", ""},
    {"field_strength_zero",
     {"fit", "simulate"},
     "-F 0",
     "--field-strength must be within (0, 1000000000], got 0"},
    {"field_strength_nan",
     {"fit", "simulate"},
     "--field-strength nan",
     "--field-strength must be within (0, 1000000000], got nan"},
    {"field_strength_huge",
     {"fit", "simulate"},
     "--field-strength 1e308",
     "--field-strength must be within (0, 1000000000], got 1e+308"},
    {"location_ok", kPlaces, "--location 47.37,8.54,0.4 --date 2026-03-01", ""},
    {"location_two_numbers", kPlaces, "--location 47.37,8.54 --date 2026-03-01", ""},
    {"location_words", kPlaces, "--location north --date 2026-03-01",
     "--location: expected LAT,LON or LAT,LON,ALT_KM in degrees (north and east positive) and km "
     "above the WGS-84 ellipsoid, e.g. 47.37,8.54,0.4"},
    {"location_latitude", kPlaces, "--location 95,0 --date 2026-03-01",
     "--location: the latitude 95 is outside [-90, 90] (degrees, positive north)"},
    {"location_longitude", kPlaces, "--location 0,1e300 --date 2026-03-01",
     "--location: the longitude 1e+300 is outside [-360, 360] (degrees, positive east)"},
    {"location_deep", kPlaces, "--location 0,10,-6300 --date 2026-03-01",
     "--location: the height -6300 km is outside [-1, 850] (km above the WGS-84 ellipsoid, the "
     "range the model is specified for)"},
    {"location_high", kPlaces, "--location 0,10,851 --date 2026-03-01",
     "--location: the height 851 km is outside [-1, 850] (km above the WGS-84 ellipsoid, the "
     "range the model is specified for)"},
    {"date_impossible", kPlaces, "--location 47,8 --date 2026-02-30",
     "--date: '2026-02-30' is not a date: expected YYYY-MM-DD (a real calendar day, e.g. "
     "2025-06-30) or a decimal year (e.g. 2027.5)"},
    {"date_far", kPlaces, "--location 47,8 --date 9999.5",
     "--date 9999.5: 9999.500 is more than 5 years outside WMM-2025's validity (2025.0 to "
     "2030.0), too far to extrapolate the secular variation; give a date within [2020.0, 2035.0] "
     "or another --geomag-model (igrf14 covers 1900 to 2030)"},
    {"geomag_model_ok", kPlaces, "--location 47,8 --date 2026-03-01 --geomag-model igrf14", ""},
    {"geomag_model_unknown", kPlaces, "--location 47,8 --date 2026-03-01 --geomag-model wmm2015",
     "--geomag-model: wmm2015 not in {igrf14,wmm2020,wmm2025}"},
};

class SharedOption : public Vocabulary, public ::testing::WithParamInterface<SharedCase> {};

TEST_P(SharedOption, SameValueSameOutcomeInEverySubcommand) {
  const SharedCase& c = GetParam();
  for (const std::string& sub : c.subcommands) {
    std::string args = c.args;
    // Only the place's subcommands take --location and --date: the others get -q alone.
    if (c.label.rfind("quiet", 0) == 0 && sub != "fit" && sub != "heading" && sub != "field")
      args = args.substr(0, args.find(" --location"));
    if (sub == "field" && args.find("--location") == std::string::npos)
      args += " --location 47.4,8.5 --date 2026-01-01";
    const Result r = run(base(sub) + " " + args);
    SCOPED_TRACE(sub + " " + args);
    if (c.error.empty()) {
      EXPECT_EQ(r.code, 0) << r.err;
      continue;
    }
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_EQ(error_text(r, sub), c.error) << r.err;
    EXPECT_EQ(r.out, "");
  }
}

INSTANTIATE_TEST_SUITE_P(Cli, SharedOption, ::testing::ValuesIn(kShared),
                         [](const auto& info) { return info.param.label; });

// -q drops the notices: heading's declination line, fit's "read N samples".
TEST_F(Vocabulary, QuietDropsTheNoticesEverywhere) {
  const std::string place = " --location 47.4,8.5 --date 2026-01-01";
  const Result loud = run("heading -c " + cal_ + " " + sim_ + " -o " + path("h.csv") + place);
  ASSERT_EQ(loud.code, 0) << loud.err;
  EXPECT_NE(loud.err.find("declination"), std::string::npos) << loud.err;
  const Result quiet = run("heading -q -c " + cal_ + " " + sim_ + " -o " + path("h.csv") + place);
  ASSERT_EQ(quiet.code, 0) << quiet.err;
  EXPECT_EQ(quiet.err.find("declination"), std::string::npos) << quiet.err;
  EXPECT_NE(run("fit " + sim_).err.find("read 400 magnetometer samples"), std::string::npos);
  EXPECT_EQ(run("fit -q " + sim_).err, "");
}

// --- The old spellings: hidden aliases, the same results as the new names --------------------

TEST_F(Vocabulary, OldSpellingsGiveTheSameOutputAsTheNewNames) {
  const std::string field_old = "field --lat 48.1 --lon 11.6 --alt-km 0.5 --date 2026-03-15";
  const std::string field_new = "field --location 48.1,11.6,0.5 --date 2026-03-15";
  for (const std::string& extra : {std::string(" --json"), std::string(""),
                                   std::string(" --model igrf14"), std::string(" --json -q")}) {
    const Result a = run(field_old + extra);
    const std::string new_extra = extra == " --model igrf14" ? " --geomag-model igrf14" : extra;
    const Result b = run(field_new + new_extra);
    ASSERT_EQ(a.code, 0) << a.err;
    EXPECT_EQ(a.out, b.out) << extra;
    EXPECT_EQ(a.err, b.err) << extra;
  }
  // --lat and --lon alone: the height defaults to 0 as in --location LAT,LON.
  EXPECT_EQ(run("field --lat -33.9 --lon 151.2 --date 2027.5 --json").out,
            run("field --location -33.9,151.2 --date 2027.5 --json").out);

  const std::string heading =
      "heading -c " + cal_ + " " + sim_ + " --location 47,8 --date 2026-06-01";
  const Result h_old = run(heading + " --model wmm2020");
  const Result h_new = run(heading + " --geomag-model wmm2020");
  ASSERT_EQ(h_old.code, 0) << h_old.err;
  EXPECT_EQ(h_old.out, h_new.out);
  EXPECT_NE(h_old.out.find("true_heading_deg"), std::string::npos);

  const std::string sim = "simulate --samples 300 --seed 11 -o ";
  ASSERT_EQ(run(sim + path("old.csv") + " --field 33.5 --dip-deg -20").code, 0);
  ASSERT_EQ(run(sim + path("new.csv") + " --field-strength 33.5 --dip -20").code, 0);
  ASSERT_EQ(run(sim + path("short.csv") + " -F 33.5 --dip -20").code, 0);
  EXPECT_EQ(slurp(path("old.csv")), slurp(path("new.csv")));
  EXPECT_EQ(slurp(path("short.csv")), slurp(path("new.csv")));
  EXPECT_NE(slurp(path("new.csv")), slurp(sim_));  // the options did change the recording
}

// An old spelling is checked like its new name, with the spelling the user typed in the message.
TEST_F(Vocabulary, OldSpellingsAreValidatedLikeTheNewNames) {
  const struct {
    std::string args, error;
  } cases[] = {
      {"field --lat 91 --lon 0 --date 2026-01-01",
       "--lat: expected a number within [-90, 90] (degrees, positive north), got '91'"},
      {"field --lat 0 --lon 1e300 --date 2026-01-01",
       "--lon: expected a number within [-360, 360] (degrees, positive east), got '1e300'"},
      {"field --lat 0 --lon 10 --alt-km -6300 --date 2026-01-01",
       "--alt-km: expected a number within [-1, 850] (km above the WGS-84 ellipsoid, the range "
       "the model is specified for), got '-6300'"},
      {"field --lat 0 --lon 10 --alt-km 851 --date 2026-01-01",
       "--alt-km: expected a number within [-1, 850] (km above the WGS-84 ellipsoid, the range "
       "the model is specified for), got '851'"},
      {"field --lat 0 --lon 10 --date 2026-01-01 --model wmm2015",
       "--model: wmm2015 not in {igrf14,wmm2020,wmm2025}"},
      {"simulate -o OUT --dip-deg nan",
       "--dip-deg: expected a number within [-90, 90] (degrees, positive down), got 'nan'"},
      {"simulate -o OUT --field 1e308",
       "--field-strength must be within (0, 1000000000], got 1e+308"},
      {"field --lat 10 --date 2026-01-01",
       "--lat, --lon (and --alt-km) go together; or give --location LAT,LON[,ALT_KM]"},
      {"field --lat 10 --lon 0 --location 10,0 --date 2026-01-01", "--location excludes --lat"},
      {"simulate -o OUT --dip 10 --dip-deg 10", "--dip excludes --dip-deg"},
  };
  for (const auto& c : cases) {
    std::string args = c.args;
    if (const auto at = args.find("OUT"); at != std::string::npos)
      args.replace(at, 3, path("never.csv"));
    const std::string sub = args.substr(0, args.find(' '));
    const Result r = run(args);
    EXPECT_EQ(r.code, 2) << args << r.err;
    EXPECT_EQ(error_text(r, sub), c.error) << args;
    EXPECT_EQ(r.out, "") << args;
  }
  EXPECT_FALSE(fs::exists(path("never.csv")));
}

TEST_F(Vocabulary, OldSpellingsAreLeftOutOfTheHelp) {
  const Result field = run("field --help");
  ASSERT_EQ(field.code, 0);
  EXPECT_NE(field.out.find("--location"), std::string::npos) << field.out;
  EXPECT_NE(field.out.find("--geomag-model"), std::string::npos) << field.out;
  for (const char* old : {"--lat", "--lon", "--alt-km", "--model", "Old spelling"})
    EXPECT_EQ(field.out.find(old), std::string::npos) << old << "\n" << field.out;
  const Result sim = run("simulate --help");
  EXPECT_NE(sim.out.find("--field-strength"), std::string::npos) << sim.out;
  EXPECT_EQ(sim.out.find("--dip-deg"), std::string::npos) << sim.out;
  EXPECT_EQ(sim.out.find("--field "), std::string::npos) << sim.out;
  const Result heading = run("heading --help");
  EXPECT_NE(heading.out.find("--axes"), std::string::npos) << heading.out;
  EXPECT_NE(heading.out.find("-q,--quiet"), std::string::npos) << heading.out;
  EXPECT_EQ(heading.out.find("--model"), std::string::npos) << heading.out;
}

// heading --axes is apply's --axes: the input remap, by default the calibration's own (so giving
// the fit's remap again changes nothing), applied before the calibration.
TEST_F(Vocabulary, HeadingAxesIsTheInputRemapAsInApply) {
  const std::string cal = path("remapped.json");
  ASSERT_EQ(run("fit -q --axes y,-x,z -o " + cal + " " + sim_).code, 0);
  const std::string heading = "heading -q -c " + cal + " " + sim_;
  const Result recorded = run(heading);
  const Result given = run(heading + " --axes y,-x,z");
  ASSERT_EQ(recorded.code, 0) << recorded.err;
  EXPECT_EQ(given.out, recorded.out);
  const std::string apply = "apply -c " + cal + " " + sim_;
  EXPECT_EQ(run(apply).out, run(apply + " --axes y,-x,z").out);
  // Another remap is another input frame: different headings.
  EXPECT_NE(run(heading + " --axes x,y,z").out, recorded.out);
}

// --- magcal help, and where a parser error points ---------------------------------------------

TEST_F(Vocabulary, HelpSubcommandPrintsTheSubcommandsHelp) {
  for (const char* sub : {"fit", "apply", "heading", "report", "simulate", "field"}) {
    const Result a = run(std::string("help ") + sub);
    const Result b = run(std::string(sub) + " --help");
    EXPECT_EQ(a.code, 0) << sub << a.err;
    EXPECT_EQ(a.out, b.out) << sub;
    EXPECT_NE(a.out.find(std::string("magcal ") + sub), std::string::npos) << a.out;
  }
  const Result top = run("help");
  EXPECT_EQ(top.code, 0);
  EXPECT_EQ(top.out, run("--help").out);
  EXPECT_NE(top.out.find("help"), std::string::npos);
  const Result bad = run("help frobnicate");
  EXPECT_EQ(bad.code, 2);
  EXPECT_NE(bad.err.find("frobnicate"), std::string::npos) << bad.err;
}

TEST_F(Vocabulary, ParserErrorsPointToTheSubcommandsHelp) {
  const Result fit = run("fit --frobnicate " + sim_);
  EXPECT_EQ(fit.code, 2);
  EXPECT_EQ(fit.err,
            "magcal fit: error: The following argument was not expected: --frobnicate\n"
            "Run 'magcal fit --help' for usage.\n");
  const Result field = run("field --date 2026-01-01 --location 1,2 --json 3");
  EXPECT_EQ(field.code, 2);
  EXPECT_NE(field.err.find("Run 'magcal field --help' for usage.\n"), std::string::npos)
      << field.err;
  const Result top = run("frobnicate");
  EXPECT_EQ(top.code, 2);
  EXPECT_NE(top.err.find("Run 'magcal --help' for usage.\n"), std::string::npos) << top.err;
}

// --- Absurd numbers: every numeric option, a usage error naming it and its range --------------

struct AbsurdCase {
  std::string label;
  std::string sub;
  std::string args;   ///< the option under test with its value (and what it needs)
  std::string name;   ///< the option's name in the message
  std::string range;  ///< the range in the message
};

void PrintTo(const AbsurdCase& c, std::ostream* os) {
  *os << c.label;
}

const AbsurdCase kAbsurd[] = {
    // fit
    {"fit_dip_nan", "fit", "--dip nan", "--dip", "[-90, 90]"},
    {"fit_dip_inf", "fit", "--dip inf", "--dip", "[-90, 90]"},
    {"fit_dip_1000", "fit", "--dip 1000", "--dip", "[-90, 90]"},
    {"fit_tolerance_negative", "fit", "--tolerance -1", "--tolerance", "[0, 1]"},
    {"fit_tolerance_nan", "fit", "--tolerance nan", "--tolerance", "[0, 1]"},
    {"fit_tolerance_huge", "fit", "--tolerance 1e300", "--tolerance", "[0, 1]"},
    {"fit_iterations_negative", "fit", "--max-iterations -1", "--max-iterations", "[0, 100000]"},
    {"fit_iterations_fraction", "fit", "--max-iterations 2.5", "--max-iterations", "[0, 100000]"},
    {"fit_iterations_huge", "fit", "--max-iterations 99999999999", "--max-iterations",
     "[0, 100000]"},
    {"fit_field_zero", "fit", "-F 0", "--field-strength", "(0, 1000000000]"},
    {"fit_field_negative", "fit", "-F -3", "--field-strength", "(0, 1000000000]"},
    {"fit_field_inf", "fit", "-F inf", "--field-strength", "(0, 1000000000]"},
    {"fit_field_huge", "fit", "-F 1e308", "--field-strength", "(0, 1000000000]"},
    {"fit_forgetting_zero", "fit", "--method ellipsoid-rls --forgetting-factor 0",
     "--forgetting-factor", "(0, 1]"},
    {"fit_forgetting_nan", "fit", "--forgetting-factor nan", "--forgetting-factor", "(0, 1]"},
    {"fit_max_samples_negative", "fit", "--max-samples -1", "--max-samples", "at least 100"},
    {"fit_max_samples_small", "fit", "--max-samples 50", "--max-samples", "at least 100"},
    {"fit_max_samples_exponent", "fit", "--max-samples 1e3", "--max-samples", "at least 100"},
    {"fit_rows_negative", "fit", "--rows -5:10", "--rows", "(1, 2, ...)"},
    {"fit_rows_zero", "fit", "--rows 0:10", "--rows", "(1, 2, ...)"},
    {"fit_rows_reversed", "fit", "--rows 10:5", "--rows", "FIRST must not exceed LAST"},
    {"fit_columns_repeated", "fit", "--columns 1,1,1", "--columns", "three different columns"},
    {"fit_accel_columns_repeated", "fit", "--align --accel-columns ax,ax,az", "--accel-columns",
     "three different columns"},
    {"fit_location_deep", "fit", "--location 0,10,-6300 --date 2026-01-01", "--location",
     "[-1, 850]"},
    {"fit_location_far_east", "fit", "--location 0,1e300 --date 2026-01-01", "--location",
     "[-360, 360]"},
    {"fit_date_far", "fit", "--location 0,10 --date 1.5", "--date", "[2020.0, 2035.0]"},
    // heading
    {"heading_declination_nan", "heading", "--declination nan", "--declination", "[-180, 180]"},
    {"heading_declination_inf", "heading", "--declination inf", "--declination", "[-180, 180]"},
    {"heading_declination_big", "heading", "--declination 181", "--declination", "[-180, 180]"},
    {"heading_location_high", "heading", "--location 0,10,1e6 --date 2026-01-01", "--location",
     "[-1, 850]"},
    {"heading_date_far", "heading", "--location 0,10 --date 2100.5 --geomag-model igrf14", "--date",
     "[1895.0, 2035.0]"},
    {"heading_rate_zero", "heading", "--rate 0", "--rate", "(0, 1000000]"},
    {"heading_rate_nan", "heading", "--rate nan", "--rate", "(0, 1000000]"},
    {"heading_rate_huge", "heading", "--rate 1e300", "--rate", "(0, 1000000]"},
    {"heading_gyro_columns_repeated", "heading", "--gyro-columns 4,4,5", "--gyro-columns",
     "three different columns"},
    {"heading_accel_columns_repeated", "heading", "--accel-columns 4,4,5", "--accel-columns",
     "three different columns"},
    // report
    {"report_dip_nan", "report", "--dip nan", "--dip", "[-90, 90]"},
    {"report_dip_1000", "report", "--dip -1000", "--dip", "[-90, 90]"},
    // field
    {"field_lat_big", "field", "--lat 91 --lon 0 --date 2026-01-01", "--lat", "[-90, 90]"},
    {"field_lat_nan", "field", "--lat nan --lon 0 --date 2026-01-01", "--lat", "[-90, 90]"},
    {"field_lon_huge", "field", "--lat 0 --lon 1e300 --date 2026-01-01", "--lon", "[-360, 360]"},
    {"field_alt_851", "field", "--lat 0 --lon 0 --alt-km 851 --date 2026-01-01", "--alt-km",
     "[-1, 850]"},
    {"field_alt_1e6", "field", "--lat 0 --lon 0 --alt-km 1e6 --date 2026-01-01", "--alt-km",
     "[-1, 850]"},
    {"field_alt_deep", "field", "--lat 0 --lon 10 --alt-km -6300 --date 2026-01-01", "--alt-km",
     "[-1, 850]"},
    {"field_location_high", "field", "--location 0,0,851 --date 2026-01-01", "--location",
     "[-1, 850]"},
    {"field_date_far", "field", "--location 0,0 --date 1.5", "--date", "[2020.0, 2035.0]"},
    // simulate
    {"simulate_samples_negative", "simulate", "--samples -1", "--samples", "[1, 10000000]"},
    {"simulate_samples_zero", "simulate", "--samples 0", "--samples", "[1, 10000000]"},
    {"simulate_samples_huge", "simulate", "--samples 10000001", "--samples", "[1, 10000000]"},
    {"simulate_seed_negative", "simulate", "--seed -1", "--seed", "[0, 18446744073709551615]"},
    {"simulate_seed_fraction", "simulate", "--seed 1.5", "--seed", "[0, 18446744073709551615]"},
    {"simulate_field_huge", "simulate", "--field 1e308", "--field-strength", "(0, 1000000000]"},
    {"simulate_field_negative", "simulate", "--field-strength -1", "--field-strength",
     "(0, 1000000000]"},
    {"simulate_dip_nan", "simulate", "--dip-deg nan", "--dip-deg", "[-90, 90]"},
    {"simulate_dip_big", "simulate", "--dip 90.5", "--dip", "[-90, 90]"},
    {"simulate_cap_90", "simulate", "--motion cap --cap-deg 90", "--cap-deg", "[0, 90)"},
    {"simulate_cap_negative", "simulate", "--cap-deg -1", "--cap-deg", "[0, 90)"},
    {"simulate_noise_negative", "simulate", "--noise-percent -1", "--noise-percent", "[0, 1000]"},
    {"simulate_noise_huge", "simulate", "--noise-percent 1e308", "--noise-percent", "[0, 1000]"},
    {"simulate_accel_noise_nan", "simulate", "--accel-noise nan", "--accel-noise", "[0, 1000]"},
    {"simulate_accel_noise_huge", "simulate", "--accel-noise 1e308", "--accel-noise", "[0, 1000]"},
    {"simulate_offset_huge", "simulate", "--offset-ratio 1e308", "--offset-ratio", "[0, 1000]"},
    {"simulate_offset_negative", "simulate", "--offset-ratio -1", "--offset-ratio", "[0, 1000]"},
    {"simulate_soft_ratio_small", "simulate", "--soft-iron-ratio 0.5", "--soft-iron-ratio",
     "[1, 1000]"},
    {"simulate_soft_ratio_inf", "simulate", "--soft-iron-ratio inf", "--soft-iron-ratio",
     "[1, 1000]"},
    {"simulate_outliers_101", "simulate", "--outliers-percent 101", "--outliers-percent",
     "[0, 100]"},
    {"simulate_burst_zero", "simulate", "--outlier-burst 0", "--outlier-burst", "[1, 10000000]"},
    {"simulate_burst_negative", "simulate", "--outlier-burst -1", "--outlier-burst",
     "[1, 10000000]"},
    {"simulate_outlier_scale_huge", "simulate", "--outlier-scale 1e308", "--outlier-scale",
     "[0, 1000]"},
    {"simulate_decimals_negative", "simulate", "--decimals -1", "--decimals", "[0, 17]"},
    {"simulate_decimals_18", "simulate", "--decimals 18", "--decimals", "[0, 17]"},
    {"simulate_hard_iron_nan", "simulate", "--hard-iron nan,0,0", "--hard-iron", "three finite"},
    {"simulate_soft_iron_inf", "simulate", "--soft-iron inf,0,0,0,1,0,0,0,1", "--soft-iron",
     "nine finite"},
};

class AbsurdNumber : public Vocabulary, public ::testing::WithParamInterface<AbsurdCase> {};

TEST_P(AbsurdNumber, IsAUsageErrorNamingTheOptionAndItsRange) {
  const AbsurdCase& c = GetParam();
  std::string command = c.sub == "field" ? "field " + c.args : base(c.sub) + " " + c.args;
  const Result r = run(command);
  EXPECT_EQ(r.code, 2) << command << "\n" << r.err;
  EXPECT_EQ(r.out, "") << command;
  const std::string error = error_text(r, c.sub);
  EXPECT_EQ(error.rfind(c.name, 0), 0u) << "the message starts with the option: " << r.err;
  EXPECT_NE(error.find(c.range), std::string::npos) << "the range " << c.range << ": " << r.err;
  EXPECT_FALSE(fs::exists(path("out.csv")) || fs::exists(path("r.html")) ||
               fs::exists(path("s.csv")))
      << "nothing written";
}

INSTANTIATE_TEST_SUITE_P(Cli, AbsurdNumber, ::testing::ValuesIn(kAbsurd),
                         [](const auto& info) { return info.param.label; });

// The largest and smallest values each option accepts give finite numbers: no nan or inf printed
// with exit 0.
TEST_F(Vocabulary, ValuesAtTheLimitsPrintNoNanOrInf) {
  // No "nan" or "inf" as a word (any case), as printf and fmt write them.
  const auto finite = [](const std::string& text) {
    std::string lower(text);
    for (char& ch : lower) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    for (const std::string word : {"nan", "inf"})
      for (auto at = lower.find(word); at != std::string::npos; at = lower.find(word, at + 1)) {
        const bool before = at > 0 && std::isalpha(static_cast<unsigned char>(lower[at - 1]));
        const bool after = at + 3 < lower.size() &&
                           std::isalpha(static_cast<unsigned char>(lower[at + 3])) &&
                           lower.compare(at, 8, "infinity") != 0;
        if (!before && !after) return false;
      }
    return true;
  };
  const std::string extreme = path("extreme.csv");
  ASSERT_EQ(run("simulate --samples 500 -o " + extreme +
                " --field-strength 1000000000 --offset-ratio 1000 --noise-percent 1000"
                " --accel-noise 1000 --outliers-percent 100 --outlier-scale 1000"
                " --soft-iron-ratio 1000 --dip -90")
                .code,
            0);
  EXPECT_TRUE(finite(slurp(extreme)));
  const std::string scaled = path("scaled.csv");
  ASSERT_EQ(run("simulate --samples 300 -o " + scaled +
                " --soft-iron 1e300,0,0,0,2e300,0,0,0,3e300 --hard-iron 1e12,-1e12,0")
                .code,
            0);
  EXPECT_TRUE(finite(slurp(scaled)));
  for (const char* place : {"90,360,850", "-90,-360,-1", "0,0,0"}) {
    const Result f = run(std::string("field --json --date 2035.0 --location ") + place);
    EXPECT_EQ(f.code, 0) << place << f.err;
    EXPECT_TRUE(finite(f.out)) << f.out;
  }
  const Result big = run("fit -q --json -F 1000000000 " + sim_);
  EXPECT_EQ(big.code, 0) << big.err;
  EXPECT_TRUE(finite(big.out)) << big.out;
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(big.out).at("field_strength").get<double>(), 1e9);
  const Result slow = run("fit -q --json --max-iterations 100000 --tolerance 1 --dip 90 " + sim_);
  EXPECT_TRUE(slow.code == 0 || slow.code == 6) << slow.err;  // a coarse stop may be judged poor
  EXPECT_TRUE(finite(slow.out)) << slow.out;
  const Result h = run("heading -q -c " + cal_ + " --declination -180 " + sim_);
  EXPECT_EQ(h.code, 0) << h.err;
  EXPECT_TRUE(finite(h.out));
}

}  // namespace
