#include "magcal/core/coverage.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <set>
#include <tuple>
#include <vector>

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

TEST(Coverage, SectorsFollowTheAzimuthDefinition) {
  // cell_of finds a band's sector from the diamond angle; the definition is floor(az cells /
  // 2 pi) with az = atan2(y, x) in [0, 2 pi). Directions within 1e-12 of a sector boundary, where
  // rounding may go either way, are left out.
  std::mt19937_64 rng(7);
  int checked = 0;
  for (int i = 0; i < 200000; ++i) {
    const auto v = magcal::test::random_direction(rng);
    const int c = CoverageMap::cell_of(v.x(), v.y(), v.z());
    int band = 0, index = 0;
    CoverageMap::band_of(c, &band, &index);
    const int cells = CoverageMap::kBandCells[static_cast<std::size_t>(band)];
    double az = std::atan2(v.y(), v.x());
    if (az < 0) az += 2 * M_PI;
    const double s = az * cells / (2 * M_PI);
    if (std::fabs(s - std::round(s)) < 1e-12) continue;
    ASSERT_EQ(index, static_cast<int>(s) % cells) << v.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 199000);
  // The axes and the quadrant edges.
  for (const auto& [x, y, want] : std::vector<std::tuple<double, double, double>>{
           {1, 0, 0}, {0, 1, 0.25}, {-1, 0, 0.5}, {0, -1, 0.75}, {1, -1e-300, 0.999}}) {
    const int c = CoverageMap::cell_of(x, y, 0.0);
    int band = 0, index = 0;
    CoverageMap::band_of(c, &band, &index);
    EXPECT_EQ(index, static_cast<int>(want * 34)) << x << " " << y;
  }
}

TEST(Coverage, APlanarTurnCoversOnlyItsBand) {
  // Yaw only, level, dip 60: the field stays at z = sin(60) = 0.87 in the body: band 1 only.
  CoverageMap map;
  for (const auto& d : magcal::test::horizontal_circle({0, 0, 0.866}, 0.5, 3600)) map.update(d);
  EXPECT_EQ(map.covered_cells(), 15);
  EXPECT_DOUBLE_EQ(map.percent(), 15.0);
  for (int c = 1; c < 16; ++c) EXPECT_TRUE(map.covered(c));
}

}  // namespace

// The sector boundaries are a compile-time table (no libm, no RAM on a microcontroller): each
// entry, in float and in double, must be bit for bit the runtime formula with std::sin and
// std::cos, so that cells are what they were when the table was built at run time.
template <typename Scalar>
void expect_boundaries_match_libm() {
  static_assert(CoverageMap::boundary<Scalar>(2, 0) == Scalar(0));  // usable at compile time
  for (int b = 0; b < CoverageMap::kBands; ++b) {
    const int cells = CoverageMap::kBandCells[static_cast<std::size_t>(b)];
    if (cells == 1) continue;
    for (int j = 0; j <= cells; ++j)
      EXPECT_EQ(CoverageMap::boundary<Scalar>(b, j), CoverageMap::boundary_from_libm<Scalar>(b, j))
          << "band " << b << " boundary " << j;
  }
}

TEST(Coverage, BoundaryTableMatchesLibm) {
  expect_boundaries_match_libm<float>();
  expect_boundaries_match_libm<double>();
  // Boundaries rise within each band (the sector search relies on it).
  for (int b = 1; b + 1 < CoverageMap::kBands; ++b)
    for (int j = 0; j < CoverageMap::kBandCells[static_cast<std::size_t>(b)]; ++j)
      EXPECT_LT(CoverageMap::boundary<float>(b, j), CoverageMap::boundary<float>(b, j + 1));
}
