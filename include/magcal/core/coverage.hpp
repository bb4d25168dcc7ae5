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

  /// z of each band's lower edge, 1 - 2 k / 100 after k cells (the last band's is unused).
  static constexpr std::array<double, kBands> kBandLowerZ = {
      1.0 - 2.0 * 1 / kCells,  1.0 - 2.0 * 16 / kCells, 1.0 - 2.0 * 50 / kCells,
      1.0 - 2.0 * 84 / kCells, 1.0 - 2.0 * 99 / kCells, -1.0};

  /// kBandLowerZ rounded to Scalar at compile time (a float build converts no double at run time:
  /// software floating point on a single-precision FPU).
  template <typename Scalar>
  static constexpr std::array<Scalar, kBands> kBandLowerZIn = {
      static_cast<Scalar>(kBandLowerZ[0]), static_cast<Scalar>(kBandLowerZ[1]),
      static_cast<Scalar>(kBandLowerZ[2]), static_cast<Scalar>(kBandLowerZ[3]),
      static_cast<Scalar>(kBandLowerZ[4]), static_cast<Scalar>(kBandLowerZ[5])};

  void reset() { counts_.fill(0); }

  /// Counts one direction (any non-zero vector: only its direction matters).
  template <typename Scalar>
  void update(const Vector3<Scalar>& v) {
    const int c =
        cell_of(static_cast<double>(v.x()), static_cast<double>(v.y()), static_cast<double>(v.z()));
    if (c >= 0 && counts_[static_cast<std::size_t>(c)] < UINT32_MAX)
      ++counts_[static_cast<std::size_t>(c)];
  }

  /// The cell of a direction, or -1 for a zero or non-finite vector. A band's cell k spans the
  /// azimuths [2 pi k / cells, 2 pi (k + 1) / cells) of atan2(y, x) taken in [0, 2 pi).
  /// Written without data-dependent branches: on directions in random order, each mispredicted
  /// branch would cost more than the arithmetic. Scalar float computes in float throughout (the
  /// on-device calibrator: no double arithmetic, which is software floating point on a
  /// single-precision FPU); a direction within rounding of a cell boundary may then fall on the
  /// other side of it than in double.
  template <typename Scalar>
  static int cell_of_in(Scalar x, Scalar y, Scalar z) {
    const Scalar n = std::sqrt(x * x + y * y + z * z);
    if (!(n > 0) || !std::isfinite(n)) return -1;
    int band = 0;  // the number of band edges above z / n
    for (int b = 0; b + 1 < kBands; ++b)
      band += z < kBandLowerZIn<Scalar>[static_cast<std::size_t>(b)] * n ? 1 : 0;
    return kBandFirst[static_cast<std::size_t>(band)] + sector_of<Scalar>(x, y, band);
  }
  static int cell_of(double x, double y, double z) { return cell_of_in<double>(x, y, z); }

  /// The "diamond angle" of (x, y): a strictly increasing function of atan2(y, x) in [0, 2 pi),
  /// from 0 to 4 (one per quadrant), found with one division: t = |y| / (|x| + |y|) in the first
  /// quadrant, 2 - t, 2 + t, 4 - t in the others. Sectors are found by comparing it with their
  /// boundaries' diamond angles, without the arc tangent (several times cheaper, and exact to
  /// rounding, since the map from angle to diamond angle preserves order).
  template <typename Scalar>
  static constexpr Scalar diamond_angle(Scalar x, Scalar y) {
    const Scalar ax = x < 0 ? -x : x, ay = y < 0 ? -y : y;
    const Scalar t = ax + ay > 0 ? ay / (ax + ay) : Scalar(0);
    const int q = (x >= 0 ? 2 : 0) + (y >= 0 ? 1 : 0);
    return kQuadrantBase<Scalar>[q] + kQuadrantSign<Scalar>[q] * t;
  }

 private:
  // Quadrant by table, not by branches (random directions would mispredict them); [right * 2 +
  // upper].
  template <typename Scalar>
  static constexpr Scalar kQuadrantBase[4] = {2, 2, 4, 0};
  template <typename Scalar>
  static constexpr Scalar kQuadrantSign[4] = {1, -1, -1, 1};
  static constexpr int kMaxBandCells = 34;
  /// The first cell of each band.
  static constexpr std::array<int, kBands> kBandFirst = {0, 1, 16, 50, 84, 99};

  // sin and cos of a double angle a in [0, 2 pi) at compile time, without libm: the quadrant's
  // multiple of pi / 2 taken off in long double, then Taylor series to below long double's
  // rounding. Rounded to double they equal the host's std::sin / std::cos (correctly rounded
  // there), which the test coverage_boundary_table_matches_libm checks entry by entry.
  static constexpr long double kHalfPi = 1.570796326794896619231321691639751442L;
  static constexpr long double taylor_sin(long double r) {
    long double term = r, sum = r;
    for (int n = 1; n < 14; ++n) {
      term *= -r * r / static_cast<long double>((2 * n) * (2 * n + 1));
      sum += term;
    }
    return sum;
  }
  static constexpr long double taylor_cos(long double r) {
    long double term = 1, sum = 1;
    for (int n = 1; n < 14; ++n) {
      term *= -r * r / static_cast<long double>((2 * n - 1) * (2 * n));
      sum += term;
    }
    return sum;
  }
  static constexpr void sin_cos(double a, double* s, double* c) {
    const long double x = a;
    const int q = static_cast<int>(x / kHalfPi + 0.5L);
    const long double r = x - static_cast<long double>(q) * kHalfPi;
    const long double sr = taylor_sin(r), cr = taylor_cos(r);
    const long double sv[4] = {sr, cr, -sr, -cr};
    const long double cv[4] = {cr, -sr, -cr, sr};
    *s = static_cast<double>(sv[q & 3]);
    *c = static_cast<double>(cv[q & 3]);
  }

  // Diamond angles of the sector boundaries 2 pi j / cells of each band, j = 0 .. cells - 1, and
  // a sentinel above every diamond angle at j = cells: a compile-time constant (in flash on a
  // microcontroller, no RAM, no double arithmetic at run time).
  template <typename Scalar>
  struct Boundaries {
    std::array<std::array<Scalar, kMaxBandCells + 1>, kBands> d{};
    constexpr Boundaries() {
      for (int b = 0; b < kBands; ++b) {
        const int cells = kBandCells[static_cast<std::size_t>(b)];
        auto& row = d[static_cast<std::size_t>(b)];
        for (int j = 0; j < cells; ++j) {
          const double a = 2.0 * 3.14159265358979323846 * j / cells;
          double s = 0, c = 0;
          sin_cos(a, &s, &c);
          row[static_cast<std::size_t>(j)] = static_cast<Scalar>(diamond_angle<double>(c, s));
        }
        row[0] = 0;
        row[static_cast<std::size_t>(cells)] = 5;
      }
    }
  };
  template <typename Scalar>
  static constexpr Boundaries<Scalar> kBoundaries{};

 public:
  /// The diamond angle of sector boundary j of band b as cell_of_in<Scalar> compares it (j = 0:
  /// 0; j = the band's cells: the sentinel 5), and the same computed at run time with std::sin and
  /// std::cos (for the test that the compile-time table is that formula).
  template <typename Scalar>
  static constexpr Scalar boundary(int b, int j) {
    return kBoundaries<Scalar>.d[static_cast<std::size_t>(b)][static_cast<std::size_t>(j)];
  }
  template <typename Scalar>
  static Scalar boundary_from_libm(int b, int j) {
    const int cells = kBandCells[static_cast<std::size_t>(b)];
    if (j == 0) return 0;
    if (j >= cells) return 5;
    const double a = 2.0 * 3.14159265358979323846 * j / cells;
    return static_cast<Scalar>(diamond_angle<double>(std::cos(a), std::sin(a)));
  }

 private:
  // The sector of band b that azimuth atan2(y, x) falls in: the last boundary at or below its
  // diamond angle. The diamond angle is within 4.1 degrees of the azimuth (in quarter turns),
  // less than half the narrowest sector (360 / 34 degrees), so the guess from it is off by at
  // most one sector, which one comparison each way corrects.
  template <typename Scalar>
  static int sector_of(Scalar x, Scalar y, int b) {
    const int cells = kBandCells[static_cast<std::size_t>(b)];
    if (cells == 1) return 0;
    const auto& d = kBoundaries<Scalar>.d[static_cast<std::size_t>(b)];
    const Scalar a = diamond_angle<Scalar>(x, y);
    int k = static_cast<int>(a * Scalar(0.25) * static_cast<Scalar>(cells));
    k = k < cells ? k : cells - 1;
    k += a >= d[static_cast<std::size_t>(k + 1)] ? 1 : 0;
    k -= a < d[static_cast<std::size_t>(k)] ? 1 : 0;
    return k;
  }

 public:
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
