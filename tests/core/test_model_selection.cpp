#include "magcal/core/model_selection.hpp"

#include <gtest/gtest.h>

#include "../support/synthetic.hpp"

namespace magcal::test {
namespace {

core::ModelSelection<double> select(const std::vector<Eigen::Vector3d>& s) {
  return core::fit_ml_auto<double>(std::span<const Eigen::Vector3d>(s));
}

TEST(ModelSelection, PicksTheSmallestModelThatExplainsTheData) {
  const double field = 50.0, sigma = 0.5;
  for (ModelKind kind : {ModelKind::kOffset, ModelKind::kDiagonal, ModelKind::kFull}) {
    for (int seed = 0; seed < 5; ++seed) {
      std::mt19937_64 rng(600 + seed + 10 * static_cast<int>(kind));
      const auto truth = random_truth(rng, kind, field, 2.0, 1.3);
      const auto s = make_samples(truth, 1000, sigma, rng);
      const auto sel = select(s);
      ASSERT_TRUE(sel.ok);
      EXPECT_EQ(sel.chosen, kind) << "truth " << core::to_string(kind) << " seed " << seed
                                  << " bic " << sel.bic[0] << " " << sel.bic[1] << " "
                                  << sel.bic[2];
      EXPECT_EQ(sel.best().calibration.model, kind);
    }
  }
}

TEST(ModelSelection, NoiseFreePrefersTheSmallestExactModel) {
  std::mt19937_64 rng(42);
  const auto truth = random_truth(rng, ModelKind::kDiagonal, 1075.0, 5.0, 1.8);
  const auto sel = select(make_samples(truth, 300, 0.0, rng));
  ASSERT_TRUE(sel.ok);
  EXPECT_EQ(sel.chosen, ModelKind::kDiagonal);
}

}  // namespace
}  // namespace magcal::test
