// Internal: the layout of the coefficient tables that cmake/embed_geomag.cmake generates from
// data/geomag/ (geomag_coefficients.cpp, committed next to this file). Not a public header.
//
// Flat arrays indexed by index(n, m) = n (n + 1) / 2 + m, 0 <= m <= n; entry 0 (n = 0) is zero.
// Gauss coefficients in nT, secular variation in nT/year, Schmidt semi-normalised.
#pragma once

namespace magcal::core::detail {

constexpr int kWmmMaxDegree = 12;
constexpr int kIgrfMaxDegree = 13;
constexpr int kIgrfEpochs = 27;

constexpr int coefficient_index(int n, int m) {
  return n * (n + 1) / 2 + m;
}
constexpr int kWmmSize = coefficient_index(kWmmMaxDegree, kWmmMaxDegree) + 1;
constexpr int kIgrfSize = coefficient_index(kIgrfMaxDegree, kIgrfMaxDegree) + 1;

struct WmmCoefficients {
  const char* name;  ///< from the file's header, e.g. "WMM-2025"
  double epoch_year;
  double g_nt[kWmmSize];
  double h_nt[kWmmSize];
  double g_sv_nt_per_year[kWmmSize];
  double h_sv_nt_per_year[kWmmSize];
};

/// IGRF as a set of models at 5-year epochs; the last epoch (2030) is the last model carried
/// forward by its secular variation, as the SHC file gives it.
struct IgrfCoefficients {
  double epoch_year[kIgrfEpochs];
  double g_nt[kIgrfEpochs][kIgrfSize];
  double h_nt[kIgrfEpochs][kIgrfSize];
};

const WmmCoefficients& wmm2025_coefficients();
const WmmCoefficients& wmm2020_coefficients();
const IgrfCoefficients& igrf14_coefficients();

}  // namespace magcal::core::detail
