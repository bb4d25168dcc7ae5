// magcal/io/axis_remap.hpp - remapping a sensor's axes (swaps and sign flips) as the reader applies
// it to each triad (ReaderOptions::axes, accel_axes).
//
// Desktop tier: parse() throws std::invalid_argument for a malformed string.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <string_view>

namespace magcal::io {

/// Axis remapping, written like "x,-y,-z": the i-th item names the input axis (with its sign) that
/// becomes output axis i.
struct AxisRemap {
  std::array<int, 3> source{0, 1, 2};
  std::array<int, 3> sign{1, 1, 1};

  /// Parses "x,-y,-z" (items may carry '+' or '-', case-insensitive, spaces allowed). Throws
  /// std::invalid_argument ("expected three items like x,-y,-z each naming x, y or z once, found
  /// '...'"); the message names no option: a caller that took the string from one (a command-line
  /// flag, a file's key) puts its name in front.
  static AxisRemap parse(std::string_view spec);
  /// out[i] = sign[i] * in[source[i]].
  Eigen::Vector3d apply(const Eigen::Vector3d& in) const {
    return {sign[0] * in[source[0]], sign[1] * in[source[1]], sign[2] * in[source[2]]};
  }
  bool is_identity() const;
  /// "x,-y,-z" (the form parse() reads back).
  std::string to_string() const;
};

}  // namespace magcal::io
