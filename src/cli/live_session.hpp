// magcal live: the session. Lines in, through the one stream parser (magcal/io/stream_lines.hpp);
// every sample kept, and a coverage-balanced buffer (io::BoundedSampleSet) fitted in the
// background through the calibration pipeline (pipeline::calibrate), never a fit of its own; the
// coverage of every sample under the latest calibration; the hint of what to turn next; the
// check that what arrives is readable at all; the device's Cal1:/Cal2: echo.
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <cstddef>
#include <deque>
#include <future>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/core/coverage.hpp"
#include "magcal/io/bounded_samples.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/stream_lines.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/record.hpp"

namespace magcal::cli {

struct LiveOptions {
  pipeline::CalibrateOptions calibrate;  ///< fit's options: the final fit uses exactly these
  io::StreamOptions stream;              ///< --columns, --axes
  std::string input_name;                ///< PORT, "<stdin>", the replayed file
  std::string units;                     ///< --units when given, else ""
  std::size_t buffer = 2000;             ///< samples in the background fit's balanced buffer
  double fit_interval_s = 0.5;           ///< at most one background fit started per interval
  std::string port_hint;                 ///< for the garbage hint: "--baud 115200"
};

/// A device's echo of its stored calibration, checked against what was written.
struct EchoCheck {
  std::vector<double> expected1, expected2;  ///< Cal1's 10 and Cal2's 9 values as sent
  bool cal1_ok = false, cal2_ok = false;
  double sent_at_s = 0;
  bool confirmed() const { return cal1_ok && cal2_ok; }
};

class LiveSession {
 public:
  explicit LiveSession(LiveOptions options);
  ~LiveSession();

  /// Bytes from the device, split into lines (a partial line waits for the rest).
  void feed(std::string_view bytes, double now_s);
  /// The device went away: a partial line is dropped; the samples stay.
  void disconnected();
  /// Harvests a finished background fit and starts the next one; true when a new outcome came.
  bool tick(double now_s);
  /// Forgets every sample, the fits and the coverage.
  void reset();

  /// fit's pipeline on every sample received, with fit's options (blocking).
  pipeline::Outcome final_fit() const;
  /// The calibration file's record of an accepted outcome (units when known).
  io::CalibrationRecord record(const pipeline::Outcome& outcome) const;

  const std::vector<Eigen::Vector3d>& samples() const { return samples_; }
  const core::CoverageMap& coverage() const { return coverage_; }
  /// The latest background outcome (accepted or refused); nullopt before the first.
  const std::optional<pipeline::Outcome>& latest() const { return latest_; }
  /// The last accepted background outcome's record (what the autosave holds).
  const std::optional<io::CalibrationRecord>& last_good() const { return last_good_; }
  std::size_t last_good_samples() const { return last_good_samples_; }
  /// Sample lines per second over the last second.
  double rate() const;
  /// Non-empty when nearly nothing readable arrived over the last second (while bytes did):
  /// what came, and what to check.
  std::string garbage_hint(double now_s) const;
  /// What to turn next, in plain words.
  std::string turn_hint() const;
  io::StreamFormat format() const { return parser_.format(); }
  /// The magnetometer's unit: the format's (uT for Raw:/Uni:) or --units; "" when unknown.
  std::string units() const;
  /// The last complete line that was not a sample (for messages).
  const std::string& last_other_line() const { return last_other_; }
  std::size_t bad_sample_lines() const { return bad_lines_; }

  /// Starts checking the device's echo against these values.
  void expect_echo(std::vector<double> cal1, std::vector<double> cal2, double now_s);
  const std::optional<EchoCheck>& echo() const { return echo_; }

 private:
  void on_line(std::string_view line, double now_s);
  void rebuild_coverage();
  Eigen::Vector3d direction(const Eigen::Vector3d& x) const;

  LiveOptions options_;
  io::StreamLineParser parser_;
  std::string partial_;
  std::vector<Eigen::Vector3d> samples_;
  io::BoundedSampleSet buffer_;
  core::CoverageMap coverage_;
  std::optional<core::Calibration<double>> calibration_;  ///< the latest accepted
  Eigen::Vector3d lo_, hi_;                               ///< per-axis extremes (before a fit)
  std::future<pipeline::Outcome> running_;
  double last_start_s_ = -1e9;
  std::size_t samples_at_start_ = 0;
  std::optional<pipeline::Outcome> latest_;
  std::optional<io::CalibrationRecord> last_good_;
  std::size_t last_good_samples_ = 0;
  // The last second: one entry per line (or chunk without a line end).
  struct Event {
    double t;
    std::size_t bytes;
    bool sample;
    bool line;
  };
  std::deque<Event> events_;
  double first_byte_s_ = -1;
  double now_s_ = 0;
  std::string last_other_;
  std::size_t bad_lines_ = 0;
  std::optional<EchoCheck> echo_;
};

}  // namespace magcal::cli
