// StopReason: which rule ended each iterative fit (types.hpp), and the one shape of the summaries
// (calibration + status) for the circle fit and the model selection.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <regex>
#include <set>
#include <string>
#include <vector>

#include "../support/synthetic.hpp"
#include "magcal/core/circle_fit.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/core/types.hpp"

namespace magcal::test {
namespace {

using core::FitStatus;
using core::StopReason;
using Samples = std::vector<Eigen::Vector3d>;

std::span<const Eigen::Vector3d> span(const Samples& s) {
  return std::span<const Eigen::Vector3d>(s);
}

// Every iterative fit's summary has the same shape: status, stop_reason, iterations.
template <typename Summary>
void expect_iteration_limit(const Summary& r, int iterations) {
  EXPECT_EQ(r.status, FitStatus::kMaxIterations);
  EXPECT_EQ(r.stop_reason, StopReason::kMaxIterations);
  EXPECT_EQ(r.iterations, iterations);
}

TEST(StopReason, NamesAreStableUniqueSnakeCase) {
  // The JSON names are an interface: this table is their definition.
  const std::vector<std::pair<StopReason, std::string>> expected = {
      {StopReason::kNotRun, "not_run"},
      {StopReason::kStepTolerance, "step_tolerance"},
      {StopReason::kCostTolerance, "cost_tolerance"},
      {StopReason::kPredictedDecrease, "predicted_decrease"},
      {StopReason::kStandardErrorTolerance, "standard_error_tolerance"},
      {StopReason::kZeroCost, "zero_cost"},
      {StopReason::kNoDescent, "no_descent"},
      {StopReason::kMaxIterations, "max_iterations"},
      {StopReason::kSingularSystem, "singular_system"},
  };
  ASSERT_EQ(static_cast<int>(expected.size()), core::kStopReasonCount);
  std::set<std::string> names;
  const std::regex snake("[a-z]+(_[a-z]+)*");
  for (int i = 0; i < core::kStopReasonCount; ++i) {
    const std::string name = core::to_string(static_cast<StopReason>(i));
    EXPECT_EQ(static_cast<int>(expected[i].first), i);
    EXPECT_EQ(name, expected[i].second);
    EXPECT_TRUE(std::regex_match(name, snake)) << name;
    EXPECT_NE(name, "unknown");
    names.insert(name);
  }
  EXPECT_EQ(static_cast<int>(names.size()), core::kStopReasonCount);  // unique
  // The default of every summary: nothing ran.
  EXPECT_EQ(core::SphereFitSummary<double>{}.stop_reason, StopReason::kNotRun);
  EXPECT_EQ(core::MlFitSummary<double>{}.stop_reason, StopReason::kNotRun);
  EXPECT_EQ(core::CircleFitSummary<double>{}.stop_reason, StopReason::kNotRun);
  EXPECT_EQ(core::ModelSelection<double>{}.stop_reason, StopReason::kNotRun);
}

// 1 % noise on a sphere of radius 1 (normalised units about 1): Gauss-Newton from the Kasa start
// shrinks the step by about the noise-to-radius ratio per iteration.
Samples noisy_sphere(int seed, int n = 400) {
  std::mt19937_64 rng(seed);
  const auto truth = random_truth(rng, ModelKind::kOffset, 50.0, 1.5, 1.0);
  return make_samples(truth, n, 0.5, rng);
}

TEST(StopReason, SphereFitStopsByItsStepTolerance) {
  const Samples s = noisy_sphere(1);
  // A step tolerance far above rounding: when the step falls below 1e-6 the cost still drops by
  // about N |delta|^2 >> the rounding of the cost, so the step is accepted, and the step rule (not
  // the failed-halving rule) ends the loop.
  core::SphereFitOptions<double> o;
  o.step_tolerance = 1e-6;
  const auto r = core::fit_sphere_newton<double>(span(s), o);
  ASSERT_EQ(r.status, FitStatus::kConverged);
  EXPECT_EQ(r.stop_reason, StopReason::kStepTolerance);
  EXPECT_GE(r.iterations, 2);  // the Kasa start is biased by the noise: at least one real step
  EXPECT_LT(r.iterations, o.max_iterations);
  // One iteration fewer than it needed: the rule had not been met, the limit ends the loop.
  o.max_iterations = r.iterations - 1;
  expect_iteration_limit(core::fit_sphere_newton<double>(span(s), o), r.iterations - 1);
  // Default options end converged by one of the two convergence rules.
  const auto d = core::fit_sphere_newton<double>(span(s));
  ASSERT_EQ(d.status, FitStatus::kConverged);
  EXPECT_TRUE(d.stop_reason == StopReason::kStepTolerance ||
              d.stop_reason == StopReason::kNoDescent)
      << core::to_string(d.stop_reason);
}

TEST(StopReason, SphereFitMaxIterationsAndRefusals) {
  const Samples s = noisy_sphere(2);
  core::SphereFitOptions<double> o;
  o.max_iterations = 1;
  expect_iteration_limit(core::fit_sphere_newton<double>(span(s), o), 1);
  // Refused before the loop (too few samples; a singular linear start for identical samples).
  EXPECT_EQ(core::fit_sphere_newton<double>(span(Samples(3, Eigen::Vector3d(1, 2, 3)))).stop_reason,
            StopReason::kNotRun);
  const auto same = core::fit_sphere_newton<double>(span(Samples(50, Eigen::Vector3d(1, 2, 3))));
  EXPECT_EQ(same.status, FitStatus::kDegenerate);
  EXPECT_EQ(same.stop_reason, StopReason::kNotRun);
}

// Full-model data with noise: the algebraic start is off the ML minimum by several standard
// errors, so the first iteration takes a real step.
Samples noisy_ellipsoid(int seed, int n, double noise) {
  std::mt19937_64 rng(seed);
  const auto truth = random_truth(rng, ModelKind::kFull, 50.0, 2.0, 1.5);
  return make_samples(truth, n, noise, rng, Coverage::kCapped45);
}

TEST(StopReason, MlFitStopsByTheStandardErrorRuleByDefault) {
  // With N = 2000, the standard-error rule stops when 2 d <= 0.02^2 sigma^2, i.e. the Newton
  // decrement d <= 2e-4 sigma^2 = 2e-4 (2 cost / dof) ~ 2e-7 cost; the predicted-decrease rule
  // only at d <= 1e-12 cost. The decrement falls through the five decades between them, so the
  // standard-error rule, tested second in the same pass, is the one met.
  const Samples s = noisy_ellipsoid(3, 2000, 0.5);
  const auto r = core::fit_ml<double>(span(s));
  ASSERT_EQ(r.status, FitStatus::kConverged);
  EXPECT_EQ(r.stop_reason, StopReason::kStandardErrorTolerance);
  EXPECT_GE(r.iterations, 1);
}

TEST(StopReason, MlFitOtherToleranceRules) {
  const Samples s = noisy_ellipsoid(4, 2000, 0.5);
  core::MlFitOptions<double> o;
  // Standard-error rule off, a loose cost tolerance: the decrement falls below 1e-6 of the cost
  // (from about the step's relative decrease, 1e-2 .. 1e-4 at the start, by orders of magnitude
  // per iteration) before any accepted step lowers the cost by less than that.
  o.standard_error_tolerance = 0;
  o.cost_tolerance = 1e-6;
  const auto pd = core::fit_ml<double>(span(s), o);
  ASSERT_EQ(pd.status, FitStatus::kConverged);
  EXPECT_EQ(pd.stop_reason, StopReason::kPredictedDecrease);
  // Both cost rules off (cost_tolerance = 0: the decrement is never <= 0 and no decrease < 0):
  // only the step rule can end the iteration. Rejected steps below rounding grow lambda by 10
  // each and shrink the step with it, so the step rule is met long before lambda reaches 1e16.
  o.cost_tolerance = 0;
  const auto st = core::fit_ml<double>(span(s), o);
  ASSERT_EQ(st.status, FitStatus::kConverged);
  EXPECT_EQ(st.stop_reason, StopReason::kStepTolerance);
  EXPECT_LT(st.iterations, o.max_iterations);
  // All three stop near the same minimum. The step-rule result is that minimum to rounding. The
  // others stop with the Gauss-Newton step still to take shorter than sqrt(2 d) / sigma standard
  // errors: sqrt(1e-6 dof) = 0.045 for the predicted-decrease rule at cost_tolerance 1e-6
  // (d <= 1e-6 cost, sigma^2 = 2 cost / dof), 0.02 for the standard-error rule; so is each
  // component of b, in units of its standard error.
  const auto def = core::fit_ml<double>(span(s));
  ASSERT_TRUE(st.uncertainty.valid);
  const Eigen::Vector3d se = st.uncertainty.hard_iron_sigma;
  const Eigen::Vector3d d_pd =
      (pd.calibration.hard_iron - st.calibration.hard_iron).cwiseQuotient(se);
  const Eigen::Vector3d d_def =
      (def.calibration.hard_iron - st.calibration.hard_iron).cwiseQuotient(se);
  EXPECT_LT(d_pd.cwiseAbs().maxCoeff(), 0.045 * 1.1) << d_pd.transpose();
  EXPECT_LT(d_def.cwiseAbs().maxCoeff(), 0.02 * 1.1) << d_def.transpose();
}

TEST(StopReason, MlFitMaxIterations) {
  const Samples s = noisy_ellipsoid(5, 2000, 0.5);
  core::MlFitOptions<double> o;
  o.max_iterations = 1;
  expect_iteration_limit(core::fit_ml<double>(span(s), o), 1);
  // Robust rounds: the reason is that of the round whose result is kept.
  o.loss = core::RobustLoss::kCauchy;
  const auto rr = core::fit_ml<double>(span(s), o);
  EXPECT_EQ(rr.status, FitStatus::kMaxIterations);
  EXPECT_EQ(rr.stop_reason, StopReason::kMaxIterations);
  EXPECT_GE(rr.iterations, 1);  // one per robust round (at most 6, ml_fit.cpp)
  EXPECT_LE(rr.iterations, 6);
}

TEST(StopReason, MlFitRefusedBeforeTheLoop) {
  const auto few = core::fit_ml<double>(span(Samples(5, Eigen::Vector3d(1, 2, 3))));
  EXPECT_EQ(few.status, FitStatus::kTooFewSamples);
  EXPECT_EQ(few.stop_reason, StopReason::kNotRun);
  EXPECT_EQ(few.iterations, 0);
}

Samples noisy_circle(int seed, int n, double noise) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> nd;
  Samples out;
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    out.emplace_back(Eigen::Vector3d(30 + 20 * std::cos(a), -10 + 20 * std::sin(a), 42) +
                     noise * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
  }
  return out;
}

TEST(StopReason, CircleFitStopsByItsStepToleranceAndFillsTheCalibration) {
  const Samples s = noisy_circle(6, 300, 0.2);
  core::CircleFitOptions<double> o;
  o.step_tolerance = 1e-6;  // far above rounding: the step is accepted when it falls below
  const auto r = core::fit_circle<double>(span(s), o);
  ASSERT_EQ(r.status, FitStatus::kConverged);
  EXPECT_EQ(r.stop_reason, StopReason::kStepTolerance);
  // The calibration member is the circle: b = centre, W = I, F = radius, model offset-2d.
  EXPECT_EQ(r.calibration.model, ModelKind::kOffset2d);
  EXPECT_EQ(r.calibration.hard_iron, r.centre);
  EXPECT_EQ(r.calibration.field_strength, r.radius);
  EXPECT_TRUE(r.calibration.soft_iron.isIdentity(0));
  EXPECT_LT((r.centre - Eigen::Vector3d(30, -10, 42)).norm(), 0.1);
  EXPECT_NEAR(r.radius, 20, 0.05);

  o.max_iterations = 1;
  const auto one = core::fit_circle<double>(span(s), o);
  expect_iteration_limit(one, 1);
  EXPECT_EQ(one.calibration.hard_iron, one.centre);

  const auto few = core::fit_circle<double>(span(s).first(3));
  EXPECT_EQ(few.stop_reason, StopReason::kNotRun);
  EXPECT_EQ(few.calibration.field_strength, 1.0);  // not filled for a refused fit
}

TEST(ModelSelectionShape, StatusCalibrationAndReasonAreTheChosenFits) {
  const Samples s = noisy_ellipsoid(7, 1500, 0.5);
  const auto sel = core::fit_ml_auto<double>(span(s));
  ASSERT_TRUE(sel.ok);
  EXPECT_EQ(sel.chosen, ModelKind::kFull);  // a 1.5 axis ratio, rotated: only full explains it
  EXPECT_EQ(sel.status, sel.best().status);
  EXPECT_TRUE(core::usable(sel.status));
  EXPECT_EQ(sel.stop_reason, sel.best().stop_reason);
  EXPECT_EQ(sel.calibration.hard_iron, sel.best().calibration.hard_iron);
  EXPECT_EQ(sel.calibration.soft_iron, sel.best().calibration.soft_iron);
  EXPECT_EQ(sel.calibration.field_strength, sel.best().calibration.field_strength);
  EXPECT_EQ(sel.calibration.model, ModelKind::kFull);

  // Nothing can be fitted: not ok, and the status says why (the full model's failure).
  const auto none = core::fit_ml_auto<double>(span(Samples(3, Eigen::Vector3d(1, 2, 3))));
  EXPECT_FALSE(none.ok);
  EXPECT_EQ(none.status, FitStatus::kTooFewSamples);
  EXPECT_FALSE(core::usable(none.status));
  EXPECT_EQ(none.stop_reason, StopReason::kNotRun);
}

}  // namespace
}  // namespace magcal::test
