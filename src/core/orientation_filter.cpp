// Gyro-aided orientation filter (include/magcal/core/orientation_filter.hpp; derivation in
// docs/ahrs.md, equation numbers (A1)..(A12) there).
#include "magcal/core/orientation_filter.hpp"

#include <algorithm>
#include <cmath>

namespace magcal::core {

namespace {

template <typename Scalar>
constexpr Scalar kPi = Scalar(3.14159265358979323846);

template <typename Scalar>
Scalar deg2rad(Scalar deg) {
  return deg * (kPi<Scalar> / Scalar(180));
}

template <typename Scalar>
Scalar wrap_pi(Scalar a) {
  while (a > kPi<Scalar>) a -= Scalar(2) * kPi<Scalar>;
  while (a < -kPi<Scalar>) a += Scalar(2) * kPi<Scalar>;
  return a;
}

// Gain of a first-order low-pass filter with time constant tau over a step dt, exact for any step
// (the zero-order-hold discretisation of dx/dt = (u - x) / tau), (A2).
template <typename Scalar>
Scalar lp_gain(Scalar dt, Scalar tau) {
  if (!(tau > Scalar(0))) return Scalar(1);
  return Scalar(1) - std::exp(-dt / tau);
}

template <typename Scalar>
bool finite3(const Vector3<Scalar>& v) {
  return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

}  // namespace

template <typename Scalar>
void OrientationFilter<Scalar>::reset() {
  q_gyr_ = Quat::Identity();
  q_inc_ = Quat::Identity();
  delta_ = 0;
  acc_lp1_ = acc_lp2_ = Vec3::Zero();
  acc_init_ = false;
  bias_ = Vec3::Zero();
  r_lp1_ = r_lp2_ = Mat3::Identity();
  r_mag_lp_ = Vec3::UnitZ();
  const Scalar s0 = deg2rad(s_.bias_sigma0_deg_s);
  p_ = Mat3::Identity() * (s0 * s0);
  rest_gyr_lp_ = rest_acc_lp_ = Vec3::Zero();
  rest_init_ = false;
  rest_time_ = 0;
  heading_init_ = false;
  mag_disturbed_ = true;
  mag_norm_lp_ = mag_dip_lp_ = 0;
  mag_lp_init_ = false;
  ref_norm_ =
      s_.field_strength > Scalar(0) ? s_.field_strength : std::numeric_limits<Scalar>::quiet_NaN();
  ref_dip_deg_ = s_.dip_deg;
  ref_learn_time_ = 0;
  undisturbed_time_ = disturbed_time_ = recovery_left_ = 0;
  mag_time_ = 0;
  mag_updates_ = 0;
  cand_norm_ = cand_dip_deg_ = cand_time_ = cand_turn_rad_ = 0;
  hist_delta_.fill(Scalar(0));
  hist_time_.fill(Scalar(0));
  hist_next_ = hist_count_ = 0;
  hist_last_time_ = 0;
  last_gyro_norm_ = 0;
}

template <typename Scalar>
typename OrientationFilter<Scalar>::Quat OrientationFilter<Scalar>::orientation() const {
  const Quat yaw(Eigen::AngleAxis<Scalar>(delta_, Vec3::UnitZ()));
  return (yaw * q_inc_ * q_gyr_).normalized();
}

// One scalar Kalman measurement of the bias (A9): y = h . b_true + noise of variance r.
template <typename Scalar>
void OrientationFilter<Scalar>::bias_measurement(const Vec3& h, Scalar y, Scalar r) {
  const Vec3 ph = p_ * h;
  const Scalar s = h.dot(ph) + r;
  if (!(s > Scalar(0))) return;
  const Vec3 k = ph / s;
  bias_ += k * (y - h.dot(bias_));
  p_ -= k * ph.transpose();
  p_ = Scalar(0.5) * (p_ + p_.transpose()).eval();
  const Scalar max = deg2rad(s_.bias_max_deg_s);
  for (int i = 0; i < 3; ++i) bias_[i] = std::clamp(bias_[i], -max, max);
}

template <typename Scalar>
void OrientationFilter<Scalar>::update_gyro(const Vec3& w, Scalar dt) {
  if (!finite3(w) || !(dt > Scalar(0)) || !std::isfinite(dt)) return;
  // Bias random walk (A8).
  const Scalar rw = deg2rad(s_.bias_random_walk_deg_s);
  p_ += Mat3::Identity() * (rw * rw * dt);

  // Rest detection (A10): the raw rate near its 0.5 s low-pass and that low-pass near the bias.
  const Scalar k_rest = lp_gain(dt, Scalar(0.5));
  if (!rest_init_) {
    rest_gyr_lp_ = w;
    rest_init_ = true;
  } else {
    rest_gyr_lp_ += k_rest * (w - rest_gyr_lp_);
  }
  const Scalar th = deg2rad(s_.rest_gyro_deg_s);
  if ((w - rest_gyr_lp_).norm() > th || (rest_gyr_lp_ - bias_).norm() > th)
    rest_time_ = 0;
  else
    rest_time_ += dt;
  if (at_rest()) {
    const Scalar n = deg2rad(s_.bias_rest_noise_deg_s);
    for (int i = 0; i < 3; ++i) bias_measurement(Vec3::Unit(i), rest_gyr_lp_[i], n * n / dt);
  }

  // Strapdown integration (A1): the rate held over dt, one exact rotation.
  const Vec3 wc = w - bias_;
  last_gyro_norm_ = wc.norm();
  const Scalar angle = last_gyro_norm_ * dt;
  if (angle > Scalar(0)) {
    const Quat dq(Eigen::AngleAxis<Scalar>(angle, wc / last_gyro_norm_));
    q_gyr_ = (q_gyr_ * dq).normalized();
  }
}

template <typename Scalar>
void OrientationFilter<Scalar>::update_accel(const Vec3& f, Scalar dt) {
  if (!finite3(f) || !(f.norm() > Scalar(0))) return;
  if (!(dt > Scalar(0)) || !std::isfinite(dt)) dt = 0;
  // Rest: the specific force near its own 0.5 s low-pass.
  if (!rest_init_ || dt == Scalar(0)) {
    rest_acc_lp_ = f;
  } else {
    rest_acc_lp_ += lp_gain(dt, Scalar(0.5)) * (f - rest_acc_lp_);
    if ((f - rest_acc_lp_).norm() > s_.rest_accel_fraction * rest_acc_lp_.norm()) rest_time_ = 0;
  }

  // Low-pass in the gyroscope's almost inertial frame (A3): accelerations average out there.
  const Vec3 a_i = q_gyr_ * f;
  const bool first = !acc_init_;
  const Mat3 r_now = (q_inc_ * q_gyr_).toRotationMatrix();
  if (first) {
    acc_lp1_ = acc_lp2_ = a_i;
    r_lp1_ = r_lp2_ = r_now;
    acc_init_ = true;
  } else {
    const Scalar k = lp_gain(dt, s_.tau_accel_s);
    acc_lp1_ += k * (a_i - acc_lp1_);
    acc_lp2_ += k * (acc_lp1_ - acc_lp2_);
    r_lp1_ += k * (r_now - r_lp1_);
    r_lp2_ += k * (r_lp1_ - r_lp2_);
  }
  Vec3 a_e = q_inc_ * acc_lp2_;
  const Scalar n = a_e.norm();
  if (!(n > Scalar(0))) return;
  a_e /= n;
  // The smallest rotation taking a_e to the world's up (A4): q = [1 + a_z, a_y, -a_x, 0] / norm.
  Quat qc(Scalar(1) + a_e.z(), a_e.y(), -a_e.x(), Scalar(0));
  if (qc.norm() < Scalar(1e-6)) qc = Quat(Scalar(0), Scalar(1), Scalar(0), Scalar(0));
  qc.normalize();
  q_inc_ = (qc * q_inc_).normalized();
  if (first || dt == Scalar(0)) return;

  // Bias in motion (A9): the correction's rate is minus the drift R (b - b_hat) about x and y.
  const Scalar vn = qc.vec().norm();
  Vec3 c = Vec3::Zero();
  if (vn > Scalar(0)) c = (qc.vec() / vn) * (Scalar(2) * std::atan2(vn, qc.w()));
  const Scalar nm = deg2rad(s_.bias_motion_noise_deg_s);
  for (int i = 0; i < 2; ++i) {
    const Vec3 h = r_lp2_.row(i).transpose();
    bias_measurement(h, -c[i] / dt + h.dot(bias_), nm * nm / dt);
  }
}

template <typename Scalar>
bool OrientationFilter<Scalar>::field_consistent(Scalar norm, Scalar dip_deg) const {
  if (std::isfinite(ref_norm_) && std::fabs(norm - ref_norm_) > s_.mag_norm_tolerance * ref_norm_)
    return false;
  if (std::isfinite(ref_dip_deg_) && std::fabs(dip_deg - ref_dip_deg_) > s_.mag_dip_tolerance_deg)
    return false;
  return true;
}

// The reference norm (without F) and dip (without a given dip), (A6): the mean of the first
// tau_mag_reference_s of usable samples, then a slow low-pass of the undisturbed ones.
template <typename Scalar>
void OrientationFilter<Scalar>::learn_reference(Scalar norm, Scalar dip_deg, Scalar dt) {
  ref_learn_time_ += dt;
  const Scalar k = std::max(lp_gain(dt, s_.tau_mag_reference_s),
                            ref_learn_time_ > Scalar(0) ? dt / ref_learn_time_ : Scalar(1));
  if (!(s_.field_strength > Scalar(0)))
    ref_norm_ = std::isfinite(ref_norm_) ? ref_norm_ + k * (norm - ref_norm_) : norm;
  if (!std::isfinite(s_.dip_deg))
    ref_dip_deg_ =
        std::isfinite(ref_dip_deg_) ? ref_dip_deg_ + k * (dip_deg - ref_dip_deg_) : dip_deg;
}

// A disturbed field that stays self-consistent while the sensor turns is a new field (A7).
template <typename Scalar>
void OrientationFilter<Scalar>::track_new_reference(Scalar norm, Scalar dip_deg, Scalar dt,
                                                    bool ok) {
  if (ok || !(s_.mag_new_reference_s > Scalar(0))) {
    cand_time_ = 0;
    return;
  }
  const bool consistent = cand_time_ > Scalar(0) &&
                          std::fabs(norm - cand_norm_) <= s_.mag_norm_tolerance * cand_norm_ &&
                          std::fabs(dip_deg - cand_dip_deg_) <= s_.mag_dip_tolerance_deg;
  if (!consistent) {
    cand_norm_ = norm;
    cand_dip_deg_ = dip_deg;
    cand_time_ = dt > Scalar(0) ? dt : Scalar(1e-6);
    cand_turn_rad_ = 0;
    return;
  }
  const Scalar k = lp_gain(dt, s_.mag_new_reference_s / Scalar(4));
  cand_norm_ += k * (norm - cand_norm_);
  cand_dip_deg_ += k * (dip_deg - cand_dip_deg_);
  cand_time_ += dt;
  cand_turn_rad_ += last_gyro_norm_ * dt;
  if (cand_time_ >= s_.mag_new_reference_s && cand_turn_rad_ >= kPi<Scalar> / Scalar(2)) {
    ref_norm_ = cand_norm_;
    ref_dip_deg_ = cand_dip_deg_;
    cand_time_ = 0;
  }
}

template <typename Scalar>
void OrientationFilter<Scalar>::push_history(Scalar dt) {
  mag_time_ += dt;
  const Scalar period = s_.mag_rollback_s / Scalar(kHistory / 2);
  if (hist_count_ > 0 && mag_time_ - hist_last_time_ < period) return;
  hist_delta_[hist_next_] = delta_;
  hist_time_[hist_next_] = mag_time_;
  hist_next_ = (hist_next_ + 1) % kHistory;
  hist_count_ = std::min(hist_count_ + 1, kHistory);
  hist_last_time_ = mag_time_;
}

// The heading offset towards the magnetometer's (A5), and the bias about the vertical (A9).
template <typename Scalar>
void OrientationFilter<Scalar>::correct_heading(const Vec3& m_e, Scalar dt) {
  const Scalar measured = kPi<Scalar> / Scalar(2) - std::atan2(m_e.y(), m_e.x());
  if (!heading_init_) {
    delta_ = wrap_pi(measured);
    heading_init_ = true;
    mag_updates_ = 1;
    return;
  }
  ++mag_updates_;
  const Scalar e = wrap_pi(measured - delta_);
  const bool recovering = recovery_left_ > Scalar(0);
  const Scalar tau = recovering ? s_.tau_mag_s / s_.mag_recovery_factor : s_.tau_mag_s;
  const Scalar k_tau = lp_gain(dt, tau);
  const Scalar k_start = Scalar(1) / static_cast<Scalar>(mag_updates_);
  const Scalar k = std::max(k_tau, k_start);
  const Vec3 r_z = orientation_6d().toRotationMatrix().row(2).transpose();
  if (mag_updates_ == 2) r_mag_lp_ = r_z;
  r_mag_lp_ += k * (r_z - r_mag_lp_);
  delta_ = wrap_pi(delta_ + k * e);
  if (recovering) recovery_left_ -= dt;
  if (k_start >= k_tau || recovering || !(dt > Scalar(0))) return;
  const Vec3 h = r_mag_lp_;
  const Scalar nm = deg2rad(s_.bias_motion_noise_deg_s);
  bias_measurement(h, -(k * e) / dt + h.dot(bias_), nm * nm / dt);
}

template <typename Scalar>
void OrientationFilter<Scalar>::update_mag(const Vec3& m, Scalar dt) {
  if (!acc_init_ || !finite3(m)) return;
  if (!(dt > Scalar(0)) || !std::isfinite(dt)) dt = 0;
  const Scalar norm = m.norm();
  if (!(norm > Scalar(0))) return;
  const Vec3 m_e = (q_inc_ * q_gyr_) * m;
  const Scalar dip =
      std::asin(std::clamp(-m_e.z() / norm, Scalar(-1), Scalar(1))) * (Scalar(180) / kPi<Scalar>);
  push_history(dt);
  // The tested norm and dip, lightly low-passed against noise (A6).
  if (!mag_lp_init_ || dt == Scalar(0)) {
    mag_norm_lp_ = norm;
    mag_dip_lp_ = dip;
    mag_lp_init_ = true;
  } else {
    const Scalar k = lp_gain(dt, s_.tau_mag_test_s);
    mag_norm_lp_ += k * (norm - mag_norm_lp_);
    mag_dip_lp_ += k * (dip - mag_dip_lp_);
  }
  const bool horizontal = m_e.template head<2>().norm() > Scalar(0.05) * norm;
  const bool ok = horizontal && field_consistent(mag_norm_lp_, mag_dip_lp_);
  track_new_reference(mag_norm_lp_, mag_dip_lp_, dt, ok);
  undisturbed_time_ = ok ? undisturbed_time_ + dt : Scalar(0);

  if (!ok && !mag_disturbed_) {
    // Onset: undo the corrections of the last mag_rollback_s, made by a field already drifting.
    std::size_t best = kHistory;
    for (std::size_t i = 0; i < hist_count_; ++i)
      if (mag_time_ - hist_time_[i] >= s_.mag_rollback_s &&
          (best == kHistory || hist_time_[i] > hist_time_[best]))
        best = i;
    if (best != kHistory) delta_ = hist_delta_[best];
    disturbed_time_ = 0;
  }
  const bool usable = ok && (undisturbed_time_ >= s_.mag_undisturbed_min_s || !heading_init_);
  if (!usable) {
    mag_disturbed_ = true;
    disturbed_time_ += dt;
    return;
  }
  if (mag_disturbed_ && heading_init_ && disturbed_time_ >= s_.mag_recovery_min_s)
    recovery_left_ = std::min(disturbed_time_, s_.mag_recovery_max_s);
  mag_disturbed_ = false;
  disturbed_time_ = 0;
  learn_reference(mag_norm_lp_, mag_dip_lp_, dt);
  correct_heading(m_e, dt);
}

template class OrientationFilter<float>;
template class OrientationFilter<double>;

}  // namespace magcal::core
