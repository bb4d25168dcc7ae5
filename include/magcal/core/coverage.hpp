// magcal/core/coverage.hpp - which directions of the sphere the calibrated samples reach.
//
// The unit sphere is cut into 100 cells of equal area, in the layout MotionCal uses: six bands of
// 1, 15, 34, 34, 15 and 1 cells from +z to -z. A band's cells split it evenly in azimuth; the band
// boundaries are where the cumulative cell count reaches 1, 16, 50, 84 and 99: since area on the
// sphere is uniform in z, a boundary after k cells is at z = 1 - 2 k / 100. Every cell is therefore
// 4 pi / 100 steradians. Streaming (reset / update / counts), fixed 100 counters, no heap.
#pragma once

#include <array>
#include <cmath>
#include <cstdint>

#include "magcal/core/types.hpp"

namespace magcal::core {

class CoverageMap {
 public:
  static constexpr int kCells = 100;
  static constexpr int kBands = 6;
  /// Cells per band, from +z to -z.
  static constexpr std::array<int, kBands> kBandCells = {1, 15, 34, 34, 15, 1};

  void reset() { counts_.fill(0); }

  /// Counts one direction (any non-zero vector: only its direction matters).
  template <typename Scalar>
  void update(const Vector3<Scalar>& v) {
    const int c =
        cell_of(static_cast<double>(v.x()), static_cast<double>(v.y()), static_cast<double>(v.z()));
    if (c >= 0 && counts_[static_cast<std::size_t>(c)] < UINT32_MAX)
      ++counts_[static_cast<std::size_t>(c)];
  }

  /// The cell of a direction, or -1 for a zero or non-finite vector.
  static int cell_of(double x, double y, double z) {
    const double n = std::sqrt(x * x + y * y + z * z);
    if (!(n > 0) || !std::isfinite(n)) return -1;
    const double zn = z / n;
    int first = 0;
    int cumulative = 0;
    for (int b = 0; b < kBands; ++b) {
      cumulative += kBandCells[static_cast<std::size_t>(b)];
      const double lower = 1.0 - 2.0 * cumulative / kCells;  // z at the band's lower edge
      if (zn >= lower || b == kBands - 1) {
        const int cells = kBandCells[static_cast<std::size_t>(b)];
        double az = std::atan2(y, x);  // [-pi, pi]
        if (az < 0) az += 2.0 * 3.14159265358979323846;
        int k = static_cast<int>(az / (2.0 * 3.14159265358979323846) * cells);
        if (k >= cells) k = cells - 1;
        return first + k;
      }
      first = cumulative;
    }
    return -1;
  }

  /// Band of a cell (0 = the +z cap) and its index within the band.
  static void band_of(int cell, int* band, int* index) {
    int first = 0;
    for (int b = 0; b < kBands; ++b) {
      const int cells = kBandCells[static_cast<std::size_t>(b)];
      if (cell < first + cells) {
        *band = b;
        *index = cell - first;
        return;
      }
      first += cells;
    }
    *band = -1;
    *index = -1;
  }

  /// Unit vector at the centre of a cell (middle of its z range and of its azimuth range).
  static Vector3<double> centre_of(int cell) {
    int band = 0, index = 0;
    band_of(cell, &band, &index);
    int before = 0;
    for (int b = 0; b < band; ++b) before += kBandCells[static_cast<std::size_t>(b)];
    const int cells = kBandCells[static_cast<std::size_t>(band)];
    const double z_top = 1.0 - 2.0 * before / kCells;
    const double z_bottom = 1.0 - 2.0 * (before + cells) / kCells;
    const double z = (band == 0) ? 1.0 : (band == kBands - 1) ? -1.0 : 0.5 * (z_top + z_bottom);
    const double az = (index + 0.5) * 2.0 * 3.14159265358979323846 / cells;
    const double r = std::sqrt(1.0 - z * z);
    return {r * std::cos(az), r * std::sin(az), z};
  }

  std::uint32_t count(int cell) const { return counts_[static_cast<std::size_t>(cell)]; }
  bool covered(int cell, std::uint32_t min_count = 1) const { return count(cell) >= min_count; }
  int covered_cells(std::uint32_t min_count = 1) const {
    int n = 0;
    for (const auto c : counts_) n += c >= min_count ? 1 : 0;
    return n;
  }
  /// Share of the sphere's area reached, in percent (each cell is 1 %).
  double percent(std::uint32_t min_count = 1) const {
    return 100.0 * covered_cells(min_count) / kCells;
  }

 private:
  std::array<std::uint32_t, kCells> counts_{};
};

}  // namespace magcal::core
