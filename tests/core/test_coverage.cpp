#include "magcal/core/coverage.hpp"

#include <gtest/gtest.h>

#include <set>

#include "../support/synthetic.hpp"

namespace {

using magcal::core::CoverageMap;

TEST(Coverage, CellsHaveEqualArea) {
  // Uniform directions fill every cell in proportion to its area: 1 % each.
  std::mt19937_64 rng(1);
  CoverageMap map;
  const int n = 400000;
  for (int i = 0; i < n; ++i) map.update(magcal::test::random_direction(rng));
  for (int c = 0; c < CoverageMap::kCells; ++c)
    EXPECT_NEAR(map.count(c) / static_cast<double>(n), 0.01, 0.0008) << "cell " << c;
  EXPECT_DOUBLE_EQ(map.percent(), 100.0);
}

TEST(Coverage, CentresMapToTheirOwnCell) {
  std::set<int> seen;
  for (int c = 0; c < CoverageMap::kCells; ++c) {
    const auto v = CoverageMap::centre_of(c);
    EXPECT_EQ(CoverageMap::cell_of(v.x(), v.y(), v.z()), c);
    seen.insert(c);
  }
  EXPECT_EQ(seen.size(), 100u);
  EXPECT_EQ(CoverageMap::cell_of(0, 0, 1), 0);
  EXPECT_EQ(CoverageMap::cell_of(0, 0, -1), 99);
  EXPECT_EQ(CoverageMap::cell_of(0, 0, 0), -1);
}

TEST(Coverage, APlanarTurnCoversOnlyItsBand) {
  // Yaw only, level, dip 60: the field stays at z = sin(60) = 0.87 in the body: band 1 only.
  CoverageMap map;
  for (int i = 0; i < 3600; ++i) {
    const double yaw = 2 * M_PI * i / 3600;
    map.update(Eigen::Vector3d(0.5 * std::cos(yaw), -0.5 * std::sin(yaw), 0.866));
  }
  EXPECT_EQ(map.covered_cells(), 15);
  EXPECT_DOUBLE_EQ(map.percent(), 15.0);
  for (int c = 1; c < 16; ++c) EXPECT_TRUE(map.covered(c));
}

}  // namespace
