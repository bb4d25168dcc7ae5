#include "heading_orientation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <stdexcept>

#include "accel_file.hpp"
#include "magcal/io/input_error.hpp"

namespace magcal::cli {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

bool has(const std::string& s, const char* part) {
  return s.find(part) != std::string::npos;
}

// Header names of the gyroscope's axis `axis` ('x', 'y' or 'z'), tried in order.
std::vector<std::string> gyro_names(char axis) {
  std::vector<std::string> out;
  for (const char* stem : {"gyr_", "gyro_", "gyroscope_", "g", "w", "gyr", "gyro"})
    for (const char* unit : {"_rad_s", "_deg_s", "_dps", "_rads", ""})
      out.push_back(fmt::format("{}{}{}", stem, axis, unit));
  const char upper = static_cast<char>(std::toupper(axis));
  out.push_back(fmt::format("rotationRate{}", upper));
  // x-io's exports: "Gyroscope X (deg/s)".
  for (const char* unit : {" (deg/s)", " (rad/s)", ""})
    out.push_back(fmt::format("Gyroscope {}{}", upper, unit));
  return out;
}

}  // namespace

std::size_t add_orientation_columns(const OrientationArgs& a, const std::string& time_column,
                                    std::vector<io::ExtraColumn>* extra) {
  const std::size_t first = extra->size();
  if (!a.gyro_columns.empty()) {
    std::array<std::string, 3> items;
    try {
      items = io::parse_column_list(a.gyro_columns);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(fmt::format("--gyro-columns: {}", e.what()));
    }
    for (const std::string& item : items) {
      io::ExtraColumn c;
      c.label = "gyroscope";
      c.required = true;
      if (std::all_of(item.begin(), item.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
        c.index = std::stoul(item);
      else
        c.names = {item};
      extra->push_back(c);
    }
  } else {
    for (char axis : {'x', 'y', 'z'}) {
      io::ExtraColumn c;
      c.label = "gyroscope";
      c.names = gyro_names(axis);
      extra->push_back(c);
    }
  }
  if (!a.rate_hz) {
    io::ExtraColumn t = time_columns(time_column)[0];
    t.required = false;
    extra->push_back(t);
  }
  return first;
}

HeadingOrientation::HeadingOrientation(const OrientationArgs& a, std::size_t first_extra,
                                       double field_strength, const io::AxisRemap& gyro_to_body)
    : args_(a), first_extra_(first_extra), gyro_to_body_(gyro_to_body) {
  core::OrientationFilter<float>::Settings s;
  s.field_strength = static_cast<float>(field_strength);
  if (a.dip_deg) s.dip_deg = static_cast<float>(*a.dip_deg);
  filter_ = core::OrientationFilter<float>(s);
  Eigen::Matrix3d m;
  for (int i = 0; i < 3; ++i) m.col(i) = gyro_to_body.apply(Eigen::Vector3d::Unit(i));
  gyro_sign_ = m.determinant() < 0 ? -1.0 : 1.0;
}

bool HeadingOrientation::resolve(const io::ReaderInfo& info, bool accel, const std::string& file) {
  file_ = file;
  const auto& x = info.extra_columns;
  const bool gyro = x.size() >= first_extra_ + 3 && x[first_extra_].column &&
                    x[first_extra_ + 1].column && x[first_extra_ + 2].column;
  const bool asked = args_.filter == "orientation" || !args_.gyro_columns.empty();
  if (args_.filter == "none") return false;
  if (!gyro || !accel) {
    if (asked)
      throw std::invalid_argument(
          fmt::format("{}: --filter orientation needs gyroscope columns (gyr_x, gyro_x, gx, ... or "
                      "--gyro-columns) and accelerometer columns; found {}",
                      file, gyro ? "no accelerometer" : "no gyroscope"));
    return false;
  }
  // Units: stated, else from the header names (deg, dps: degrees per second), else rad/s.
  std::string units = args_.gyro_units;
  if (units == "auto") {
    const std::string name = lower(x[first_extra_].name);
    units = has(name, "deg") || has(name, "dps") ? "deg/s" : "rad/s";
  }
  units_ = units;
  gyro_scale_ = units == "deg/s" ? kDeg : 1.0;
  if (!args_.rate_hz) {
    const io::ExtraColumnInfo& t = x[first_extra_ + 3];
    if (!t.column)
      throw std::invalid_argument(fmt::format(
          "{}: the orientation filter needs the time of each row: found no time column "
          "(seconds_elapsed, time_s, t, time, timestamp, ...); pass --time-column or --rate",
          file));
    const std::string n = lower(t.name);
    time_scale_ = has(n, "_us") || n == "timeus" ? 1e-6
                  : has(n, "_ms")                ? 1e-3
                  : has(n, "_ns")                ? 1e-9
                                                 : 1.0;
    timed_ = true;
  }
  return true;
}

std::string HeadingOrientation::header() {
  return "q_w,q_x,q_y,q_z,gyro_bias_x_rad_s,gyro_bias_y_rad_s,gyro_bias_z_rad_s,mag_disturbed,";
}

core::Heading HeadingOrientation::update(const io::Row& row, const Eigen::Vector3d& m_body,
                                         const Eigen::Vector3d& f_body,
                                         const core::Heading& compass) {
  double t = 0;
  if (timed_) {
    t = row.extra[first_extra_ + 3] * time_scale_;
    if (!std::isfinite(t) || (last_t_ && t <= *last_t_))
      throw io::InputError(
          file_, row.line, 0,
          fmt::format("the time must be a number larger than the previous row's (the "
                      "orientation filter integrates the gyroscope over it); found {}",
                      row.extra[first_extra_ + 3]));
  } else {
    t = last_t_ ? *last_t_ + 1.0 / *args_.rate_hz : 0.0;
  }
  const double dt = last_t_ ? t - *last_t_ : 0.0;
  const Eigen::Vector3d w_in(row.extra[first_extra_], row.extra[first_extra_ + 1],
                             row.extra[first_extra_ + 2]);
  if (w_in.allFinite()) {  // a row without a gyroscope sample (a slower sensor's row) skips it
    const Eigen::Vector3d w = gyro_sign_ * gyro_to_body_.apply(w_in) * gyro_scale_;
    if (w.norm() > 35.0) ++fast_rows_;
    filter_.update_gyro(w.cast<float>(),
                        static_cast<float>(last_gyro_t_ ? t - *last_gyro_t_ : 0.0));
    last_gyro_t_ = t;
  }
  filter_.update_accel(f_body.cast<float>(), static_cast<float>(dt));
  filter_.update_mag(m_body.cast<float>(), static_cast<float>(dt));
  last_t_ = t;

  // The filter's q_world_body (world ENU, body NED) as Z-Y-X Euler angles in the NED world.
  const Eigen::Matrix3d r_enu = filter_.orientation().cast<double>().toRotationMatrix();
  Eigen::Matrix3d enu_to_ned;
  enu_to_ned << 0, 1, 0, 1, 0, 0, 0, 0, -1;
  const Eigen::Matrix3d r = enu_to_ned * r_enu;
  core::Heading h = compass;
  h.heading_deg = core::wrap_360(std::atan2(r(1, 0), r(0, 0)) / kDeg);
  h.attitude.pitch_deg = -std::asin(std::clamp(r(2, 0), -1.0, 1.0)) / kDeg;
  h.attitude.roll_deg = std::atan2(r(2, 1), r(2, 2)) / kDeg;
  h.reliable = filter_.heading_initialised() &&
               std::fabs(h.attitude.pitch_deg) <= core::kMaxReliablePitchDeg;
  return h;
}

std::string HeadingOrientation::fields() const {
  const Eigen::Quaternionf q = filter_.orientation();
  const Eigen::Vector3f b = filter_.gyro_bias();
  return fmt::format("{:.6f},{:.6f},{:.6f},{:.6f},{:.6g},{:.6g},{:.6g},{},", q.w(), q.x(), q.y(),
                     q.z(), b.x(), b.y(), b.z(), filter_.mag_disturbed() ? 1 : 0);
}

}  // namespace magcal::cli
