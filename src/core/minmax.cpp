#include "magcal/core/minmax.hpp"

#include <limits>

namespace magcal::core {

template <typename Scalar>
void MinMaxCalibrator<Scalar>::reset() {
  min_.setConstant(std::numeric_limits<Scalar>::infinity());
  max_.setConstant(-std::numeric_limits<Scalar>::infinity());
  count_ = 0;
  non_finite_ = false;
}

template <typename Scalar>
void MinMaxCalibrator<Scalar>::update(const Vector3<Scalar>& m_raw) {
  if (!m_raw.allFinite()) {
    non_finite_ = true;
    return;
  }
  min_ = min_.cwiseMin(m_raw);
  max_ = max_.cwiseMax(m_raw);
  ++count_;
}

template <typename Scalar>
typename MinMaxCalibrator<Scalar>::Result MinMaxCalibrator<Scalar>::result() const {
  Result r;
  r.samples = count_;
  if (non_finite_) {
    r.status = FitStatus::kNonFinite;
    return r;
  }
  if (count_ < 2) return r;
  const Vector3<Scalar> half_range = (max_ - min_) / Scalar(2);
  if (!(half_range.minCoeff() > Scalar(0))) {
    r.status = FitStatus::kDegenerate;
    return r;
  }
  r.calibration.hard_iron = (max_ + min_) / Scalar(2);
  r.calibration.soft_iron.setIdentity();
  r.calibration.field_strength = half_range.mean();
  r.calibration.model = ModelKind::kOffset;
  r.status = FitStatus::kConverged;
  return r;
}

template class MinMaxCalibrator<float>;
template class MinMaxCalibrator<double>;

}  // namespace magcal::core
