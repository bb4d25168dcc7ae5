// magcal/core/orientation_filter.hpp - gyro-aided orientation (attitude and heading) from a
// gyroscope, an accelerometer and a calibrated magnetometer, with gyroscope bias estimation, rest
// detection and rejection of accelerations and of magnetic disturbances. Derivation and figures:
// docs/ahrs.md. The structure follows VQF (D. Laidig, T. Seel, "VQF: Highly accurate IMU
// orientation estimation with bias estimation and magnetic disturbance rejection", Information
// Fusion 91, 2023): the gyroscope is integrated on its own, the accelerometer is low-pass filtered
// in that almost inertial frame, and the magnetometer corrects only the heading; this
// implementation is written from the paper's equations and differs in its bias estimator
// (sequential scalar Kalman updates), its low-pass filters (exactly discretised for any time
// step) and its disturbance handling (roll-back of the last heading corrections at the onset).
//
// Firmware tier: fixed memory, no heap, no exceptions, no I/O, no clocks. Every update takes the
// time since that sensor's previous sample, so the three sensors may run at different and
// irregular rates.
//
// Frames. The sensor frame is whatever right-handed frame the three sensors share (remap them
// first). The world frame is east-north-up (ENU): x east, y north (magnetic north: the filter
// knows no declination), z up. The accelerometer reports specific force (a still sensor reads +g
// along the world's up, in any unit); the magnetometer is calibrated (any unit). orientation()
// is the unit quaternion q_world_sensor: v_world = q * v_sensor * q^-1.
// Heading of a sensor axis a: the azimuth of q a clockwise from north, atan2(v_x, v_y).
#pragma once

#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <cstdint>
#include <limits>

#include "magcal/core/types.hpp"

namespace magcal::core {

template <typename Scalar>
class OrientationFilter {
 public:
  using Vec3 = Vector3<Scalar>;
  using Mat3 = Matrix3<Scalar>;
  using Quat = Eigen::Quaternion<Scalar>;

  /// Defaults: one set for every recording (docs/ahrs.md says how they were chosen).
  struct Settings {
    /// Time constant of the specific force's low-pass filter in the gyroscope's frame, seconds:
    /// the tilt follows the accelerometer this slowly, so accelerations average out.
    Scalar tau_accel_s = Scalar(2);
    /// Time constant of the heading correction by the magnetometer, seconds.
    Scalar tau_mag_s = Scalar(9);
    /// Expected |m| of the calibrated magnetometer (the calibration's F), in its units; 0: learned
    /// from the first undisturbed seconds.
    Scalar field_strength = Scalar(0);
    /// Expected dip (inclination, positive when the field points down), degrees; NaN: learned.
    Scalar dip_deg = std::numeric_limits<Scalar>::quiet_NaN();
    /// A field whose norm is off F by more than this fraction, or whose dip is off the reference
    /// by more than mag_dip_tolerance_deg, is a disturbance: the heading holds on the gyroscope.
    Scalar mag_norm_tolerance = Scalar(0.04);
    Scalar mag_dip_tolerance_deg = Scalar(5);
    /// Time constant of the low-pass filter on the norm and dip that are tested, seconds.
    Scalar tau_mag_test_s = Scalar(0.05);
    /// The field must pass the test this long before it corrects the heading again, seconds.
    Scalar mag_undisturbed_min_s = Scalar(0.5);
    /// At a disturbance's onset the heading corrections of about this many seconds before it are
    /// undone (the field drifts off before the test trips).
    Scalar mag_rollback_s = Scalar(1.5);
    /// After a disturbance the heading correction is this many times faster, for as long as the
    /// disturbance lasted (at most mag_recovery_max_s), when it lasted mag_recovery_min_s or more
    /// (the gyroscope's drift over shorter ones is small: the usual gain corrects it).
    Scalar mag_recovery_factor = Scalar(2);
    Scalar mag_recovery_min_s = Scalar(5);
    Scalar mag_recovery_max_s = Scalar(60);
    /// A disturbed field that stays consistent (norm and dip within the tolerances of their own
    /// slow average) this long while the sensor turns becomes the new reference, seconds (a
    /// wrong F or a new place); 0 disables.
    Scalar mag_new_reference_s = Scalar(20);
    /// Time constant of the learned dip (and norm, without F), seconds.
    Scalar tau_mag_reference_s = Scalar(20);
    /// Rest: the gyroscope within rest_gyro_deg_s and the specific force within
    /// rest_accel_fraction of its norm of their 0.5 s low-pass values, for rest_min_s.
    Scalar rest_gyro_deg_s = Scalar(2);
    Scalar rest_accel_fraction = Scalar(0.05);
    Scalar rest_min_s = Scalar(1.5);
    /// Gyroscope bias (Kalman filter, deg/s): its starting standard deviation, its random walk
    /// (deg/s per sqrt(s)), and the noise densities (deg/s sqrt(s)) of its measurement at rest
    /// (the gyroscope's mean) and in motion (the rate of the accelerometer's and magnetometer's
    /// corrections); |bias| is clamped to bias_max_deg_s.
    Scalar bias_sigma0_deg_s = Scalar(0.5);
    Scalar bias_random_walk_deg_s = Scalar(0.003);
    Scalar bias_rest_noise_deg_s = Scalar(0.03);
    Scalar bias_motion_noise_deg_s = Scalar(0.3);
    Scalar bias_max_deg_s = Scalar(5);
  };

  explicit OrientationFilter(const Settings& settings = Settings()) : s_(settings) { reset(); }

  void reset();
  const Settings& settings() const { return s_; }

  /// Angular rate, rad/s, sensor frame; dt_s: seconds since the previous gyroscope sample (the
  /// rate is held over that interval). A non-finite sample or dt_s <= 0 is ignored.
  void update_gyro(const Vec3& w_rad_s, Scalar dt_s);
  /// Specific force (any unit), sensor frame; dt_s: seconds since the previous accelerometer
  /// sample (the first sample initialises the tilt and ignores dt_s).
  void update_accel(const Vec3& f, Scalar dt_s);
  /// Calibrated field (any unit), sensor frame; dt_s: seconds since the previous magnetometer
  /// sample. Needs a tilt (ignored before the first accelerometer sample).
  void update_mag(const Vec3& m, Scalar dt_s);

  /// q_world_sensor, world ENU (see the file comment).
  Quat orientation() const;
  /// Without the magnetometer's heading: the gyroscope and the accelerometer only.
  Quat orientation_6d() const { return q_inc_ * q_gyr_; }
  /// Estimated gyroscope bias, rad/s, sensor frame (subtracted from every gyroscope sample).
  Vec3 gyro_bias() const { return bias_; }
  /// Its standard deviation per axis, rad/s.
  Vec3 gyro_bias_sigma() const { return p_.diagonal().cwiseSqrt(); }
  bool at_rest() const { return rest_time_ >= s_.rest_min_s; }
  /// The last magnetometer sample was judged disturbed (or not yet usable): the heading holds on
  /// the gyroscope.
  bool mag_disturbed() const { return mag_disturbed_; }
  /// The reference the field is tested against (NaN until learned): norm (field units), dip (deg).
  Scalar mag_reference_norm() const { return ref_norm_; }
  Scalar mag_reference_dip_deg() const { return ref_dip_deg_; }
  /// Whether a magnetometer sample has set the heading yet.
  bool heading_initialised() const { return heading_init_; }

 private:
  static constexpr std::size_t kHistory = 8;  ///< heading-offset snapshots kept for the roll-back

  void bias_measurement(const Vec3& row_world_to_body, Scalar y, Scalar r);
  void learn_reference(Scalar norm, Scalar dip_deg, Scalar dt_s);
  bool field_consistent(Scalar norm, Scalar dip_deg) const;
  void track_new_reference(Scalar norm, Scalar dip_deg, Scalar dt_s, bool ok);
  void correct_heading(const Vec3& m_e, Scalar dt_s);
  void push_history(Scalar dt_s);

  Settings s_;
  Quat q_gyr_, q_inc_;      ///< sensor -> inertial (gyro only), inertial -> tilt-corrected
  Scalar delta_ = 0;        ///< heading offset about the world's up, rad
  Vec3 acc_lp1_, acc_lp2_;  ///< specific force low-pass (two cascaded first-order sections)
  bool acc_init_ = false;
  Vec3 bias_;
  Mat3 p_;  ///< bias covariance, (rad/s)^2
  /// R_world_sensor low-passed as the specific force is (two sections, tau_accel_s) and its
  /// third row as the heading correction is (tau_mag_s): the corrections answer a drift R b
  /// through these filters, so their rates measure the filtered R times the bias error (A9).
  Mat3 r_lp1_, r_lp2_;
  Vec3 r_mag_lp_;
  // rest detection
  Vec3 rest_gyr_lp_, rest_acc_lp_;
  bool rest_init_ = false;
  Scalar rest_time_ = 0;
  // magnetometer
  bool heading_init_ = false, mag_disturbed_ = true;
  Scalar mag_norm_lp_ = 0, mag_dip_lp_ = 0;
  bool mag_lp_init_ = false;
  Scalar ref_norm_, ref_dip_deg_;
  Scalar ref_learn_time_ = 0;
  Scalar undisturbed_time_ = 0, disturbed_time_ = 0, recovery_left_ = 0;
  Scalar mag_time_ = 0;  ///< magnetometer updates' time since the start, s
  std::uint32_t mag_updates_ = 0;
  // candidate new reference
  Scalar cand_norm_ = 0, cand_dip_deg_ = 0, cand_time_ = 0, cand_turn_rad_ = 0;
  // heading-offset history for the roll-back: delta at the snapshot times
  std::array<Scalar, kHistory> hist_delta_{};
  std::array<Scalar, kHistory> hist_time_{};
  std::size_t hist_next_ = 0, hist_count_ = 0;
  Scalar hist_last_time_ = 0;
  Scalar last_gyro_norm_ = 0;  ///< |w - bias| of the last gyroscope sample, rad/s
};

extern template class OrientationFilter<float>;
extern template class OrientationFilter<double>;

}  // namespace magcal::core
