// magcal/core/minmax.hpp - hard-iron offset from the per-axis extremes (seed 3.2.2, corrected).
//
// The seed's planar calibration: the centre of each axis is (max + min) / 2 (the seed prints
// (max - min) / 2, which is the radius; see docs/model.md, errata). Model kind: kOffset with W = I
// and F = mean of the three half-ranges. Accurate only when the samples reach both extremes of
// every axis (full coverage); biased by noise and by soft iron. O(1) memory, streaming.
#pragma once

#include <cstddef>

#include "magcal/core/calibration.hpp"

namespace magcal::core {

template <typename Scalar>
class MinMaxCalibrator {
 public:
  struct Result {
    Calibration<Scalar> calibration;
    FitStatus status = FitStatus::kTooFewSamples;
    std::size_t samples = 0;
  };

  MinMaxCalibrator() { reset(); }

  void reset();
  /// Adds one raw sample (input units). Non-finite samples are counted and make result() fail.
  void update(const Vector3<Scalar>& m_raw);
  /// kTooFewSamples below 2 samples, kDegenerate when an axis has zero range, kNonFinite after a
  /// non-finite sample; otherwise kConverged.
  Result result() const;

 private:
  Vector3<Scalar> min_;
  Vector3<Scalar> max_;
  std::size_t count_ = 0;
  bool non_finite_ = false;
};

extern template class MinMaxCalibrator<float>;
extern template class MinMaxCalibrator<double>;

}  // namespace magcal::core
