// The firmware-tier contract: streaming updates and batch fits over a caller's buffer never touch
// the heap. Compiled with EIGEN_RUNTIME_NO_MALLOC (core sources included), so any Eigen allocation
// while it is disallowed fails an assertion and aborts the test.
#include <gtest/gtest.h>

#include <array>
#include <cmath>

#include "magcal/core/calibrator.hpp"
#include "magcal/core/circle_fit.hpp"
#include "magcal/core/crb.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/geometry.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace {

using magcal::core::Vector3;

// Points on an ellipsoid without any library help (no allocation either).
template <typename Scalar>
std::array<Vector3<Scalar>, 256> ellipsoid_points() {
  std::array<Vector3<Scalar>, 256> pts;
  for (int i = 0; i < 256; ++i) {
    const double z = -1.0 + (2.0 * i + 1.0) / 256.0, t = 2.399963229728653 * i;
    const double r = std::sqrt(1.0 - z * z);
    pts[i] = Vector3<Scalar>(Scalar(300 + 40 * r * std::cos(t)),
                             Scalar(-100 + 55 * r * std::sin(t)), Scalar(50 + 48 * z));
  }
  return pts;
}

struct NoMalloc {
  NoMalloc() { Eigen::internal::set_is_malloc_allowed(false); }
  ~NoMalloc() { Eigen::internal::set_is_malloc_allowed(true); }
};

template <typename Scalar>
void run_all() {
  const auto pts = ellipsoid_points<Scalar>();
  const std::span<const Vector3<Scalar>> span(pts.data(), pts.size());
  NoMalloc guard;
  magcal::core::EllipsoidRls<Scalar> rls;
  magcal::core::MinMaxCalibrator<Scalar> mm;
  for (const auto& p : pts) {
    rls.update(p);
    mm.update(p);
  }
  EXPECT_TRUE(magcal::core::usable(rls.result().status));
  EXPECT_TRUE(magcal::core::usable(mm.result().status));
  // The orientation filter's three updates.
  magcal::core::OrientationFilter<Scalar> ahrs;
  for (int i = 0; i < 200; ++i) {
    ahrs.update_gyro(Vector3<Scalar>(Scalar(0.01), Scalar(-0.02), Scalar(0.03)), Scalar(0.01));
    ahrs.update_accel(Vector3<Scalar>(Scalar(0.1), Scalar(0.2), Scalar(9.8)), Scalar(0.01));
    ahrs.update_mag(Vector3<Scalar>(Scalar(0), Scalar(20), Scalar(-45)), Scalar(0.01));
  }
  EXPECT_TRUE(ahrs.heading_initialised());
  const auto sphere = magcal::core::fit_sphere_newton<Scalar>(span);
  EXPECT_TRUE(magcal::core::usable(sphere.status));
  const auto ell = magcal::core::fit_ellipsoid<Scalar>(span);
  EXPECT_TRUE(magcal::core::usable(ell.status));
  const auto ml = magcal::core::fit_ml<Scalar>(span);
  EXPECT_TRUE(magcal::core::usable(ml.status));
  const auto res = magcal::core::residual_stats<Scalar>(ml.calibration, span);
  EXPECT_LT(res.rms_percent, Scalar(0.1));
  // The quality checks are heap-free too: the robust fit (median sphere, trimmed refits, Cauchy
  // IRLS), its covariance, the geometry check and the circle fit.
  magcal::core::MlFitOptions<Scalar> robust;
  robust.loss = magcal::core::RobustLoss::kCauchy;
  const auto rml = magcal::core::fit_ml<Scalar>(span, robust);
  EXPECT_TRUE(magcal::core::usable(rml.status));
  EXPECT_TRUE(rml.uncertainty.valid);
  const auto g = magcal::core::sample_geometry<Scalar>(span);
  EXPECT_EQ(magcal::core::classify_geometry(g, 0.01), magcal::core::GeometryKind::kVolume);
  const auto circle = magcal::core::fit_circle<Scalar>(span);
  EXPECT_NE(circle.status, magcal::core::FitStatus::kNonFinite);
  // The model selection (three ML fits) and the Cramer-Rao bound with its heading propagation,
  // which share the ML parametrisation (src/core/ml_parametrization.hpp).
  const auto sel = magcal::core::fit_ml_auto<Scalar>(span);
  EXPECT_TRUE(sel.ok);
  EXPECT_TRUE(magcal::core::usable(sel.status));
  for (auto model : {magcal::core::ModelKind::kOffset, magcal::core::ModelKind::kDiagonal,
                     magcal::core::ModelKind::kFull}) {
    magcal::core::FisherAccumulator<Scalar> fisher(ml.calibration, model, Scalar(0.1));
    for (const auto& p : pts) fisher.update_raw(p);
    const auto bound = fisher.result();
    EXPECT_EQ(bound.status, magcal::core::FitStatus::kConverged);
    EXPECT_GT(magcal::core::heading_rms_bound_deg<Scalar>(bound, ml.calibration, Scalar(60), 36),
              Scalar(0));
  }
}

TEST(CoreNoMalloc, DoubleStreamingAndBatch) {
  run_all<double>();
}
TEST(CoreNoMalloc, FloatStreamingAndBatch) {
  run_all<float>();
}

// The on-device calibrator (float): construction, samples, every slice of its fits (the
// gather, Levenberg-Marquardt passes and solves of three models, the robust histogram, the
// comparison), acceptance and the state blob, all with the heap trapped.
TEST(CoreNoMalloc, OnDeviceCalibrator) {
  const auto pts = ellipsoid_points<float>();
  NoMalloc guard;
  magcal::core::Calibrator c;
  for (int round = 0; round < 4; ++round)
    for (const auto& p : pts) {
      c.add_sample(p);
      c.step();
    }
  for (int i = 0; i < 100000 && c.busy(); ++i) c.step();
  EXPECT_TRUE(c.has_calibration());
  EXPECT_GE(c.quality().fits, 2u);
  std::uint8_t blob[magcal::core::Calibrator::kStateBytes];
  ASSERT_EQ(c.save(blob, sizeof blob), sizeof blob);
  magcal::core::Calibrator d;
  EXPECT_EQ(d.restore(blob, sizeof blob), magcal::core::Calibrator::RestoreStatus::kOk);
}

TEST(CoreNoMallocDeathTest, TheTrapWorks) {
  // Proves the check above can fail: a dynamic-size Eigen matrix allocated while trapped aborts.
  EXPECT_DEATH(
      {
        NoMalloc guard;
        Eigen::MatrixXd m(50, 50);
        m.setZero();
      },
      "");
}

}  // namespace
