// magcal/core/geomag.hpp - the Earth's main magnetic field from the World Magnetic Model (WMM2025,
// WMM2020) or the International Geomagnetic Reference Field (IGRF-14).
//
// What a calibration needs from a model: the field strength F to scale a calibration to (nT, or
// uT = nT / 1000), the declination D that turns a magnetic heading into a true one, and the
// inclination I a tilt-compensated compass should see.
//
// Frame and signs (north-east-down at the point, geodetic):
//   X north, Y east, Z down (nT); H = sqrt(X^2 + Y^2), F = sqrt(H^2 + Z^2) (nT);
//   D = atan2(Y, X), positive east of true north (degrees, in (-180, 180]);
//   I = atan2(Z, H), positive below the horizontal (degrees);
//   grid variation GV = D - longitude north of 55 deg N, D + longitude south of 55 deg S
//   (degrees, in (-180, 180]), the WMM report's polar-grid definition; NaN for |latitude| <= 55
//   deg, where it is not defined.
// Positions are WGS-84 geodetic: latitude and longitude in degrees, height in km above the
// ellipsoid (not above sea level; the geoid differs by up to about 100 m, a negligible change).
//
// The models: spherical-harmonic synthesis of the internal potential, degree 12 (WMM) or 13
// (IGRF), Schmidt semi-normalised Gauss coefficients compiled into the library (generated from
// data/geomag/ into src/core/geomag_coefficients.cpp, see docs/geomag.md for the equations and the
// measured accuracy).
// Secular variation: WMM is linear from its epoch; IGRF is its 5-year model set interpolated
// linearly, the last interval (2025-2030) by its predictive secular variation. The rates returned
// are the exact time derivatives of that model (nT/year, degrees/year).
//
// Firmware tier: no heap, no exceptions, no I/O, O(1) memory (the Legendre recursion keeps two
// terms). Double only: the series cancels to well below float's resolution at 50,000 nT, so a
// float build instantiates nothing here; call it in double (a few thousand flops and about 30
// sines and cosines per call).
#pragma once

namespace magcal::core {

/// The geomagnetic models compiled in.
enum class GeomagModel {
  kWmm2025,  ///< World Magnetic Model 2025 (NOAA NCEI / BGS), valid 2025.0 - 2030.0, degree 12
  kWmm2020,  ///< World Magnetic Model 2020, valid 2020.0 - 2025.0, degree 12
  kIgrf14,   ///< IGRF 14th generation (IAGA), valid 1900.0 - 2030.0, degree 13 (10 before 2000)
};

/// Outcome of evaluate_field(). Only kOk and kOutsideValidity fill the result.
enum class GeomagStatus {
  kOk,
  /// The date is outside the model's validity (model_validity()); the field is still computed,
  /// by linear extrapolation of the secular variation, and is less accurate the further out.
  kOutsideValidity,
  kBadLatitude,  ///< |latitude| > 90 degrees or latitude not finite; nothing computed
  /// Longitude, height or date not finite, height below -1000 km (deep inside the Earth, where no
  /// main-field model applies), or a null result pointer; nothing computed.
  kBadInput,
};

/// A point on or above the WGS-84 ellipsoid.
struct GeodeticPoint {
  double latitude_deg = 0.0;   ///< geodetic, [-90, 90], positive north
  double longitude_deg = 0.0;  ///< positive east; any finite value (240 = -120)
  double height_km = 0.0;      ///< above the ellipsoid. WMM is specified from -1 km to 850 km
};

/// The same point in spherical geocentric coordinates (the frame the series is summed in).
struct GeocentricPoint {
  double radius_km = 0.0;
  double latitude_deg = 0.0;  ///< geocentric latitude, angle from the equatorial plane
  double longitude_deg = 0.0;
};

/// The field at a point, north-east-down. In FieldResult::rate_per_year the same members hold
/// the yearly rates (nT/year, degrees/year).
struct FieldElements {
  double x_nt = 0.0;                ///< north component
  double y_nt = 0.0;                ///< east component
  double z_nt = 0.0;                ///< down component
  double h_nt = 0.0;                ///< horizontal intensity
  double f_nt = 0.0;                ///< total intensity
  double declination_deg = 0.0;     ///< D, east of true north
  double inclination_deg = 0.0;     ///< I, dip, positive down
  double grid_variation_deg = 0.0;  ///< GV for |latitude| > 55 deg, otherwise NaN
};

struct FieldResult {
  FieldElements value;
  FieldElements rate_per_year;  ///< d/dt of every element of value, per year
};

/// Decimal years, inclusive, in which a model is specified.
struct ModelValidity {
  double first_year = 0.0;
  double last_year = 0.0;
};

/// The validity interval of a model (WMM2025: 2025.0 - 2030.0).
ModelValidity model_validity(GeomagModel model);
/// The model's name as its coefficient file gives it: "WMM-2025", "WMM-2020", "IGRF-14".
const char* model_name(GeomagModel model);
/// Highest spherical-harmonic degree summed: 12 (WMM), 13 (IGRF).
int model_max_degree(GeomagModel model);

/// WGS-84 geodetic to spherical geocentric (a = 6378.137 km, 1/f = 298.257223563). The point
/// must be finite with |latitude| <= 90.
GeocentricPoint geodetic_to_geocentric(const GeodeticPoint& point);

/// The main field and its yearly rates at `point` and decimal year `year` (2025.0 = 2025-01-01
/// 00:00, see decimal_year()). Writes *result only for kOk and kOutsideValidity. At a geographic
/// pole X and Y are taken along the meridian `longitude_deg` (the limit approaching the pole along
/// it), as the WMM report does.
GeomagStatus evaluate_field(GeomagModel model, const GeodeticPoint& point, double year,
                            FieldResult* result);

/// True for a proleptic Gregorian date with 1 <= year <= 9999, 1 <= month <= 12 and a day that
/// exists in that month (29 February only in leap years).
bool is_valid_date(int year, int month, int day);

/// The decimal year of 00:00 on a date: year + (day of year - 1) / (days in year), so 2025-01-01
/// is 2025.0 and 2024-07-02 is 2024 + 183 / 366. NaN for a date is_valid_date() rejects.
double decimal_year(int year, int month, int day);

}  // namespace magcal::core
