// The WMM / IGRF synthesis against the official test values (NOAA NCEI / BGS, copied into
// tests/data/geomag/, see SOURCES.md there). A missing or truncated file fails the test.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "magcal/core/geomag.hpp"

namespace {

using magcal::core::decimal_year;
using magcal::core::evaluate_field;
using magcal::core::FieldResult;
using magcal::core::GeodeticPoint;
using magcal::core::GeomagModel;
using magcal::core::GeomagStatus;
using magcal::core::is_valid_date;

const std::string kDir = MAGCAL_TEST_DATA_DIR "/geomag/";

// The numeric rows of a test-value file ('#' lines are its header). "NaN" is read as NaN.
std::vector<std::vector<double>> read_table(const std::string& name, std::size_t columns) {
  std::vector<std::vector<double>> rows;
  std::ifstream in(kDir + name);
  EXPECT_TRUE(in.good()) << "cannot open " << kDir + name;
  std::string line;
  int lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ss(line);
    std::vector<double> row;
    std::string token;
    while (ss >> token) {
      char* end = nullptr;
      row.push_back(std::strtod(token.c_str(), &end));
      EXPECT_EQ(*end, '\0') << name << ":" << lineno << ": not a number: " << token;
    }
    EXPECT_EQ(row.size(), columns) << name << ":" << lineno;
    if (row.size() == columns) rows.push_back(row);
  }
  return rows;
}

FieldResult field(GeomagModel model, double year, double height_km, double lat, double lon) {
  FieldResult r;
  const GeomagStatus s = evaluate_field(model, GeodeticPoint{lat, lon, height_km}, year, &r);
  EXPECT_EQ(s, GeomagStatus::kOk) << "at " << year << " " << lat << " " << lon;
  return r;
}

// Max |computed - expected| of one element over a table, and the check of each point.
struct MaxError {
  const char* name;
  double tolerance;
  double max = 0.0;
  void check(double computed, double expected, int row) {
    const double e = std::fabs(computed - expected);
    if (e > max) max = e;
    EXPECT_LE(e, tolerance) << name << " row " << row << ": computed " << computed << ", expected "
                            << expected;
  }
};

void report(const char* table, const std::vector<MaxError>& errors) {
  std::printf("[ geomag  ] %s, max abs error:", table);
  for (const MaxError& e : errors) std::printf(" %s %.2g", e.name, e.max);
  std::printf("\n");
}

// One row of the WMM test-value layout (both WMM2025 HIGHPREC and WMM2020): year, height, lat,
// lon, D, I, H, X, Y, Z, F, dD, dI, dH, dX, dY, dZ, dF; errors in the order X Y Z H F D I dX dY dZ
// dH dF dD dI.
void check_test_value_row(const FieldResult& r, const std::vector<double>& w, int k,
                          std::vector<MaxError>* errors) {
  auto& e = *errors;
  e[0].check(r.value.x_nt, w[7], k);
  e[1].check(r.value.y_nt, w[8], k);
  e[2].check(r.value.z_nt, w[9], k);
  e[3].check(r.value.h_nt, w[6], k);
  e[4].check(r.value.f_nt, w[10], k);
  e[5].check(r.value.declination_deg, w[4], k);
  e[6].check(r.value.inclination_deg, w[5], k);
  e[7].check(r.rate_per_year.x_nt, w[14], k);
  e[8].check(r.rate_per_year.y_nt, w[15], k);
  e[9].check(r.rate_per_year.z_nt, w[16], k);
  e[10].check(r.rate_per_year.h_nt, w[13], k);
  e[11].check(r.rate_per_year.f_nt, w[17], k);
  e[12].check(r.rate_per_year.declination_deg, w[11], k);
  e[13].check(r.rate_per_year.inclination_deg, w[12], k);
}

// WMM2025_FINAL_TEST_VALUES_HIGHPREC.txt: 100 points 2025.0-2029.5, heights 0-100 km. Columns:
// year, height km, lat, lon, D, I, H, X, Y, Z, F, dD/dt, dI/dt, dH/dt, dX/dt, dY/dt, dZ/dt,
// dF/dt. Intensities and rates are printed to 1e-6 nT (nT/yr); D and I only to 0.01 deg, the
// rates of D and I to 1e-6 deg/yr. Every point must agree to 0.01 nT and 0.01 deg (docs/geomag.md)
// and, for the rates, 0.001 nT/yr and 1e-5 deg/yr: our synthesis is within about 1e-6 of the file.
TEST(GeomagWmm2025, ReproducesTheHundredHighPrecisionTestPoints) {
  const auto rows = read_table("WMM2025_FINAL_TEST_VALUES_HIGHPREC.txt", 18);
  ASSERT_EQ(rows.size(), 100u);
  std::vector<MaxError> e = {{"X", 0.01},   {"Y", 0.01},   {"Z", 0.01},   {"H", 0.01},
                             {"F", 0.01},   {"D", 0.01},   {"I", 0.01},   {"dX", 0.001},
                             {"dY", 0.001}, {"dZ", 0.001}, {"dH", 0.001}, {"dF", 0.001},
                             {"dD", 1e-5},  {"dI", 1e-5}};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& w = rows[i];
    const int k = static_cast<int>(i) + 1;
    const FieldResult r = field(GeomagModel::kWmm2025, w[0], w[1], w[2], w[3]);
    check_test_value_row(r, w, k, &e);
  }
  report("WMM2025 100 high-precision points", e);
}

// WMM2025_TEST_VALUE_TABLE_FOR_REPORT.txt: the report's 12 points. Columns: year, height km, lat,
// lon, X, Y, Z, H, F, I, D, GV, dX, dY, dZ, dH, dF, dI, dD; printed to 0.1 nT (nT/yr) and 0.01 deg
// (deg/yr). Tolerance: half a unit of the last printed digit (the rounding), plus 1 % of it.
TEST(GeomagWmm2025, ReproducesTheReportTable) {
  const auto rows = read_table("WMM2025_TEST_VALUE_TABLE_FOR_REPORT.txt", 19);
  ASSERT_EQ(rows.size(), 12u);
  const double nt = 0.0505, deg = 0.00505;
  std::vector<MaxError> e = {{"X", nt},  {"Y", nt},  {"Z", nt},   {"H", nt},   {"F", nt},
                             {"I", deg}, {"D", deg}, {"GV", deg}, {"dX", nt},  {"dY", nt},
                             {"dZ", nt}, {"dH", nt}, {"dF", nt},  {"dI", deg}, {"dD", deg}};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& w = rows[i];
    const int k = static_cast<int>(i) + 1;
    const FieldResult r = field(GeomagModel::kWmm2025, w[0], w[1], w[2], w[3]);
    const double got[] = {r.value.x_nt,
                          r.value.y_nt,
                          r.value.z_nt,
                          r.value.h_nt,
                          r.value.f_nt,
                          r.value.inclination_deg,
                          r.value.declination_deg,
                          r.value.grid_variation_deg,
                          r.rate_per_year.x_nt,
                          r.rate_per_year.y_nt,
                          r.rate_per_year.z_nt,
                          r.rate_per_year.h_nt,
                          r.rate_per_year.f_nt,
                          r.rate_per_year.inclination_deg,
                          r.rate_per_year.declination_deg};
    for (std::size_t j = 0; j < e.size(); ++j) {
      const double expected = w[4 + j];
      if (std::isnan(expected)) {  // GV at |lat| <= 55: not defined, and not computed
        EXPECT_TRUE(std::isnan(got[j])) << e[j].name << " row " << k;
        continue;
      }
      e[j].check(got[j], expected, k);
    }
  }
  report("WMM2025 report table (12 points)", e);
}

// WMM2020_TEST_VALUES.txt: 100 points 2020.0-2024.5, columns as the WMM2025 high-precision file
// but printed to 0.01 deg (D, I), 0.1 nT (intensities, nT/yr) and 0.1 deg/yr (dD, dI).
// Tolerance: half a unit of the last printed digit, plus 1 % of it.
TEST(GeomagWmm2020, ReproducesTheHundredTestPoints) {
  const auto rows = read_table("WMM2020_TEST_VALUES.txt", 18);
  ASSERT_EQ(rows.size(), 100u);
  const double nt = 0.0505, deg = 0.00505, deg_yr = 0.0505;
  std::vector<MaxError> e = {{"X", nt},  {"Y", nt},  {"Z", nt},      {"H", nt},     {"F", nt},
                             {"D", deg}, {"I", deg}, {"dX", nt},     {"dY", nt},    {"dZ", nt},
                             {"dH", nt}, {"dF", nt}, {"dD", deg_yr}, {"dI", deg_yr}};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& w = rows[i];
    const int k = static_cast<int>(i) + 1;
    const FieldResult r = field(GeomagModel::kWmm2020, w[0], w[1], w[2], w[3]);
    check_test_value_row(r, w, k, &e);
  }
  report("WMM2020 100 points", e);
}

// IGRF-14 has no official test table. At 2025.0 it and WMM2025 are two different models of the
// same field: fitted by different teams to different data selections (satellite and observatory
// data, different weighting, WMM to degree 12 and IGRF to 13, IGRF's 2025 coefficients rounded to
// 0.1 nT), and both are a forecast at 2025.0. Their published agreement is a few tens of nT in
// the components (measured here: at most 25 nT, 0.05 deg in D). The tolerance, 75 nT per
// component and 0.25 deg in D where H > 5000 nT (D is ill-conditioned near the magnetic poles),
// leaves room for that honest disagreement and still catches any real error: a wrong sign,
// degree, normalisation, rotation or epoch errs by hundreds to thousands of nT.
TEST(GeomagIgrf14, AgreesWithWmm2025At2025) {
  const auto rows = read_table("WMM2025_FINAL_TEST_VALUES_HIGHPREC.txt", 18);
  ASSERT_EQ(rows.size(), 100u);
  std::vector<MaxError> e = {{"X", 75.0}, {"Y", 75.0}, {"Z", 75.0}, {"F", 75.0}};
  MaxError d{"D", 0.25};
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& w = rows[i];
    const int k = static_cast<int>(i) + 1;
    const FieldResult a = field(GeomagModel::kIgrf14, 2025.0, w[1], w[2], w[3]);
    const FieldResult b = field(GeomagModel::kWmm2025, 2025.0, w[1], w[2], w[3]);
    e[0].check(a.value.x_nt, b.value.x_nt, k);
    e[1].check(a.value.y_nt, b.value.y_nt, k);
    e[2].check(a.value.z_nt, b.value.z_nt, k);
    e[3].check(a.value.f_nt, b.value.f_nt, k);
    if (b.value.h_nt > 5000.0) d.check(a.value.declination_deg, b.value.declination_deg, k);
  }
  e.push_back(d);
  report("IGRF-14 vs WMM2025 at 2025.0 (100 locations)", e);
}

// IGRF secular variation: linear between the 5-year epochs, so the components are continuous at
// an epoch and their rate over an interval is the chord; 2025-2030 uses the predictive SV.
TEST(GeomagIgrf14, InterpolatesLinearlyBetweenEpochs) {
  const double lat = 48.0, lon = 11.0, h = 0.5;
  const FieldResult a = field(GeomagModel::kIgrf14, 2025.0, h, lat, lon);
  const FieldResult b = field(GeomagModel::kIgrf14, 2030.0, h, lat, lon);
  const FieldResult mid = field(GeomagModel::kIgrf14, 2027.5, h, lat, lon);
  EXPECT_NEAR(mid.rate_per_year.x_nt, (b.value.x_nt - a.value.x_nt) / 5.0, 1e-9);
  EXPECT_NEAR(mid.rate_per_year.z_nt, (b.value.z_nt - a.value.z_nt) / 5.0, 1e-9);
  EXPECT_NEAR(mid.value.y_nt, 0.5 * (a.value.y_nt + b.value.y_nt), 1e-9);
  const FieldResult before = field(GeomagModel::kIgrf14, 2020.0 - 1e-9, h, lat, lon);
  const FieldResult at = field(GeomagModel::kIgrf14, 2020.0, h, lat, lon);
  EXPECT_NEAR(before.value.x_nt, at.value.x_nt, 1e-6);
  EXPECT_NEAR(before.value.z_nt, at.value.z_nt, 1e-6);
  EXPECT_NE(before.rate_per_year.x_nt, at.rate_per_year.x_nt);  // a new interval starts
  // The whole span evaluates, 1900.0 included (field() expects kOk).
  const FieldResult old = field(GeomagModel::kIgrf14, 1900.0, h, lat, lon);
  EXPECT_TRUE(std::isfinite(old.value.f_nt));
  EXPECT_GT(old.value.f_nt, 40000.0);
}

TEST(GeomagStatus, OutsideValidityStillComputes) {
  FieldResult r;
  const GeodeticPoint p{45.0, 7.0, 0.0};
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, p, 2024.99, &r), GeomagStatus::kOutsideValidity);
  EXPECT_GT(r.value.f_nt, 40000.0);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, p, 2030.01, &r), GeomagStatus::kOutsideValidity);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, p, 2030.0, &r), GeomagStatus::kOk);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, p, 2025.0, &r), GeomagStatus::kOk);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2020, p, 2026.0, &r), GeomagStatus::kOutsideValidity);
  EXPECT_EQ(evaluate_field(GeomagModel::kIgrf14, p, 1899.0, &r), GeomagStatus::kOutsideValidity);
  EXPECT_EQ(evaluate_field(GeomagModel::kIgrf14, p, 2031.0, &r), GeomagStatus::kOutsideValidity);
  EXPECT_EQ(evaluate_field(GeomagModel::kIgrf14, p, 1950.0, &r), GeomagStatus::kOk);
  EXPECT_DOUBLE_EQ(magcal::core::model_validity(GeomagModel::kWmm2025).first_year, 2025.0);
  EXPECT_DOUBLE_EQ(magcal::core::model_validity(GeomagModel::kWmm2025).last_year, 2030.0);
  EXPECT_DOUBLE_EQ(magcal::core::model_validity(GeomagModel::kIgrf14).first_year, 1900.0);
  EXPECT_DOUBLE_EQ(magcal::core::model_validity(GeomagModel::kIgrf14).last_year, 2030.0);
  EXPECT_STREQ(magcal::core::model_name(GeomagModel::kWmm2025), "WMM-2025");
  EXPECT_STREQ(magcal::core::model_name(GeomagModel::kWmm2020), "WMM-2020");
  EXPECT_EQ(magcal::core::model_max_degree(GeomagModel::kIgrf14), 13);
}

TEST(GeomagStatus, BadLatitudeAndBadInputComputeNothing) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  FieldResult r;
  r.value.f_nt = -1.0;
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {90.0001, 0.0, 0.0}, 2026.0, &r),
            GeomagStatus::kBadLatitude);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {-91.0, 0.0, 0.0}, 2026.0, &r),
            GeomagStatus::kBadLatitude);
  EXPECT_EQ(evaluate_field(GeomagModel::kIgrf14, {nan, 0.0, 0.0}, 2026.0, &r),
            GeomagStatus::kBadLatitude);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {10.0, inf, 0.0}, 2026.0, &r),
            GeomagStatus::kBadInput);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {10.0, 0.0, nan}, 2026.0, &r),
            GeomagStatus::kBadInput);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {10.0, 0.0, -2000.0}, 2026.0, &r),
            GeomagStatus::kBadInput);
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {10.0, 0.0, 0.0}, nan, &r),
            GeomagStatus::kBadInput);
  EXPECT_EQ(r.value.f_nt, -1.0);  // untouched
  EXPECT_EQ(evaluate_field(GeomagModel::kWmm2025, {10.0, 0.0, 0.0}, 2026.0, nullptr),
            GeomagStatus::kBadInput);
}

// At a geographic pole the east component is the limit along the given meridian (the WMM
// report's special case): continuous with a point just off the pole, and the horizontal vector
// is one vector in space, so the grid variation does not depend on the longitude given.
TEST(GeomagPoles, FieldAtThePoleIsTheLimitAlongTheMeridian) {
  for (const double pole : {90.0, -90.0}) {
    const double off = pole > 0 ? pole - 1e-7 : pole + 1e-7;
    for (const double lon : {0.0, 37.0, -120.0}) {
      const FieldResult at = field(GeomagModel::kWmm2025, 2026.0, 10.0, pole, lon);
      const FieldResult near = field(GeomagModel::kWmm2025, 2026.0, 10.0, off, lon);
      EXPECT_NEAR(at.value.x_nt, near.value.x_nt, 0.01) << pole << " " << lon;
      EXPECT_NEAR(at.value.y_nt, near.value.y_nt, 0.01) << pole << " " << lon;
      EXPECT_NEAR(at.value.z_nt, near.value.z_nt, 0.01) << pole << " " << lon;
      EXPECT_NEAR(at.rate_per_year.y_nt, near.rate_per_year.y_nt, 0.001) << pole << " " << lon;
      EXPECT_TRUE(std::isfinite(at.value.declination_deg));
      const FieldResult ref = field(GeomagModel::kWmm2025, 2026.0, 10.0, pole, 0.0);
      EXPECT_NEAR(at.value.h_nt, ref.value.h_nt, 1e-6);
      EXPECT_NEAR(at.value.grid_variation_deg, ref.value.grid_variation_deg, 1e-9) << lon;
    }
    const FieldResult igrf = field(GeomagModel::kIgrf14, 2026.0, 0.0, pole, 45.0);
    EXPECT_TRUE(std::isfinite(igrf.value.y_nt));
  }
}

// WGS-84 geodetic to geocentric: the equatorial and polar radii, and the geocentric latitude at 45
// degrees (about 0.19 degrees smaller).
TEST(GeomagGeodesy, GeodeticToGeocentric) {
  using magcal::core::geodetic_to_geocentric;
  const auto eq = geodetic_to_geocentric({0.0, 10.0, 0.0});
  EXPECT_NEAR(eq.radius_km, 6378.137, 1e-9);
  EXPECT_NEAR(eq.latitude_deg, 0.0, 1e-12);
  EXPECT_EQ(eq.longitude_deg, 10.0);
  const auto np = geodetic_to_geocentric({90.0, 0.0, 0.0});
  EXPECT_NEAR(np.radius_km, 6356.752314245, 1e-6);  // WGS-84 semi-minor axis
  EXPECT_NEAR(np.latitude_deg, 90.0, 1e-12);
  // At 45 deg the geocentric latitude is smaller by about 0.19 deg (11.5 arcmin).
  const auto mid = geodetic_to_geocentric({45.0, 0.0, 0.0});
  EXPECT_NEAR(mid.latitude_deg, 44.8076, 1e-4);
}

// Decimal years count days from 1 January in years of 365 or 366 days; impossible dates (30
// February, month 13, year 0, 29 February outside leap years) are invalid, and their decimal
// year is NaN.
TEST(GeomagDates, DecimalYearAndValidation) {
  EXPECT_EQ(decimal_year(2025, 1, 1), 2025.0);
  EXPECT_DOUBLE_EQ(decimal_year(2025, 7, 2), 2025.0 + 182.0 / 365.0);
  EXPECT_DOUBLE_EQ(decimal_year(2024, 12, 31), 2024.0 + 365.0 / 366.0);
  EXPECT_DOUBLE_EQ(decimal_year(2024, 3, 1), 2024.0 + 60.0 / 366.0);
  EXPECT_TRUE(is_valid_date(2024, 2, 29));
  EXPECT_TRUE(is_valid_date(2000, 2, 29));
  EXPECT_FALSE(is_valid_date(1900, 2, 29));
  EXPECT_FALSE(is_valid_date(2025, 2, 29));
  EXPECT_FALSE(is_valid_date(2025, 4, 31));
  EXPECT_FALSE(is_valid_date(2025, 13, 1));
  EXPECT_FALSE(is_valid_date(2025, 0, 1));
  EXPECT_FALSE(is_valid_date(2025, 1, 0));
  EXPECT_FALSE(is_valid_date(0, 1, 1));
  EXPECT_TRUE(std::isnan(decimal_year(2025, 2, 30)));
}

}  // namespace
