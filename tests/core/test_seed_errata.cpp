// Numerical checks of the seed document's errata (docs/model.md, "Seed errata").
//
// Each test puts the formula as printed in the seed next to the corrected one, on small synthetic
// data with a known answer, and asserts that the printed one gives the wrong number and the
// corrected one the right number. The printed variants are written out here, in the test, on
// purpose: the library only implements the corrected ones.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "../support/synthetic.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace magcal::test {
namespace {

using Rls = core::EllipsoidRls<double>;
using Vector6d = Rls::Vector6;
using Matrix6d = Rls::Matrix6;
using Vector4d = Eigen::Vector4d;

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

// Records a measured number with the test result (shown in --gtest_output=xml / json and quoted
// in docs/model.md).
void record(const char* key, double value) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", value);
  ::testing::Test::RecordProperty(key, buf);
}

// ---------------------------------------------------------------------------------------------
// Sphere helpers (seed 3.2.3): theta = [c, R], r_i = |x_i - c| - R.

double sphere_cost(const std::vector<Eigen::Vector3d>& s, const Vector4d& theta) {
  double cost = 0;
  for (const auto& x : s) {
    const double r = (x - theta.head<3>()).norm() - theta(3);
    cost += r * r;
  }
  return 0.5 * cost;
}

// Gauss-Newton normal equations at theta: H = J^T J, g = J^T r, Jacobian row [-u^T, -1].
void sphere_normal_equations(const std::vector<Eigen::Vector3d>& s, const Vector4d& theta,
                             Eigen::Matrix4d* h, Vector4d* g) {
  h->setZero();
  g->setZero();
  for (const auto& x : s) {
    const Eigen::Vector3d d = x - theta.head<3>();
    const double dist = d.norm();
    Vector4d j;
    j << -d / dist, -1.0;
    *h += j * j.transpose();
    *g += j * (dist - theta(3));
  }
}

// The corrected step: delta = -H^-1 g.
Vector4d gauss_newton_step(const std::vector<Eigen::Vector3d>& s, const Vector4d& theta) {
  Eigen::Matrix4d h;
  Vector4d g;
  sphere_normal_equations(s, theta, &h, &g);
  return -h.ldlt().solve(g);
}

std::vector<Eigen::Vector3d> sphere_samples(const Eigen::Vector3d& centre, double radius, int n,
                                            double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  std::vector<Eigen::Vector3d> s;
  s.reserve(n);
  for (int i = 0; i < n; ++i)
    s.push_back(centre + radius * random_direction(rng) +
                noise * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  return s;
}

// ---------------------------------------------------------------------------------------------
// 3.2.2: planar calibration. Printed centre (max - min) / 2; correct (max + min) / 2.
TEST(SeedErrata, PlanarCentreIsMidpointOfExtremesNotHalfRange) {
  const Eigen::Vector3d centre(30.0, -20.0, 10.0);
  const double radius = 50.0;
  // Rotation in the XY plane, then in the XZ plane (the seed's procedure), one sample a degree.
  core::MinMaxCalibrator<double> mm;
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = Eigen::Vector3d::Constant(-1e300);
  for (int deg = 0; deg < 360; ++deg) {
    const double t = deg * kDeg;
    for (const Eigen::Vector3d x :
         {Eigen::Vector3d(centre + radius * Eigen::Vector3d(std::cos(t), std::sin(t), 0.0)),
          Eigen::Vector3d(centre + radius * Eigen::Vector3d(std::cos(t), 0.0, std::sin(t)))}) {
      lo = lo.cwiseMin(x);
      hi = hi.cwiseMax(x);
      mm.update(x);
    }
  }
  const Eigen::Vector3d printed = (hi - lo) / 2;
  const Eigen::Vector3d corrected = (hi + lo) / 2;
  // The printed formula returns the radius on every axis, whatever the centre is.
  EXPECT_NEAR(printed.x(), radius, 1e-9);
  EXPECT_NEAR(printed.y(), radius, 1e-9);
  EXPECT_NEAR(printed.z(), radius, 1e-9);
  record("printed_centre_error", (printed - centre).norm());
  record("corrected_centre_error", (corrected - centre).norm());
  EXPECT_GT((printed - centre).norm(), 50.0);  // |(50,50,50) - (30,-20,10)| = 83.1
  EXPECT_LT((corrected - centre).norm(), 1e-9);
  // The library's min-max method is the corrected one.
  const auto r = mm.result();
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT((r.calibration.hard_iron - centre).norm(), 1e-9);
  EXPECT_NEAR(r.calibration.field_strength, radius, 1e-9);
}

// ---------------------------------------------------------------------------------------------
// 3.2.3: the printed step offset + f'/f'' (= +H^-1 g) raises the cost; -H^-1 g lowers it.
TEST(SeedErrata, SphereStepSignPrintedPlusRaisesCostMinusLowersIt) {
  const Eigen::Vector3d centre(30.0, -20.0, 10.0);
  const double radius = 50.0;
  const auto s = sphere_samples(centre, radius, 200, 0.0, 7);
  Vector4d start;
  start << centre + Eigen::Vector3d(6.0, -4.0, 5.0), radius - 3.0;
  const double cost0 = sphere_cost(s, start);
  const Vector4d delta = gauss_newton_step(s, start);         // -H^-1 g
  const double cost_printed = sphere_cost(s, start - delta);  // offset + H^-1 g
  const double cost_corrected = sphere_cost(s, start + delta);
  record("cost_start", cost0);
  record("cost_after_printed_step", cost_printed);
  record("cost_after_corrected_step", cost_corrected);
  EXPECT_GT(cost_printed, 1.5 * cost0) << "cost0 " << cost0 << " printed " << cost_printed;
  EXPECT_LT(cost_corrected, 0.2 * cost0) << "cost0 " << cost0 << " corrected " << cost_corrected;
  // Iterated, the printed sign walks away from the centre; the corrected one converges.
  Vector4d wrong = start, right = start;
  for (int it = 0; it < 5; ++it) {
    wrong -= gauss_newton_step(s, wrong);
    right += gauss_newton_step(s, right);
  }
  record("centre_error_start", (start.head<3>() - centre).norm());
  record("centre_error_after_5_printed", (wrong.head<3>() - centre).norm());
  record("centre_error_after_5_corrected", (right.head<3>() - centre).norm());
  EXPECT_GT((wrong.head<3>() - centre).norm(), (start.head<3>() - centre).norm());
  EXPECT_LT((right.head<3>() - centre).norm(), 1e-9);
  EXPECT_NEAR(right(3), radius, 1e-9);
}

// 3.2.3: the seed's f = [(x-A)^2 + (y-B)^2 + (z-C)^2 - R^2]^2 for ONE sample does not determine
// the centre: every c on the sphere of radius R about the sample is a minimum (f = 0), and the
// Hessian over c there, 8 d d^T + 4 e I with e = 0, has rank 1. The sum over samples has full rank.
TEST(SeedErrata, SingleSampleCostDoesNotDetermineCentre) {
  const Eigen::Vector3d centre(30.0, -20.0, 10.0);
  const double radius = 50.0;
  const auto s = sphere_samples(centre, radius, 50, 0.0, 8);
  auto f = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& c) {
    const double e = (x - c).squaredNorm() - radius * radius;
    return e * e;
  };
  auto hessian = [&](const Eigen::Vector3d& x, const Eigen::Vector3d& c) {
    const Eigen::Vector3d d = x - c;
    const double e = d.squaredNorm() - radius * radius;
    return Eigen::Matrix3d(8.0 * d * d.transpose() + 4.0 * e * Eigen::Matrix3d::Identity());
  };
  const Eigen::Vector3d x = s[0];
  // Two centres far apart, both exact minimisers of the single-sample cost.
  const Eigen::Vector3d other = x - radius * (x - centre + Eigen::Vector3d(40, 0, 0)).normalized();
  EXPECT_NEAR(f(x, centre), 0.0, 1e-6);
  EXPECT_NEAR(f(x, other), 0.0, 1e-6);
  EXPECT_GT((other - centre).norm(), 10.0);
  // Rank 1 at the minimum: eigenvalues 0, 0, 8 R^2.
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> single(hessian(x, centre));
  record("single_eig0", single.eigenvalues()(0));
  record("single_eig1", single.eigenvalues()(1));
  record("single_eig2", single.eigenvalues()(2));
  EXPECT_NEAR(single.eigenvalues()(0), 0.0, 1e-6 * radius * radius);
  EXPECT_NEAR(single.eigenvalues()(1), 0.0, 1e-6 * radius * radius);
  EXPECT_NEAR(single.eigenvalues()(2), 8.0 * radius * radius, 1e-6 * radius * radius);
  // The sum over all samples: positive definite, a unique centre.
  Eigen::Matrix3d sum = Eigen::Matrix3d::Zero();
  for (const auto& xi : s) sum += hessian(xi, centre);
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> total(sum);
  record("sum_eig_min", total.eigenvalues()(0));
  record("sum_eig_max", total.eigenvalues()(2));
  EXPECT_GT(total.eigenvalues()(0), 0.1 * total.eigenvalues()(2));
}

// ---------------------------------------------------------------------------------------------
// 3.2.4 / 3.3.3: "while update < threshold" never enters the loop when the first update is large.
TEST(SeedErrata, LoopWhileUpdateBelowThresholdStopsAtOnce) {
  const Eigen::Vector3d centre(30.0, -20.0, 10.0);
  const double radius = 50.0;
  const auto s = sphere_samples(centre, radius, 300, 0.5, 9);
  const double threshold = 1e-10;
  Vector4d start;
  start << centre + Eigen::Vector3d(6.0, -4.0, 5.0), radius - 3.0;

  struct Run {
    Vector4d theta;
    int iterations;
  };
  auto iterate = [&](bool printed) {
    Run run{start, 0};
    Vector4d update = gauss_newton_step(s, run.theta);
    while (printed ? update.norm() < threshold : update.norm() > threshold) {
      run.theta += update;
      ++run.iterations;
      if (run.iterations >= 100) break;
      update = gauss_newton_step(s, run.theta);
    }
    return run;
  };
  const Run printed = iterate(true);
  const Run corrected = iterate(false);
  record("printed_iterations", printed.iterations);
  record("corrected_iterations", corrected.iterations);
  record("printed_centre_error", (printed.theta.head<3>() - centre).norm());
  record("corrected_centre_error", (corrected.theta.head<3>() - centre).norm());
  EXPECT_EQ(printed.iterations, 0);
  EXPECT_EQ(printed.theta, start);  // nothing was fitted
  EXPECT_GE(corrected.iterations, 3);
  EXPECT_LT(corrected.iterations, 100);
  EXPECT_LT((corrected.theta.head<3>() - centre).norm(), 0.2);  // noise 0.5 per axis, N = 300

  // The library iterates (norm of the update against the tolerance) and lands on the same minimum.
  const auto fit = core::fit_sphere_newton<double>(s);
  ASSERT_EQ(fit.status, core::FitStatus::kConverged);
  record("library_iterations", fit.iterations);
  EXPECT_GE(fit.iterations, 1);
  EXPECT_LT((fit.calibration.hard_iron - corrected.theta.head<3>()).norm(), 1e-8);
  EXPECT_NEAR(fit.calibration.field_strength, corrected.theta(3), 1e-8);
  EXPECT_LE(fit.final_cost, fit.initial_cost);
}

// ---------------------------------------------------------------------------------------------
// eq. 10/12: RLS gain. Printed K(k) = P(k-1) a(k-1) / (1 + a(k)^T P(k-1) a(k)) with the previous
// regressor; correct K(k) = P(k-1) a(k) / (1 + a(k)^T P(k-1) a(k)).

struct EllipsoidData {
  std::vector<Eigen::Vector3d> raw;
  core::Calibration<double> truth;
};

EllipsoidData axis_aligned_data(int n) {
  std::mt19937_64 rng(21);
  EllipsoidData d;
  d.truth = random_truth(rng, ModelKind::kDiagonal, 1075.0, 1.5, 1.6);
  d.raw = make_samples(d.truth, n, 0.0, rng);
  return d;
}

// Batch least squares of a(k)^T c = b(k) with the RLS prior (c - c0)^T P0^-1 (c - c0).
Vector6d batch_with_prior(const std::vector<Vector6d>& a, const std::vector<double>& b, double p0) {
  Vector6d c0;
  c0 << 0, 1, 0, 1, 0, -1;
  Matrix6d h = Matrix6d::Identity() / p0;
  Vector6d g = c0 / p0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    h += a[k] * a[k].transpose();
    g += a[k] * b[k];
  }
  return h.ldlt().solve(g);
}

TEST(SeedErrata, RlsGainWithPreviousRegressorDoesNotConverge) {
  const EllipsoidData d = axis_aligned_data(1000);
  Rls rls;  // seed settings: P(0) = 1000 I, c(0) = [0 1 0 1 0 -1], lambda = 1
  for (const auto& x : d.raw) rls.update(x);
  std::vector<Vector6d> a(d.raw.size());
  std::vector<double> b(d.raw.size());
  for (std::size_t k = 0; k < d.raw.size(); ++k)
    Rls::regressor(((d.raw[k] - rls.center()) / rls.scale()).eval(), &a[k], &b[k]);
  const Vector6d batch = batch_with_prior(a, b, 1000.0);

  // The printed filter: gain from the previous regressor (the first sample has none: use its own),
  // covariance by the printed eq. 11, P - K K^T (1 + a^T P a).
  Vector6d c;
  c << 0, 1, 0, 1, 0, -1;
  Matrix6d p = 1000.0 * Matrix6d::Identity();
  for (std::size_t k = 0; k < a.size(); ++k) {
    const Vector6d& a_prev = k == 0 ? a[0] : a[k - 1];
    const double denom = 1.0 + a[k].dot(p * a[k]);
    const Vector6d gain = p * a_prev / denom;
    c += gain * (b[k] - a[k].dot(c));
    p -= gain * gain.transpose() * denom;
  }
  const double err_printed = rel_err(c, batch);
  const double err_corrected = rel_err(rls.coefficients(), batch);
  record("printed_rel_error_vs_batch", err_printed);
  record("corrected_rel_error_vs_batch", err_corrected);
  EXPECT_GT(err_printed, 1e-2) << "printed gain: |c - c_batch| / |c_batch| = " << err_printed;
  EXPECT_LT(err_corrected, 1e-9) << "corrected gain: " << err_corrected;
  // And the corrected filter is accurate: centre within 1e-3 of the field (the P(0) prior's bias).
  const auto r = rls.result();
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  record("corrected_hard_iron_error_rel_field", hard_iron_err(r.calibration, d.truth));
  EXPECT_LT(hard_iron_err(r.calibration, d.truth), 1e-3);
}

// eq. 11: for lambda = 1, P - K K^T (1 + a^T P a) = P - K a^T P (K = P a / (1 + a^T P a)).
TEST(SeedErrata, CovarianceUpdateFormsAgreeForUnitForgetting) {
  std::mt19937_64 rng(31);
  std::normal_distribution<double> nd;
  double worst = 0;
  for (int trial = 0; trial < 20; ++trial) {
    Matrix6d m;
    for (int i = 0; i < 36; ++i) m(i) = nd(rng);
    const Matrix6d p = m * m.transpose() + 0.1 * Matrix6d::Identity();
    Vector6d a;
    for (int i = 0; i < 6; ++i) a(i) = nd(rng);
    const double denom = 1.0 + a.dot(p * a);
    const Vector6d k = p * a / denom;
    const Matrix6d seed_form = p - k * k.transpose() * denom;
    const Matrix6d standard = p - k * a.transpose() * p;
    const double diff = (seed_form - standard).cwiseAbs().maxCoeff() / p.cwiseAbs().maxCoeff();
    worst = std::max(worst, diff);
    EXPECT_LT(diff, 1e-12);
  }
  record("worst_rel_difference_random", worst);
  // And along a real run of the library's filter (which uses P - K a^T P, symmetrised).
  const EllipsoidData d = axis_aligned_data(200);
  Rls rls;
  for (const auto& x : d.raw) rls.update(x);  // the normalisation is fixed after 16 samples
  Matrix6d p = 1000.0 * Matrix6d::Identity();
  for (const auto& x : d.raw) {
    Vector6d a;
    double b;
    Rls::regressor(((x - rls.center()) / rls.scale()).eval(), &a, &b);
    const double denom = 1.0 + a.dot(p * a);
    const Vector6d k = p * a / denom;
    p -= k * k.transpose() * denom;
  }
  record("max_abs_difference_library_run", (p - rls.covariance()).cwiseAbs().maxCoeff());
  EXPECT_LT((p - rls.covariance()).cwiseAbs().maxCoeff(), 1e-12 * 1000.0);
}

// ---------------------------------------------------------------------------------------------
// 3.3.2 recovery (not printed in the seed): A = c1, B = c3/c2, C = c5/c4,
// G = c1^2 + c3^2/c2 + c5^2/c4 - c6, semi-axes sqrt(G), sqrt(G/c2), sqrt(G/c4).
TEST(SeedErrata, RecoveryOfCentreAndSemiAxes) {
  const Eigen::Vector3d centre(0.3, -0.2, 0.1);
  const Eigen::Vector3d axes(1.2, 0.8, 1.05);
  std::mt19937_64 rng(41);
  std::vector<Vector6d> a;
  std::vector<double> b;
  Rls::Settings settings;  // work in the units of the data: no normalisation, weak prior
  settings.center.setZero();
  settings.scale = 1.0;
  settings.initial_covariance = 1e12;
  Rls rls(settings);
  Matrix6d h = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  for (int i = 0; i < 400; ++i) {
    const Eigen::Vector3d x = centre + axes.cwiseProduct(random_direction(rng));
    Vector6d ai;
    double bi;
    Rls::regressor(x, &ai, &bi);
    h += ai * ai.transpose();
    g += ai * bi;
    rls.update(x);
  }
  const Vector6d c = h.ldlt().solve(g);  // plain least squares: exact on noise-free samples
  const double gg = c(0) * c(0) + c(2) * c(2) / c(1) + c(4) * c(4) / c(3) - c(5);
  ASSERT_GT(c(1), 0.0);
  ASSERT_GT(c(3), 0.0);
  ASSERT_GT(gg, 0.0);
  const Eigen::Vector3d centre_rec(c(0), c(2) / c(1), c(4) / c(3));
  const Eigen::Vector3d axes_rec(std::sqrt(gg), std::sqrt(gg / c(1)), std::sqrt(gg / c(3)));
  record("centre_error", (centre_rec - centre).norm());
  record("semi_axes_error", (axes_rec - axes).norm());
  record("uncorrected_centre_error", (Eigen::Vector3d(c(0), c(2), c(4)) - centre).norm());
  EXPECT_LT((centre_rec - centre).norm(), 1e-10);
  EXPECT_LT((axes_rec - axes).norm(), 1e-10);
  // Reading B and C straight off c3 and c5 (without dividing by c2, c4) is wrong when D != E, F.
  EXPECT_GT((Eigen::Vector3d(c(0), c(2), c(4)) - centre).norm(), 0.05);
  // The library applies the same recovery.
  const auto r = rls.result();
  ASSERT_EQ(r.status, core::FitStatus::kConverged);
  EXPECT_LT((r.calibration.hard_iron - centre).norm(), 1e-8);
  EXPECT_LT((r.semi_axes - axes).norm(), 1e-8);
}

// ---------------------------------------------------------------------------------------------
// eq. 1: heading = arctan(Hy / Hx) is wrong in two quadrants. NED body frame (x forward, y right,
// z down), heading psi clockwise from north: a level device reads (H cos psi, -H sin psi, Z), and
// heading = atan2(-Hy, Hx) wrapped to [0, 360).
TEST(SeedErrata, HeadingNeedsAtan2) {
  const double h = 20.0, z = 40.0;
  int printed_wrong = 0;
  for (const double psi : {30.0, 120.0, 210.0, 300.0}) {
    const Eigen::Vector3d m(h * std::cos(psi * kDeg), -h * std::sin(psi * kDeg), z);
    double corrected = std::atan2(-m.y(), m.x()) / kDeg;
    if (corrected < 0) corrected += 360.0;
    EXPECT_NEAR(corrected, psi, 1e-9) << "psi " << psi;
    // The printed formula, taken as the seed writes it (arctan of the ratio, in [0, 360)).
    double printed = std::atan(m.y() / m.x()) / kDeg;
    if (printed < 0) printed += 360.0;
    char key[32];
    std::snprintf(key, sizeof key, "printed_at_%g", psi);
    record(key, printed);
    const bool wrong = std::fabs(printed - psi) > 1.0;
    if (wrong) ++printed_wrong;
    if (psi == 120.0 || psi == 210.0) {
      EXPECT_TRUE(wrong) << "psi " << psi << " printed " << printed;
    }
    // Even with the NED sign put in, arctan(-Hy / Hx) loses the quadrant: right for psi in the
    // first and fourth quadrants (Hx > 0), off by 180 degrees in the second and third.
    double sign_fixed = std::atan(-m.y() / m.x()) / kDeg;
    if (sign_fixed < 0) sign_fixed += 360.0;
    if (m.x() > 0) {
      EXPECT_NEAR(sign_fixed, psi, 1e-9) << "psi " << psi;
    } else {
      EXPECT_NEAR(std::fabs(sign_fixed - psi), 180.0, 1e-9) << "psi " << psi;
    }
  }
  EXPECT_GE(printed_wrong, 2);
}

}  // namespace
}  // namespace magcal::test
