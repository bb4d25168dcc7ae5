// Frames and orientations (include/magcal/io/frames.hpp).
#include "magcal/io/frames.hpp"

#include <fmt/format.h>

#include <Eigen/Geometry>
#include <array>
#include <charconv>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace magcal::io {
namespace {

constexpr double kRotationTolerance = 1e-6;
constexpr const char* kExpected =
    "expected a rotation name (none, yaw-90, roll-180, roll-180-yaw-90, pitch-270, ...: roll, "
    "pitch, yaw in degrees, in that order) or nine numbers r00,r01,...,r22 (v_target = R "
    "v_sensor, row-major)";

[[noreturn]] void bad(std::string_view text, const std::string& why) {
  throw std::invalid_argument(fmt::format("orientation '{}': {}; {}", text, why, kExpected));
}

std::vector<std::string_view> split(std::string_view text, char sep) {
  std::vector<std::string_view> parts;
  std::size_t start = 0;
  while (true) {
    const std::size_t at = text.find(sep, start);
    parts.push_back(text.substr(start, at == std::string_view::npos ? at : at - start));
    if (at == std::string_view::npos) return parts;
    start = at + 1;
  }
}

bool to_double(std::string_view t, double* v) {
  const auto res = std::from_chars(t.data(), t.data() + t.size(), *v);
  return !t.empty() && res.ec == std::errc() && res.ptr == t.data() + t.size() && std::isfinite(*v);
}

Eigen::Matrix3d parse_matrix(std::string_view text, const std::vector<std::string_view>& items) {
  if (items.size() != 9) bad(text, fmt::format("found {} numbers, not 9", items.size()));
  Eigen::Matrix3d r;
  for (int i = 0; i < 9; ++i)
    if (!to_double(items[static_cast<std::size_t>(i)], &r(i / 3, i % 3)))
      bad(text, fmt::format("'{}' is not a number", items[static_cast<std::size_t>(i)]));
  const double orthogonality = (r.transpose() * r - Eigen::Matrix3d::Identity()).norm();
  if (!(orthogonality <= kRotationTolerance) || !(r.determinant() > 0))
    bad(text, fmt::format("not a rotation (|R^T R - I| = {:.3g}, det = {:.6g}; a rotation has "
                          "R^T R = I to 1e-6 and det = +1)",
                          orthogonality, r.determinant()));
  return r;
}

Eigen::Matrix3d parse_name(std::string_view text) {
  if (text == "none") return Eigen::Matrix3d::Identity();
  const auto parts = split(text, '-');
  if (parts.size() % 2 != 0) bad(text, "the name is not AXIS-DEGREES pairs");
  static constexpr std::array<std::string_view, 3> kAxes = {"roll", "pitch", "yaw"};
  std::array<double, 3> deg = {0, 0, 0};
  int next = 0;  // roll, pitch, yaw in this order, each at most once
  for (std::size_t i = 0; i < parts.size(); i += 2) {
    int axis = next;
    while (axis < 3 && parts[i] != kAxes[static_cast<std::size_t>(axis)]) ++axis;
    if (axis == 3)
      bad(text, fmt::format("'{}' is not roll, pitch or yaw (or out of order)", parts[i]));
    if (!to_double(parts[i + 1], &deg[static_cast<std::size_t>(axis)]))
      bad(text, fmt::format("'{}' is not a number of degrees", parts[i + 1]));
    next = axis + 1;
  }
  const double k = M_PI / 180.0;
  return (Eigen::AngleAxisd(deg[2] * k, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(deg[1] * k, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(deg[0] * k, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

}  // namespace

bool is_known_frame(std::string_view frame) {
  return frame.empty() || frame == kFrameSensor || frame == kFrameArdupilotBody;
}

Eigen::Matrix3d parse_orientation(std::string_view text) {
  if (text.empty()) bad(text, "empty");
  const auto items = split(text, ',');
  return items.size() > 1 ? parse_matrix(text, items) : parse_name(text);
}

core::Calibration<double> rotated(const core::Calibration<double>& cal, const Eigen::Matrix3d& r) {
  core::Calibration<double> out = cal;
  out.hard_iron = r * cal.hard_iron;
  out.soft_iron = r * cal.soft_iron * r.transpose();
  out.soft_iron = 0.5 * (out.soft_iron + out.soft_iron.transpose()).eval();  // exactly symmetric
  // A diagonal W stays diagonal only under axis permutations and sign flips.
  const double off = out.soft_iron.norm() - out.soft_iron.diagonal().norm();
  if (cal.model == core::ModelKind::kDiagonal && off > 1e-12 * out.soft_iron.norm())
    out.model = core::ModelKind::kFull;
  return out;
}

}  // namespace magcal::io
