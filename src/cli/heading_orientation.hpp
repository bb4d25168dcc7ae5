// heading with a gyroscope: core::OrientationFilter fed row by row (docs/cli.md, docs/ahrs.md).
// The gyroscope's and the time's columns are extra columns of the magnetometer's reader; this
// file finds them, converts their units and turns the filter's orientation into heading, pitch
// and roll in the conventions of the per-sample compass (docs/conventions.md).
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "magcal/core/heading.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/io/axis_remap.hpp"
#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

struct OrientationArgs {
  std::string gyro_columns;         ///< --gyro-columns, "" = by header name
  std::string gyro_units = "auto";  ///< --gyro-units: auto (from the names), rad/s, deg/s
  std::string filter = "auto";      ///< --filter: auto (with a gyroscope), orientation, none
  std::optional<double> rate_hz;    ///< --rate: the rows' rate instead of the time column
  std::optional<double> dip_deg;    ///< --dip, or the geomagnetic model's with --location
};

/// The extra columns the reader must look for, appended to `extra` (gyroscope x, y, z, then the
/// time unless --rate): not required, so that a file without them is read as before. Returns the
/// index of the first one. Throws std::invalid_argument for a malformed --gyro-columns.
std::size_t add_orientation_columns(const OrientationArgs& a, const std::string& time_column,
                                    std::vector<io::ExtraColumn>* extra);

/// One row's heading from the filter, and the filter's own columns.
class HeadingOrientation {
 public:
  /// `first_extra`: add_orientation_columns()'s index; `field_strength`: the calibration's F;
  /// `gyro_to_body`: the accelerometer's remap to the body frame (the gyroscope shares it).
  HeadingOrientation(const OrientationArgs& a, std::size_t first_extra, double field_strength,
                     const io::AxisRemap& gyro_to_body);

  /// After the first row: whether the filter runs (a gyroscope found, --filter not none, an
  /// accelerometer present). Throws std::invalid_argument when --filter orientation or
  /// --gyro-columns asks for it and it cannot run, or without a time column or --rate.
  bool resolve(const io::ReaderInfo& info, bool accel, const std::string& file);
  /// The names of the columns it adds before heading_deg, each followed by a comma.
  static std::string header();
  /// Updates the filter with the row (field and specific force in the NED body frame) and
  /// returns the heading, pitch and roll of its orientation with the row's dip. Throws
  /// io::InputError naming the line when the time does not increase.
  core::Heading update(const io::Row& row, const Eigen::Vector3d& m_body,
                       const Eigen::Vector3d& f_body, const core::Heading& compass);
  /// The columns of header() for the last row, each followed by a comma.
  std::string fields() const;
  /// Rows whose gyroscope exceeded 35 rad/s (the units are probably deg/s).
  std::size_t fast_rows() const { return fast_rows_; }
  const std::string& gyro_units() const { return units_; }

 private:
  OrientationArgs args_;
  std::size_t first_extra_;
  core::OrientationFilter<float> filter_;
  io::AxisRemap gyro_to_body_;
  double gyro_sign_ = 1;   ///< -1 for an improper remap (the rate is an axial vector)
  double gyro_scale_ = 1;  ///< to rad/s
  double time_scale_ = 1;  ///< to seconds
  bool timed_ = false;
  std::string units_ = "rad/s", file_;
  std::optional<double> last_t_, last_gyro_t_;
  std::size_t fast_rows_ = 0;
};

}  // namespace magcal::cli
