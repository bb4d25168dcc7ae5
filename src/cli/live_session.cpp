#include "live_session.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>

namespace magcal::cli {

namespace {

// Printable text of a line for a message: non-printing bytes as '?', at most 40 characters.
std::string printable(std::string_view s) {
  std::string out;
  for (const char c : s.substr(0, 40))
    out += std::isprint(static_cast<unsigned char>(c)) != 0 ? c : '?';
  if (s.size() > 40) out += "...";
  return out;
}

// Lines longer than this without a line end are not a sketch's output.
constexpr std::size_t kMaxLine = 4096;

// How long bytes must have been arriving before the garbage hint may appear: long enough for a
// few lines at 9600 baud, short enough that the hint comes within a second.
constexpr double kGarbageAfterS = 0.5;

}  // namespace

LiveSession::LiveSession(LiveOptions options)
    : options_(std::move(options)), parser_(options_.stream), buffer_(options_.buffer) {
  lo_ = Eigen::Vector3d::Constant(INFINITY);
  hi_ = -lo_;
}

LiveSession::~LiveSession() {
  if (running_.valid()) running_.wait();
}

void LiveSession::feed(std::string_view bytes, double now_s) {
  now_s_ = now_s;
  if (first_byte_s_ < 0 && !bytes.empty()) first_byte_s_ = now_s;
  std::size_t pos = 0;
  while (pos < bytes.size()) {
    const std::size_t nl = bytes.find('\n', pos);
    if (nl == std::string_view::npos) {
      partial_.append(bytes.substr(pos));
      if (partial_.size() > kMaxLine) {
        events_.push_back({now_s, partial_.size(), false, false});
        last_other_ = printable(partial_);
        partial_.clear();
      }
      break;
    }
    partial_.append(bytes.substr(pos, nl - pos));
    on_line(partial_, now_s);
    partial_.clear();
    pos = nl + 1;
  }
  if (!partial_.empty()) events_.push_back({now_s, 0, false, false});
  while (!events_.empty() && events_.front().t < now_s - 1.0) events_.pop_front();
}

void LiveSession::disconnected() {
  partial_.clear();
}

void LiveSession::on_line(std::string_view line, double now_s) {
  const io::StreamLine l = parser_.parse(line);
  events_.push_back({now_s, line.size() + 1, l.kind == io::LineKind::kSample, true});
  switch (l.kind) {
    case io::LineKind::kSample: {
      samples_.push_back(l.mag);
      buffer_.add(l.mag);
      lo_ = lo_.cwiseMin(l.mag);
      hi_ = hi_.cwiseMax(l.mag);
      coverage_.update(direction(l.mag));
      break;
    }
    case io::LineKind::kCal1:
    case io::LineKind::kCal2: {
      if (!echo_) break;
      const bool one = l.kind == io::LineKind::kCal1;
      const auto& expected = one ? echo_->expected1 : echo_->expected2;
      bool ok = expected.size() == l.cal.size();
      // Within the precision the device prints: half a unit of its last digit, and a float's
      // rounding of the value sent.
      for (std::size_t i = 0; ok && i < expected.size(); ++i)
        ok = std::fabs(l.cal[i] - expected[i]) <=
             0.5 * std::pow(10.0, -l.cal_decimals[i]) + 1e-6 * std::fabs(expected[i]);
      (one ? echo_->cal1_ok : echo_->cal2_ok) = ok;
      break;
    }
    case io::LineKind::kBadSample:
      ++bad_lines_;
      last_other_ = printable(line);
      break;
    case io::LineKind::kHeader:
      break;
    case io::LineKind::kOther:
      if (!line.empty()) last_other_ = printable(line);
      break;
  }
}

Eigen::Vector3d LiveSession::direction(const Eigen::Vector3d& x) const {
  if (calibration_) return calibration_->apply(x);
  // Before the first fit: from the middle of the per-axis extremes, as the balanced buffer does.
  return x - 0.5 * (lo_ + hi_);
}

void LiveSession::rebuild_coverage() {
  coverage_.reset();
  for (const auto& x : samples_) coverage_.update(direction(x));
}

bool LiveSession::tick(double now_s) {
  now_s_ = now_s;
  while (!events_.empty() && events_.front().t < now_s - 1.0) events_.pop_front();
  bool fresh = false;
  if (running_.valid() && running_.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
    latest_ = running_.get();
    fresh = true;
    if (latest_->accepted()) {
      calibration_ = latest_->calibration();
      last_good_ = record(*latest_);
      last_good_samples_ = samples_at_start_;
      rebuild_coverage();
    }
  }
  if (!running_.valid() && samples_.size() >= 10 && samples_.size() != samples_at_start_ &&
      now_s - last_start_s_ >= options_.fit_interval_s) {
    pipeline::CalibrateOptions o = options_.calibrate;
    o.find_remedies = false;  // a live view: the final fit looks for remedies
    o.rows = {};
    o.first_row = 1;
    std::vector<Eigen::Vector3d> copy = buffer_.samples();
    samples_at_start_ = samples_.size();
    last_start_s_ = now_s;
    running_ = std::async(std::launch::async,
                          [copy = std::move(copy), o]() { return pipeline::calibrate(copy, o); });
  }
  return fresh;
}

void LiveSession::reset() {
  if (running_.valid()) running_.wait();
  running_ = {};
  samples_.clear();
  buffer_ = io::BoundedSampleSet(options_.buffer);
  coverage_.reset();
  calibration_.reset();
  latest_.reset();
  lo_ = Eigen::Vector3d::Constant(INFINITY);
  hi_ = -lo_;
  samples_at_start_ = 0;
  bad_lines_ = 0;
}

pipeline::Outcome LiveSession::final_fit() const {
  return pipeline::calibrate(samples_, options_.calibrate);
}

std::string LiveSession::units() const {
  if (const auto u = parser_.mag_units()) return *u;
  return options_.units;
}

io::CalibrationRecord LiveSession::record(const pipeline::Outcome& outcome) const {
  const pipeline::InputDescription desc{options_.input_name, parser_.mag_column_names(),
                                        options_.stream.axes, options_.calibrate.sensor};
  io::CalibrationRecord rec = pipeline::make_record(outcome, desc);
  rec.units = units();
  rec.extra["input"]["format"] = io::to_string(parser_.format());
  return rec;
}

double LiveSession::rate() const {
  std::size_t n = 0;
  for (const auto& e : events_) n += (e.sample && e.t >= now_s_ - 1.0) ? 1 : 0;
  return static_cast<double>(n);
}

std::string LiveSession::garbage_hint(double now_s) const {
  if (first_byte_s_ < 0 || now_s - first_byte_s_ < kGarbageAfterS) return "";
  std::size_t bytes = 0, lines = 0, samples = 0;
  for (const auto& e : events_) {
    if (e.t < now_s - 1.0) continue;
    bytes += e.bytes;
    lines += e.line ? 1 : 0;
    samples += e.sample ? 1 : 0;
  }
  bytes += partial_.size();
  if (bytes < 16 || samples * 10 > lines + 1) return "";
  return fmt::format(
      "nothing readable in the last second: {} bytes, {} lines, {} samples{}: a wrong baud "
      "rate ({}) or a sketch that prints another format; expected Raw: or Uni: lines, a CSV "
      "header and rows, or lines of 3, 6 or 9 numbers",
      bytes, lines, samples, last_other_.empty() ? "" : fmt::format(" (last: '{}')", last_other_),
      options_.port_hint.empty() ? "check the sender" : options_.port_hint);
}

std::string LiveSession::turn_hint() const {
  if (samples_.size() < 10) return "waiting for samples";
  const auto sparse = pipeline::sparse_axis_counts(coverage_);
  if (sparse.empty()) {
    if (latest_ && latest_->accepted())
      return "every direction reached: press s to save, or keep turning to refine";
    return "keep turning the device slowly in all directions";
  }
  const auto worst = std::min_element(
      sparse.begin(), sparse.end(),
      [](const auto& a, const auto& b) { return a.reached * b.near < b.reached * a.near; });
  return fmt::format(
      "tilt so {0} points down (the field along {0}: down and towards magnetic north); {1} of "
      "{2} cells around {0} reached",
      worst->name, worst->reached, worst->near);
}

void LiveSession::expect_echo(std::vector<double> cal1, std::vector<double> cal2, double now_s) {
  EchoCheck e;
  e.expected1 = std::move(cal1);
  e.expected2 = std::move(cal2);
  e.sent_at_s = now_s;
  echo_ = std::move(e);
}

}  // namespace magcal::cli
