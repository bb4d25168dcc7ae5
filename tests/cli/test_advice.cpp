// Advice that leads somewhere (issue 14): every suggestion the command line prints is an option
// of that subcommand, printed in backquotes, and following it on the data that produced it gets
// further. The table runs a command, takes each backquoted suggestion from its output, runs the
// command again with the suggestion applied (its options replacing those of the same name), and
// checks that the second run is no usage error, names no option the subcommand lacks, and got
// further: a different exit code, or the complaint that carried the suggestion is gone.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "../support/cli_runner.hpp"

namespace {

using magcal::test::CliResult;
using magcal::test::kQmc;
using Json = nlohmann::json;

const std::string kPx4 = MAGCAL_TEST_DATA_DIR "/px4/sample_ulg_sensor_combined_mag.csv";
const std::string kBroad32 =
    MAGCAL_TEST_DATA_DIR "/broad/32_disturbed_attached_magnet_1cm_dec5.csv";
const std::string kXio = MAGCAL_TEST_DATA_DIR "/xio-fusion/sensor_data_every5th.csv";
const std::string kGolden = MAGCAL_TEST_DATA_DIR "/../golden";

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

// The backquoted suggestions in a text that start with an option ("`--model offset-2d`").
std::vector<std::string> suggestions(const std::string& text) {
  std::vector<std::string> out;
  static const std::regex quoted("`(--[^`]+)`");
  for (std::sregex_iterator it(text.begin(), text.end(), quoted), end; it != end; ++it)
    out.push_back((*it)[1]);
  std::sort(out.begin(), out.end());
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

// Every option name ("--rows") a text mentions.
std::set<std::string> option_names(const std::string& text) {
  std::set<std::string> out;
  static const std::regex option("(^|[^A-Za-z0-9-])(--[a-z][a-z0-9-]*)");
  for (std::sregex_iterator it(text.begin(), text.end(), option), end; it != end; ++it)
    out.insert((*it)[2]);
  return out;
}

std::vector<std::string> words(const std::string& s) {
  std::istringstream in(s);
  std::vector<std::string> out;
  for (std::string w; in >> w;) out.push_back(w);
  return out;
}

// The arguments with the suggestion's options applied: an option already given gets the
// suggested value, a new one is added.
std::vector<std::string> follow(std::vector<std::string> args, const std::string& suggestion) {
  const std::vector<std::string> w = words(suggestion);
  for (std::size_t i = 0; i < w.size(); ++i) {
    const bool has_value = i + 1 < w.size() && w[i + 1].rfind("--", 0) != 0;
    const auto at = std::find(args.begin(), args.end(), w[i]);
    if (at == args.end()) {
      args.push_back(w[i]);
      if (has_value) args.push_back(w[i + 1]);
    } else if (has_value) {
      *(at + 1) = w[i + 1];
    }
    if (has_value) ++i;
  }
  return args;
}

// A line's complaint without its figures, file names and suggestion: what must be gone.
std::string complaint(std::string line, const std::vector<std::string>& args) {
  line = line.substr(0, std::min(line.find(" (try `"), line.find(" (pass `")));
  for (const auto& a : args)
    for (std::size_t at; a.size() > 3 && (at = line.find(a)) != std::string::npos;)
      line.erase(at, a.size());
  std::string out;
  for (const char c : line)
    if (!std::isdigit(static_cast<unsigned char>(c)) && c != '.') out += c;
  return out;
}

std::vector<std::string> lines_with(const std::string& text, const std::string& part) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string l; std::getline(in, l);)
    if (contains(l, part)) out.push_back(l);
  return out;
}

struct AdviceCase {
  const char* name;
  std::string args;         ///< magcal's arguments; {tmp} is the test's folder
  int exit_code;            ///< of the first run
  std::size_t suggestions;  ///< how many different suggestions it prints
  std::string says;         ///< a fragment of its messages ("" none)
  const char* never_says;   ///< advice that led nowhere before, which must be gone ("" none)
};

// GoogleTest names a failing case by its name, not its bytes.
void PrintTo(const AdviceCase& c, std::ostream* os) {
  *os << c.name << ": magcal " << c.args;
}

const AdviceCase kCases[] = {
    // The PX4 flight: planar, and too short an arc for the offset-2d circle; nothing but
    // recording again helps, so no option is suggested (offset-2d used to be, and it was refused).
    {"Px4Planar", "fit " + kPx4, 4, 0, "do not go round enough of a circle", "offset-2d`"},
    {"Px4PlanarFull", "fit --model full " + kPx4, 4, 0, "refused (planar)", "offset-2d`"},
    {"Px4Report", "report -q -o {tmp}/r.html " + kPx4, 4, 0, "refused (planar)", "offset-2d`"},
    // A level turn: a 3-D model is refused with offset-2d, which report now takes as well.
    {"CirclePlanarFull", "fit --model full {tmp}/circle.csv", 4, 1, "`--model offset-2d`", ""},
    {"CirclePlanarMinmax", "fit --method minmax {tmp}/circle.csv", 4, 1,
     "`--method ml --model offset-2d`", ""},
    {"CircleReport", "report -q --model full -o {tmp}/r.html {tmp}/circle.csv", 4, 1,
     "`--model offset-2d`", ""},
    {"CircleFallback", "fit {tmp}/circle.csv", 6, 1, "fell back to offset-2d", ""},
    // BROAD trial 32: poor for its rejected samples; the longest undisturbed stretch is suggested
    // and the stderr line quotes the poor reason, not the acceptable one.
    {"Broad32Poor", "fit " + kBroad32, 6, 1, "verdict poor: " + kBroad32 + ": poor: 2610 samples",
     "try the full model"},
    {"Broad32Report", "report -q -o {tmp}/r.html " + kBroad32, 0, 0, "", ""},
    // The small models of the other methods on the bundled recording: ml fits it.
    {"QmcMinmax", "fit --method minmax " + kQmc, 6, 1, "`--method ml`", ""},
    {"QmcSphere", "fit --method sphere-newton " + kQmc, 6, 1, "`--method ml`", ""},
    {"QmcOffset", "fit --model offset " + kQmc, 6, 1, "`--model full`", ""},
    // The full model chosen by auto, and diagonal asked for where full is no better: no advice
    // to try the full model.
    {"QmcAuto", "fit " + kQmc, 0, 0, "model auto chose full", "full model"},
    {"QmcDiagonal", "fit --model diagonal " + kQmc, 0, 0, "", "--model full"},
    {"QmcIterationLimit", "fit --max-iterations 2 " + kQmc, 0, 1, "iteration limit", ""},
    // Identical samples and too few: only recording again helps.
    {"StaticIdentical", "fit " + kGolden + "/static.csv", 4, 0, "refused (identical)", ""},
    {"TooFew", "fit {tmp}/few.csv", 4, 0, "refused (too_few_samples)", ""},
    // A small cap of attitudes: the full model is ill-conditioned, the offset model is not; the
    // offset fit's coverage advice names the directions itself (it used to say "see above").
    {"CapIllConditioned", "fit --model full {tmp}/cap.csv", 4, 1, "`--model offset`", ""},
    {"CapCoverage", "fit --model offset {tmp}/cap.csv", 0, 0, "the field seldom pointed along",
     "missing directions above"},
    // The reader's hints.
    // A MotionCal Raw: capture is read as one (io::read_serial_capture, 0.1 uT per count, the
    // offset 100 counts = 10 uT): no --columns advice any more.
    {"RawLine", "fit {tmp}/raw.txt", 0, 0, "hard iron b     [10.0", "--columns 7,8,9"},
    {"DuplicateHeader", "fit {tmp}/dup.csv", 3, 1, "`--columns 1,2,3`", ""},
    {"BadRow", "fit {tmp}/badrow.csv", 3, 1, "`--skip-bad-rows`", ""},
    {"AlignFlipped", "fit --align -q {tmp}/flip.csv", 0, 1, "`--axes -x,-y,z`", ""},
    // An ENU board read as NED: rolled by 180 degrees.
    {"HeadingEnu", "heading -c " + kGolden + "/xio_cal.json -o {tmp}/h.csv " + kXio, 0, 1,
     "`--frame enu`", ""},
};

class Advice : public magcal::test::CliTest, public ::testing::WithParamInterface<AdviceCase> {
 protected:
  void SetUp() override {
    CliTest::SetUp();
    ASSERT_EQ(run("simulate -o '" + path("circle.csv") +
                  "' --motion planar --samples 600 --noise-percent 0.5 --hard-iron 20,-35,12 "
                  "--soft-iron-ratio 1 --seed 5")
                  .code,
              0);
    ASSERT_EQ(run("simulate -o '" + path("cap.csv") +
                  "' --motion cap --cap-deg 10 --samples 600 --seed 3")
                  .code,
              0);
    // A board whose magnetometer x and y point against the accelerometer's (a 180 degree turn
    // about z): the alignment finds the remap.
    ASSERT_EQ(
        run("simulate -o '" + path("sim.csv") + "' --samples 800 --seed 4 --soft-iron-ratio 1.2")
            .code,
        0);
    std::istringstream sim(magcal::test::slurp(path("sim.csv")));
    std::ostringstream flip;
    std::string line;
    std::getline(sim, line);
    flip << line << "\n";
    while (std::getline(sim, line)) {
      const auto c1 = line.find(','), c2 = line.find(',', c1 + 1);
      flip << -std::stod(line.substr(0, c1)) << "," << -std::stod(line.substr(c1 + 1, c2 - c1 - 1))
           << line.substr(c2) << "\n";
    }
    write("flip.csv", flip.str());
    // A MotionCal "Raw:" stream: ax,ay,az,gx,gy,gz then the magnetometer, on a sphere.
    std::ostringstream raw, dup, bad, few;
    dup << "mx,my,mz,mx,my,mz\n";
    bad << "mx,my,mz\n";
    few << "mx,my,mz\n";
    for (int i = 0; i < 400; ++i) {
      const double z = -1 + 2 * (i + 0.5) / 400, r = std::sqrt(1 - z * z), t = 2.399963 * i;
      const int mx = static_cast<int>(100 + 400 * r * std::cos(t));
      const int my = static_cast<int>(-50 + 400 * r * std::sin(t)),
                mz = static_cast<int>(30 + 400 * z);
      raw << "Raw:" << i % 7 << ",5,8192,1,2,3," << mx << "," << my << "," << mz << "\n";
      dup << mx << "," << my << "," << mz << ",0,0,0\n";
      bad << mx << "," << (i == 200 ? std::string("abc") : std::to_string(my)) << "," << mz << "\n";
      if (i < 5) few << mx << "," << my << "," << mz << "\n";
    }
    write("raw.txt", raw.str());
    write("dup.csv", dup.str());
    write("badrow.csv", bad.str());
    write("few.csv", few.str());
  }

  std::vector<std::string> args_of(std::string spec) const {
    for (std::size_t at; (at = spec.find("{tmp}")) != std::string::npos;)
      spec.replace(at, 5, dir_.string());
    return words(spec);
  }
  CliResult run_args(const std::vector<std::string>& args) const {
    std::string line;
    for (const auto& a : args) line += "'" + a + "' ";
    return run(line);
  }
  // The options of a subcommand, from its --help.
  std::set<std::string> options_of(const std::string& subcommand) const {
    const CliResult r = run(subcommand + " --help");
    EXPECT_EQ(r.code, 0);
    return option_names(r.out);
  }
  // Every option a run's messages name exists for the subcommand (heading's CSV is left out).
  void expect_known_options(const CliResult& r, const std::string& subcommand,
                            const std::set<std::string>& known) const {
    const std::string text = (subcommand == "heading" ? "" : r.out) + r.err;
    for (const auto& o : option_names(text))
      EXPECT_TRUE(known.count(o)) << "'" << subcommand << "' has no option " << o << ":\n" << text;
  }
};

TEST_P(Advice, EverySuggestionGetsFurther) {
  const AdviceCase& c = GetParam();
  const std::vector<std::string> args = args_of(c.args);
  const CliResult first = run_args(args);
  const std::string text = first.out + first.err;
  ASSERT_EQ(first.code, c.exit_code) << text;
  if (!c.says.empty()) EXPECT_TRUE(contains(text, c.says)) << text;
  if (*c.never_says) EXPECT_FALSE(contains(text, c.never_says)) << text;
  const std::set<std::string> known = options_of(args[0]);
  expect_known_options(first, args[0], known);
  const std::vector<std::string> found = suggestions(text);
  ASSERT_EQ(found.size(), c.suggestions) << text;
  for (const std::string& s : found) {
    SCOPED_TRACE("following `" + s + "`");
    for (const auto& o : option_names(s)) EXPECT_TRUE(known.count(o)) << o;
    const std::vector<std::string> again = follow(args, s);
    ASSERT_NE(again, args);
    const CliResult second = run_args(again);
    const std::string text2 = second.out + second.err;
    EXPECT_NE(second.code, 2) << text2;
    EXPECT_FALSE(contains(text2, "not in {") || contains(text2, "arguments were not expected"))
        << text2;
    expect_known_options(second, args[0], known);
    if (second.code != first.code) continue;
    // The same exit code: the complaint that carried the suggestion must be gone.
    for (const std::string& line : lines_with(text, "`" + s + "`")) {
      const std::string was = complaint(line, args);
      for (const std::string& now : lines_with(text2, ""))
        EXPECT_NE(complaint(now, again), was) << "still: " << now;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Table, Advice, ::testing::ValuesIn(kCases),
                         [](const auto& info) { return std::string(info.param.name); });

class AdviceCli : public magcal::test::CliTest {};

// --compare runs every method through the gate: the PX4 flight that fit refuses is refused by
// every method (it used to print "ml full ... max_iterations" and exit 0).
TEST_F(AdviceCli, CompareAppliesTheGate) {
  const CliResult r = run("fit --compare -q '" + kPx4 + "'");
  EXPECT_EQ(r.code, 4) << r.out << r.err;
  EXPECT_EQ(lines_with(r.out, "refused (").size(), 5u) << r.out;
  const CliResult j = run("fit --compare --json -q '" + kPx4 + "'");
  EXPECT_EQ(j.code, 4);
  const Json doc = Json::parse(j.out);
  EXPECT_EQ(doc.at("format"), "magcal-compare");
  ASSERT_EQ(doc.at("methods").size(), 5u);
  for (const auto& m : doc.at("methods")) EXPECT_TRUE(m.contains("refusal")) << m.dump();
}

// Each method's entry of --compare --json is what fit with that method alone gives.
TEST_F(AdviceCli, CompareJsonMatchesTheSingleFits) {
  const CliResult r = run("fit --compare --json -q '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const Json doc = Json::parse(r.out);
  ASSERT_EQ(doc.at("methods").size(), 5u);
  for (const auto& m : doc.at("methods")) {
    const std::string method = m.at("method");
    const CliResult one = run("fit --json -q --method " + method + " '" + kQmc + "'");
    const Json single = Json::parse(one.out);
    EXPECT_EQ(m.at("quality").at("verdict").at("rating"),
              single.at("quality").at("verdict").at("rating"))
        << method;
    EXPECT_DOUBLE_EQ(m.at("field_strength").get<double>(),
                     single.at("field_strength").get<double>())
        << method;
  }
  // minmax's offset-only model leaves 18.8 % of F: poor, as in the table.
  EXPECT_EQ(doc.at("methods")[0].at("quality").at("verdict").at("rating"), "poor");
}

TEST_F(AdviceCli, CompareRefusesOutputs) {
  for (const std::string opt : {"-o", "--report"}) {
    const CliResult r = run("fit --compare " + opt + " '" + path("x") + "' '" + kQmc + "'");
    EXPECT_EQ(r.code, 2) << r.err;
    EXPECT_TRUE(contains(r.err, "--compare writes no calibration")) << r.err;
    EXPECT_FALSE(magcal::test::fs::exists(path("x")));
  }
}

// -q silences the verdict line; the exit code still says poor.
TEST_F(AdviceCli, QuietSilencesTheVerdictLine) {
  const CliResult r = run("fit -q '" + kBroad32 + "'");
  EXPECT_EQ(r.code, 6);
  EXPECT_EQ(r.err, "");
}

// The note about the units ends its sentence: the output is in --units, at the model's F.
TEST_F(AdviceCli, UnitsNoteIsWhole) {
  const CliResult r = run("fit --location 48.1,11.6 --date 2025-06-01 --json '" + kQmc + "'");
  ASSERT_EQ(r.code, 0) << r.err;
  const auto note = lines_with(r.err, "is not in uT");
  ASSERT_EQ(note.size(), 1u) << r.err;
  const double f = Json::parse(r.out).at("field_strength");
  char figure[32];
  std::snprintf(figure, sizeof figure, "%.4g", f);
  EXPECT_TRUE(contains(note[0], std::string("the output is in uT, |m_cal| = ") + figure))
      << note[0];
}

// Options that the method or the other options leave unused are named in a warning.
TEST_F(AdviceCli, WarnsAboutIgnoredOptions) {
  const auto err = [&](const std::string& options) {
    return run("fit " + options + " -q '" + kQmc + "'").err;
  };
  EXPECT_TRUE(contains(err("--method ellipsoid --robust huber"),
                       "warning: --robust applies only to --method ml; ignored with --method "
                       "ellipsoid"));
  EXPECT_TRUE(contains(err("--method minmax --model full"), "--model applies only to"));
  EXPECT_TRUE(contains(err("--geomag-model igrf14"),
                       "warning: --geomag-model is used only with --location and --date"));
  EXPECT_EQ(err("--robust huber --model full"), "");
  const CliResult h =
      run("heading -c '" + kGolden + "/xio_cal.json' --frame enu --geomag-model igrf14 -o '" +
          path("h.csv") + "' '" + kXio + "'");
  EXPECT_EQ(h.code, 0) << h.err;
  // The first line; the x-io recording also has one row whose specific force is 1.55 g, which
  // gets the accelerometer's own warning after it.
  EXPECT_EQ(h.err.substr(0, h.err.find('\n') + 1),
            "magcal heading: warning: --geomag-model is used only with --location and --date; "
            "ignored\n");
  EXPECT_NE(h.err.find("1 of 2703 rows have a specific force |a| outside 0.5 to 1.5 g"),
            std::string::npos)
      << h.err;
}

// apply with a calibration of another scale: the bundled QMC5883L recording (counts, F about
// 1070) through the x-io calibration (uT, F 36.65) is 200 times too strong.
TEST_F(AdviceCli, ApplyWarnsAboutAnotherScale) {
  const std::string cal = kGolden + "/xio_cal.json";
  const CliResult wrong = run("apply -c '" + cal + "' -o '" + path("a.csv") + "' '" + kQmc + "'");
  EXPECT_EQ(wrong.code, 0);
  EXPECT_TRUE(contains(wrong.err, "warning: the calibrated samples' mean |m_cal| is 2"))
      << wrong.err;
  EXPECT_TRUE(contains(wrong.err, "for other units or another device")) << wrong.err;
  const CliResult right = run("apply -c '" + cal + "' -o '" + path("b.csv") + "' '" + kXio + "'");
  EXPECT_EQ(right.code, 0);
  EXPECT_EQ(right.err, "");
}

}  // namespace
