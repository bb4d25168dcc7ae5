// magcal/io/frames.hpp - the frames a calibration can be in, and moving one between them.
//
// A calibration is fitted to samples in some frame and holds there: m_cal = W (m_raw - b). With
// the samples' frame rotated by R (v_new = R v_old, R a rotation), the same physical correction
// is
//
//     b_new = R b,   W_new = R W R^T,   m_cal_new = R m_cal_old,
//
// since W_new (R m_raw - R b) = R W (m_raw - b). F is unchanged.
//
// Frame names (the calibration file's "frame" key):
//   "sensor"          the magnetometer's own axes as the autopilot's driver publishes them, before
//                     any user orientation parameter: PX4's sensor_mag (CAL_MAGn_* apply here,
//                     before CAL_MAGn_ROT), ArduPilot's field before COMPASS_ORIENT.
//   "ardupilot-body"  after ArduPilot's orientation (COMPASS_ORIENT for an external compass,
//                     AHRS_ORIENTATION for an internal one): where COMPASS_OFS/DIA/ODI apply.
//   ""                unknown.
#pragma once

#include <Eigen/Core>
#include <string>
#include <string_view>

#include "magcal/core/calibration.hpp"

namespace magcal::io {

inline constexpr std::string_view kFrameSensor = "sensor";
inline constexpr std::string_view kFrameArdupilotBody = "ardupilot-body";

/// Whether `frame` is one of the names above ("" included).
bool is_known_frame(std::string_view frame);

/// The rotation R_to_from (v_to = R v_from) an orientation describes, from
///  - a name: "none", or "roll-A", "pitch-B", "yaw-C" joined in that order with '-' (any subset,
///    degrees, e.g. "yaw-90", "roll-180-yaw-90", "roll-90-pitch-68-yaw-293"), the convention of
///    ArduPilot's Rotation names (ROTATION_ROLL_180_YAW_90) and PX4's CAL_MAGn_ROT names:
///    R = Rz(yaw) Ry(pitch) Rx(roll), applied to the sensor's vector;
///  - or nine numbers r00,r01,...,r22 (row-major), a rotation to 1e-6.
/// Throws std::invalid_argument naming the text and what was expected.
Eigen::Matrix3d parse_orientation(std::string_view text);

/// The calibration with its samples' frame rotated by R (v_new = R v_old), as above.
core::Calibration<double> rotated(const core::Calibration<double>& cal, const Eigen::Matrix3d& r);

}  // namespace magcal::io
