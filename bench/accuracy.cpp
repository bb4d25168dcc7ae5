// bench/accuracy: every method against the truth and the Cramer-Rao bound on simulated
// recordings, and every method on the real recordings of the project's data, written into
// docs/accuracy.md between generated-section markers (the rest of the file is kept).
//
// Usage: accuracy --root DIR --magcal PATH [--seeds 50] [--out FILE]
//   --root    the source tree (data/, tests/data/, docs/accuracy.md)
//   --magcal  the magcal executable, run with `fit --json` on the real recordings
//   --out     default ROOT/docs/accuracy.md; "-" prints the generated sections only
// Regenerate with scripts/accuracy.sh.
#include <fmt/format.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "magcal/core/crb.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/io/simulate.hpp"
#include "magcal/pipeline/calibrate.hpp"

namespace {

using magcal::core::Calibration;
using magcal::core::ModelKind;

// Every method's name, in the pipeline's order.
std::vector<std::string> method_names() {
  std::vector<std::string> names;
  for (const auto m : magcal::pipeline::kAllMethods)
    names.emplace_back(magcal::pipeline::to_string(m));
  return names;
}
constexpr double kPi = 3.14159265358979323846, kDeg = kPi / 180.0;

// The simulator's fixed settings for every scenario (io::SimulationOptions).
constexpr double kField = 50.0, kDipDeg = 60.0, kOffsetRatio = 3.0, kSoftIronRatio = 1.5;
constexpr double kOutlierPercent = 5.0, kOutlierScale = 1.0;
constexpr std::size_t kOutlierBurst = 10;
constexpr int kHeadings = 36;  // level headings 0, 10, ..., 350 deg

struct Scenario {
  magcal::io::Motion motion;
  double cap_deg;
  std::size_t samples;
  double noise_percent;
  bool outliers;
  std::string motion_label() const {
    return motion == magcal::io::Motion::kCap ? fmt::format("cap {:.0f} deg", cap_deg)
                                              : magcal::io::to_string(motion);
  }
};

struct Tally {  // one method over the seeds of one scenario
  int runs = 0, failed = 0;
  double b_sq = 0, shape_sq = 0, heading_sq = 0;  // sums over usable runs
  double bound_b_sq = 0, bound_heading_sq = 0;    // the bounds' sums over the same runs
  double nees = 0;                                // sum of e^T C^-1 e
};

// The true body-frame field direction of a sample, from its truth attitude.
Eigen::Vector3d true_direction(const magcal::io::SimulatedSample& s) {
  const Eigen::Matrix3d r = (Eigen::AngleAxisd(s.heading_deg * kDeg, Eigen::Vector3d::UnitZ()) *
                             Eigen::AngleAxisd(s.pitch_deg * kDeg, Eigen::Vector3d::UnitY()) *
                             Eigen::AngleAxisd(s.roll_deg * kDeg, Eigen::Vector3d::UnitX()))
                                .toRotationMatrix();
  return r.transpose() * Eigen::Vector3d(std::cos(kDipDeg * kDeg), 0.0, std::sin(kDipDeg * kDeg));
}

// Mean squared level-heading error (deg^2) of `fitted` over kHeadings level orientations, on the
// noise-free raw samples of the truth.
double heading_mse_deg2(const Calibration<double>& fitted, const Calibration<double>& truth) {
  const Eigen::Matrix3d w_inv = truth.soft_iron.inverse();
  double sum = 0;
  for (int k = 0; k < kHeadings; ++k) {
    const double psi_deg = 360.0 * k / kHeadings, psi = psi_deg * kDeg, dip = kDipDeg * kDeg;
    const Eigen::Vector3d m =
        truth.field_strength * Eigen::Vector3d(std::cos(dip) * std::cos(psi),
                                               -std::cos(dip) * std::sin(psi), std::sin(dip));
    const Eigen::Vector3d x = truth.hard_iron + w_inv * m;
    const double e = std::remainder(
        magcal::core::level_heading<double>(fitted.apply(x)).heading_deg - psi_deg, 360.0);
    sum += e * e;
  }
  return sum / kHeadings;
}

std::string pct(double v) {
  return v < 0.1  ? fmt::format("{:.3f}", v)
         : v < 10 ? fmt::format("{:.2f}", v)
                  : fmt::format("{:.1f}", v);
}

std::string synthetic_section(int seeds) {
  using magcal::io::Motion;
  std::vector<Scenario> scenarios;
  const std::pair<Motion, double> motions[] = {
      {Motion::kTumble, 0}, {Motion::kFigure8, 0}, {Motion::kCap, 45}, {Motion::kCap, 30}};
  for (const auto& [motion, cap] : motions) {
    for (std::size_t n : {std::size_t{100}, std::size_t{1000}})
      for (double noise : {0.5, 2.0})
        for (bool outliers : {false, true}) scenarios.push_back({motion, cap, n, noise, outliers});
    if (motion == Motion::kTumble || motion == Motion::kFigure8)
      scenarios.push_back({motion, cap, 1000, 1.0, false});
  }
  // Every CLI method, then `ml` once more with least squares only (--robust none), to show what
  // the default robust loss does.
  std::vector<std::string> methods = method_names();
  methods.push_back("ml --robust none");
  magcal::pipeline::FitOptions settings;
  settings.model =
      ModelKind::kFull;  // the truth has a full soft iron; auto is compared on real data
  magcal::pipeline::FitOptions least_squares = settings;
  least_squares.robust = magcal::core::RobustLoss::kNone;

  std::vector<std::vector<Tally>> tallies(scenarios.size(), std::vector<Tally>(methods.size()));
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    const Scenario& sc = scenarios[si];
    for (int seed = 1; seed <= seeds; ++seed) {
      magcal::io::SimulationOptions o;
      o.samples = sc.samples;
      o.seed = static_cast<std::uint64_t>(seed);
      o.motion = sc.motion;
      o.cap_deg = sc.cap_deg;
      o.field = kField;
      o.dip_deg = kDipDeg;
      o.noise_percent = sc.noise_percent;
      o.offset_ratio = kOffsetRatio;
      o.soft_iron_ratio = kSoftIronRatio;
      o.outliers_percent = sc.outliers ? kOutlierPercent : 0.0;
      o.outlier_burst = kOutlierBurst;
      o.outlier_scale = kOutlierScale;
      const auto sim = magcal::io::simulate(o);
      std::vector<Eigen::Vector3d> mags;
      magcal::core::FisherAccumulator<double> fisher(sim.truth, ModelKind::kFull,
                                                     sc.noise_percent / 100.0 * kField);
      for (const auto& s : sim.samples) {
        mags.push_back(s.mag);
        if (!s.outlier) fisher.update(true_direction(s));
      }
      const auto bound = fisher.result();
      const bool bounded = bound.status == magcal::core::FitStatus::kConverged;
      const double bound_heading =
          bounded ? magcal::core::heading_rms_bound_deg(bound, sim.truth, kDipDeg, kHeadings) : 0;
      const Eigen::Matrix3d cov_inv =
          bounded ? Eigen::Matrix3d(bound.hard_iron_covariance.inverse()) : Eigen::Matrix3d::Zero();
      for (std::size_t mi = 0; mi < methods.size(); ++mi) {
        Tally& t = tallies[si][mi];
        ++t.runs;
        const bool plain = methods[mi] == "ml --robust none";
        magcal::pipeline::FitOptions options = plain ? least_squares : settings;
        options.method =
            plain ? magcal::pipeline::Method::kMl : *magcal::pipeline::parse_method(methods[mi]);
        const auto run = magcal::pipeline::run_method(
            std::span<const Eigen::Vector3d>(mags.data(), mags.size()), options);
        const Calibration<double> c = run.calibration.with_unit_determinant();
        if (!magcal::core::usable(run.status) || !c.hard_iron.allFinite() ||
            !c.soft_iron.allFinite()) {
          ++t.failed;
          continue;
        }
        const Eigen::Vector3d e = c.hard_iron - sim.truth.hard_iron;
        t.b_sq += e.squaredNorm();
        t.shape_sq +=
            (c.soft_iron - sim.truth.soft_iron).squaredNorm() / sim.truth.soft_iron.squaredNorm();
        t.heading_sq += heading_mse_deg2(c, sim.truth);
        t.bound_b_sq += bound.hard_iron_rms * bound.hard_iron_rms;
        t.bound_heading_sq += bound_heading * bound_heading;
        t.nees += e.dot(cov_inv * e);
      }
    }
    std::fprintf(stderr, "accuracy: scenario %zu of %zu done\n", si + 1, scenarios.size());
  }

  std::ostringstream md;
  md << fmt::format(
      "Generated by `scripts/accuracy.sh` (`bench/accuracy.cpp`), {} seeds per scenario (seeds 1 "
      "to {}, the same for every scenario). Each recording is `magcal simulate` "
      "(`io::simulate`) with F = {} (uT, say), dip {} deg, |b| = {} F in a random direction, "
      "random full soft iron with largest axis ratio {}; noise is the standard deviation per "
      "axis of the raw samples as a percentage of F (0.5 % of 50 uT = 0.25 uT on each of x, y, "
      "z). Outliers: {} % of the samples, in bursts of {} consecutive samples, each burst moved by "
      "{} F in a random direction. Every method runs as `magcal fit --method NAME` does "
      "(`pipeline::run_method`); `ml` with `--model full` and the default robust loss, and once "
      "more "
      "with "
      "`--robust none` (least squares).\n\n",
      seeds, seeds, kField, kDipDeg, kOffsetRatio, kSoftIronRatio, kOutlierPercent, kOutlierBurst,
      kOutlierScale);
  md << "Columns: *failed*: seeds whose fit was refused (left out of the other columns); "
        "*b RMSE*: sqrt(mean |b_est - b|^2), % of F; *b / CRB*: that RMSE over the Cramer-Rao "
        "bound sqrt(mean trace C_b) of the full ML model at the truth, from the inliers' true "
        "directions (`core::FisherAccumulator`); *W err*: RMS of |W_est - W|_F / |W|_F, both "
        "with det(W) = 1, %; *heading*: RMS level-heading error over 36 level orientations "
        "(heading 0, 10, ..., 350 deg) at the dip, computed from the noise-free raw field with "
        "the fitted calibration, degrees; *heading / CRB*: over the heading bound "
        "(`core::heading_rms_bound_deg`, docs/model.md section 11).\n\n";

  // Headline: ml against the bound at N = 1000, 1 %.
  md << "**Goal** (issue 5): `ml` on tumble and figure8, N = 1000, 1 % noise, RMSE / bound <= "
        "1.10.\n\n";
  md << "| motion | b RMSE / CRB | heading / CRB | mean e^T C^-1 e (3 expected) |\n"
        "| --- | --- | --- | --- |\n";
  const std::size_t ml_index = methods.size() - 2;  // `ml` with the default loss
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    const Scenario& sc = scenarios[si];
    if (sc.noise_percent != 1.0) continue;
    const Tally& t = tallies[si][ml_index];
    const int ok = t.runs - t.failed;
    md << fmt::format("| {} | {:.3f} | {:.3f} | {:.2f} |\n", sc.motion_label(),
                      std::sqrt(t.b_sq / t.bound_b_sq),
                      std::sqrt(t.heading_sq / t.bound_heading_sq), t.nees / ok);
  }
  md << "\n";

  std::string current_motion;
  for (std::size_t si = 0; si < scenarios.size(); ++si) {
    const Scenario& sc = scenarios[si];
    if (sc.motion_label() != current_motion) {
      current_motion = sc.motion_label();
      md << fmt::format("\n#### {}\n\n", current_motion);
      md << "| N | noise | outliers | method | failed | b RMSE (% F) | b / CRB | W err (%) | "
            "heading (deg) | heading / CRB |\n"
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
    }
    for (std::size_t mi = 0; mi < methods.size(); ++mi) {
      const Tally& t = tallies[si][mi];
      const int ok = t.runs - t.failed;
      const std::string head =
          fmt::format("| {} | {} % | {} | `{}` | {} |", sc.samples, sc.noise_percent,
                      sc.outliers ? "5 %" : "-", methods[mi], t.failed);
      if (ok == 0) {
        md << head << " - | - | - | - | - |\n";
        continue;
      }
      md << fmt::format("{} {} | {:.2f} | {} | {} | {:.2f} |\n", head,
                        pct(100.0 * std::sqrt(t.b_sq / ok) / kField),
                        std::sqrt(t.b_sq / t.bound_b_sq), pct(100.0 * std::sqrt(t.shape_sq / ok)),
                        pct(std::sqrt(t.heading_sq / ok)),
                        std::sqrt(t.heading_sq / t.bound_heading_sq));
    }
  }
  return md.str();
}

// ---------------------------------------------------------------------------------------------
// Real recordings through the CLI.

struct Recording {
  std::string label, path, extra_args, published;
};

struct CliResult {
  int exit_code = -1;
  nlohmann::json json;  ///< stdout as JSON (discarded when it is not)
  std::string refusal;  ///< "planar" from a stderr line "... refused (planar): ...", else ""
};

CliResult run_cli(const std::string& command) {
  CliResult r;
  const std::string err_path = "/tmp/magcal_accuracy_stderr.txt";
  std::FILE* p = popen((command + " 2>" + err_path).c_str(), "r");
  if (!p) return r;
  std::string out;
  char buf[4096];
  std::size_t got;
  while ((got = std::fread(buf, 1, sizeof buf, p)) > 0) out.append(buf, got);
  const int status = pclose(p);
  r.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.json = nlohmann::json::parse(out, nullptr, false);
  std::ifstream err(err_path);
  std::stringstream ss;
  ss << err.rdbuf();
  const std::string text = ss.str();
  const auto at = text.find("refused (");
  if (at != std::string::npos) {
    const auto close = text.find(')', at);
    if (close != std::string::npos) r.refusal = text.substr(at + 9, close - at - 9);
  }
  std::remove(err_path.c_str());
  return r;
}

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string recordings_section(const std::string& root, const std::string& magcal) {
  const std::vector<Recording> recs = {
      {"QMC5883L tumble", "data/qmc5883l-tumble/filtered_raw_data.csv", "",
       "data's README: field about 1,075 counts, radii ratio about 2.2, offset about 5x the "
       "radius"},
      {"BROAD trial 01", "tests/data/broad/01_undisturbed_slow_rotation_A_dec5.csv", "",
       "vendor-calibrated sensor (SOURCE.md): W near I expected; heading vs optical truth in the "
       "section above"},
      {"BROAD trial 32", "tests/data/broad/32_disturbed_attached_magnet_1cm_dec5.csv", "",
       "BROAD's disturbed trial: a magnet attached 1 cm from the IMU (trial name); no published "
       "calibration"},
      {"PX4 sample log", "tests/data/px4/sample_ulg_sensor_combined_mag.csv", "",
       "pyulog's test log `sample.ulg` (PX4); no published calibration"},
      {"x-io Fusion example", "tests/data/xio-fusion/sensor_data_every5th.csv", "",
       "already calibrated by the device; the shared data's notes measured about 20 % coverage"},
  };
  std::ostringstream md;
  md << "Generated by `scripts/accuracy.sh`: `magcal fit FILE --method NAME --json` (`ml` with "
        "its default `--model auto`) on every recording of the project's data. *std*: "
        "`quality.residual_std_percent` (standard deviation of |W (x - b)| - F, % of F); "
        "*ml model*: the model `--model auto` chose; *coverage*: `quality.coverage_percent` of the "
        "`ml` fit (share of the 100 equal-area "
        "cells reached); *verdict*: `quality.verdict.rating` of the `ml` fit when the program "
        "reports one, else - (each method's own rating is in brackets after its std; a `poor` fit "
        "exits with 6 but still prints its JSON); *F*, *axis ratio* (largest / smallest eigenvalue "
        "of W) and *|b| / F* of the "
        "`ml` fit. A refused fit shows the reason the program gives (`refused (REASON)` on "
        "stderr).\n\n";
  const std::vector<std::string> methods = method_names();
  md << "| recording | rows |";
  for (const auto& m : methods) md << " " << m << " std (%) |";
  md << " ml model | coverage | verdict | F | axis ratio | \\|b\\| / F | published |\n|";
  for (std::size_t k = 0; k < methods.size() + 9; ++k) md << " --- |";
  md << "\n";
  for (const auto& rec : recs) {
    const std::string file = root + "/" + rec.path;
    std::string row = fmt::format("| {} (`{}`) |", rec.label, rec.path);
    std::string tail;
    std::string rows = "-";
    for (const auto& m : methods) {
      const CliResult r =
          run_cli(fmt::format("{} fit {} --method {} --json {}", shell_quote(magcal),
                              shell_quote(file), m, rec.extra_args));
      if (r.json.is_discarded() || !r.json.is_object() || !r.json.contains("quality")) {
        row += r.refusal.empty() ? fmt::format(" refused (exit {}) |", r.exit_code)
                                 : fmt::format(" refused: {} |", r.refusal);
        continue;
      }
      const auto& q = r.json["quality"];
      std::string rating;
      if (q.contains("verdict") && q["verdict"].is_object())
        rating = q["verdict"].value("rating", std::string());
      row += fmt::format(" {:.2f}{} |", q.value("residual_std_percent", 0.0),
                         rating.empty() ? std::string() : " (" + rating + ")");
      rows = std::to_string(q.value("samples", 0));
      if (m == "ml") {
        const double f = r.json.value("field_strength", 0.0);
        Eigen::Matrix3d w;
        Eigen::Vector3d b;
        for (int i = 0; i < 3; ++i) {
          b(i) = r.json["hard_iron"][i].get<double>();
          for (int j = 0; j < 3; ++j) w(i, j) = r.json["soft_iron"][i][j].get<double>();
        }
        const Eigen::Vector3d ev = Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d>(w).eigenvalues();
        const std::string verdict = rating.empty() ? std::string("-") : rating;
        tail = fmt::format(" {} | {} | {} | {:.4g} | {:.2f} | {:.2f} | {} |",
                           r.json.value("model", std::string("-")),
                           q.contains("coverage_percent")
                               ? fmt::format("{:.0f} %", q["coverage_percent"].get<double>())
                               : std::string("-"),
                           verdict, f, ev.maxCoeff() / ev.minCoeff(), b.norm() / f, rec.published);
      }
    }
    if (tail.empty()) tail = fmt::format(" - | - | - | - | - | - | {} |", rec.published);
    // rows after the label
    const auto bar = row.find('|', 1);
    row.insert(bar + 1, fmt::format(" {} |", rows));
    md << row << tail << "\n";
  }
  md << "\nThe reader's test inputs in `tests/data/reader/` are the first 3 to 10 rows of real "
        "recordings (`tests/data/reader/SOURCES.md`): too few samples for any fit, so they are not "
        "in the table.\n";
  return md.str();
}

// Replaces the text between <!-- BEGIN GENERATED name --> and <!-- END GENERATED name --> (the
// markers kept), or appends a new titled section with the markers.
void replace_section(std::string* doc, const std::string& name, const std::string& title,
                     const std::string& body) {
  const std::string begin = "<!-- BEGIN GENERATED " + name + " -->";
  const std::string end = "<!-- END GENERATED " + name + " -->";
  const auto b = doc->find(begin);
  const auto e = doc->find(end);
  if (b != std::string::npos && e != std::string::npos && e > b) {
    doc->replace(b + begin.size(), e - (b + begin.size()), "\n" + body + "\n");
    return;
  }
  if (!doc->empty() && doc->back() != '\n') *doc += "\n";
  *doc += "\n## " + title + "\n\n" + begin + "\n" + body + "\n" + end + "\n";
}

}  // namespace

int main(int argc, char** argv) {
  std::string root = ".", magcal = "magcal", out;
  int seeds = 50;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--root") {
      root = value;
    } else if (key == "--magcal") {
      magcal = value;
    } else if (key == "--seeds") {
      seeds = std::stoi(value);
    } else if (key == "--out") {
      out = value;
    } else {
      std::fprintf(stderr, "accuracy: unknown option %s\n", key.c_str());
      return 2;
    }
  }
  if (out.empty()) out = root + "/docs/accuracy.md";
  const auto t0 = std::chrono::steady_clock::now();
  const std::string synthetic = synthetic_section(seeds);
  const auto t1 = std::chrono::steady_clock::now();
  const std::string recordings = recordings_section(root, magcal);
  const auto t2 = std::chrono::steady_clock::now();
  std::fprintf(stderr, "accuracy: synthetic %.1f s, recordings %.1f s\n",
               std::chrono::duration<double>(t1 - t0).count(),
               std::chrono::duration<double>(t2 - t1).count());
  if (out == "-") {
    std::cout << synthetic << "\n" << recordings;
    return 0;
  }
  std::string doc;
  {
    std::ifstream in(out);
    std::stringstream ss;
    ss << in.rdbuf();
    doc = ss.str();
  }
  replace_section(&doc, "accuracy", "Synthetic: every method against the truth and the bound",
                  synthetic);
  replace_section(&doc, "recordings", "Real recordings: every method", recordings);
  std::ofstream o(out + ".tmp");
  o << doc;
  o.close();
  if (!o || std::rename((out + ".tmp").c_str(), out.c_str()) != 0) {
    std::fprintf(stderr, "accuracy: cannot write %s\n", out.c_str());
    return 5;
  }
  std::fprintf(stderr, "accuracy: wrote %s\n", out.c_str());
  return 0;
}
