// Main-field synthesis: WMM / IGRF spherical harmonics. The equations and their sources are in
// docs/geomag.md; the coefficient tables are generated from data/geomag/ at configure time.
#include "magcal/core/geomag.hpp"

#include <cmath>
#include <limits>
#include <numbers>

#include "geomag_coefficients.hpp"

namespace magcal::core {
namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;
constexpr double kRadToDeg = 180.0 / std::numbers::pi;

// WGS-84 ellipsoid, and the models' reference radius.
constexpr double kWgs84SemiMajorKm = 6378.137;
constexpr double kWgs84Flattening = 1.0 / 298.257223563;
constexpr double kWgs84E2 = kWgs84Flattening * (2.0 - kWgs84Flattening);
constexpr double kReferenceRadiusKm = 6371.2;

constexpr double kGridVariationLatitudeDeg = 55.0;
constexpr double kLowestHeightKm = -1000.0;

double wrap_180(double deg) {
  double x = std::fmod(deg, 360.0);
  if (x > 180.0) x -= 360.0;
  if (x <= -180.0) x += 360.0;
  return x;
}

// The Gauss coefficients of one model at one time: value (nT) and rate (nT/year) per (n, m).
class Coefficients {
 public:
  Coefficients(GeomagModel model, double year) : model_(model) {
    if (model == GeomagModel::kIgrf14) {
      const detail::IgrfCoefficients& c = detail::igrf14_coefficients();
      // Interval [epoch[i], epoch[i + 1]) holding the year; before the first or after the last
      // epoch the nearest interval is extended (linear extrapolation).
      int i = 0;
      while (i + 2 < detail::kIgrfEpochs && year >= c.epoch_year[i + 1]) ++i;
      interval_ = i;
      const double span = c.epoch_year[i + 1] - c.epoch_year[i];
      inverse_span_ = 1.0 / span;
      weight_ = (year - c.epoch_year[i]) * inverse_span_;
    } else {
      wmm_ = model == GeomagModel::kWmm2025 ? &detail::wmm2025_coefficients()
                                            : &detail::wmm2020_coefficients();
      dt_ = year - wmm_->epoch_year;
    }
  }

  int max_degree() const {
    return model_ == GeomagModel::kIgrf14 ? detail::kIgrfMaxDegree : detail::kWmmMaxDegree;
  }

  struct Term {
    double g, h, g_rate, h_rate;
  };

  Term at(int n, int m) const {
    const int k = detail::coefficient_index(n, m);
    if (wmm_ != nullptr) {
      const double gs = wmm_->g_sv_nt_per_year[k], hs = wmm_->h_sv_nt_per_year[k];
      return {wmm_->g_nt[k] + dt_ * gs, wmm_->h_nt[k] + dt_ * hs, gs, hs};
    }
    const detail::IgrfCoefficients& c = detail::igrf14_coefficients();
    const double g0 = c.g_nt[interval_][k], g1 = c.g_nt[interval_ + 1][k];
    const double h0 = c.h_nt[interval_][k], h1 = c.h_nt[interval_ + 1][k];
    return {g0 + weight_ * (g1 - g0), h0 + weight_ * (h1 - h0), (g1 - g0) * inverse_span_,
            (h1 - h0) * inverse_span_};
  }

 private:
  GeomagModel model_;
  const detail::WmmCoefficients* wmm_ = nullptr;
  double dt_ = 0.0;
  int interval_ = 0;
  double weight_ = 0.0;
  double inverse_span_ = 0.0;
};

// Field components in the spherical geocentric frame: north (along -theta), east, down (-r).
struct Spherical {
  double x = 0.0, y = 0.0, z = 0.0;
  double x_rate = 0.0, y_rate = 0.0, z_rate = 0.0;
};

// The sums of the WMM report's equations (10)-(12), with theta the geocentric colatitude,
// t = cos(theta) = sin(latitude'), u = sin(theta) = cos(latitude'). Three Schmidt semi-normalised
// sequences run together for each order m, degree n = m .. N:
//   P_n^m(theta), dP_n^m / dtheta, and Q_n^m = P_n^m / u (m >= 1).
// Q has its own recursion, the same as P's (both are linear in the previous two terms with
// coefficients in t only), started at Q_m^m = P_m^m / u without dividing by u. The east component
// needs P / u; through Q it is finite and exact at the poles, where u = 0 and only m = 1 survives:
// this is the WMM report's special case, without a special branch.
Spherical synthesize(const Coefficients& c, double radius_km, double t, double u,
                     double longitude_rad) {
  const int N = c.max_degree();
  double radial[detail::kIgrfMaxDegree + 1];  // (a / r)^(n + 2)
  const double ratio = kReferenceRadiusKm / radius_km;
  radial[0] = ratio * ratio;
  for (int n = 1; n <= N; ++n) radial[n] = radial[n - 1] * ratio;

  Spherical s;
  double p_mm = 1.0, dp_mm = 0.0, q_mm = 0.0;  // P, dP/dtheta, P/u at n = m
  for (int m = 0; m <= N; ++m) {
    if (m == 1) {
      p_mm = u;
      dp_mm = t;
      q_mm = 1.0;
    } else if (m >= 2) {
      const double k = std::sqrt(static_cast<double>(2 * m - 1) / static_cast<double>(2 * m));
      dp_mm = k * (t * p_mm + u * dp_mm);
      p_mm = k * u * p_mm;
      q_mm = k * u * q_mm;
    }
    const double cos_ml = std::cos(m * longitude_rad);
    const double sin_ml = std::sin(m * longitude_rad);
    double p1 = p_mm, dp1 = dp_mm, q1 = q_mm;  // degree n - 1 after the first step
    double p2 = 0.0, dp2 = 0.0, q2 = 0.0;      // degree n - 2
    for (int n = m; n <= N; ++n) {
      double p = p_mm, dp = dp_mm, q = q_mm;
      if (n > m) {
        const double two_n_1 = static_cast<double>(2 * n - 1);
        const double k = std::sqrt(static_cast<double>(n * n - m * m));
        const double l = std::sqrt(static_cast<double>((n - 1) * (n - 1) - m * m));
        p = (two_n_1 * t * p1 - l * p2) / k;
        dp = (two_n_1 * (t * dp1 - u * p1) - l * dp2) / k;
        q = (two_n_1 * t * q1 - l * q2) / k;
        p2 = p1;
        dp2 = dp1;
        q2 = q1;
        p1 = p;
        dp1 = dp;
        q1 = q;
      }
      if (n == 0) continue;  // no monopole
      const Coefficients::Term a = c.at(n, m);
      const double f = radial[n];
      const double cos_part = a.g * cos_ml + a.h * sin_ml;
      const double cos_rate = a.g_rate * cos_ml + a.h_rate * sin_ml;
      s.x += f * cos_part * dp;
      s.x_rate += f * cos_rate * dp;
      s.z -= (n + 1) * f * cos_part * p;
      s.z_rate -= (n + 1) * f * cos_rate * p;
      if (m > 0) {
        s.y += f * m * (a.g * sin_ml - a.h * cos_ml) * q;
        s.y_rate += f * m * (a.g_rate * sin_ml - a.h_rate * cos_ml) * q;
      }
    }
  }
  return s;
}

// X, Y, Z (and rates) into the derived elements.
void derive(double latitude_deg, double longitude_deg, FieldResult* r) {
  FieldElements& v = r->value;
  FieldElements& d = r->rate_per_year;
  v.h_nt = std::hypot(v.x_nt, v.y_nt);
  v.f_nt = std::hypot(v.h_nt, v.z_nt);
  v.declination_deg = std::atan2(v.y_nt, v.x_nt) * kRadToDeg;
  v.inclination_deg = std::atan2(v.z_nt, v.h_nt) * kRadToDeg;
  const double h2 = v.h_nt * v.h_nt, f2 = v.f_nt * v.f_nt;
  d.h_nt = v.h_nt > 0.0 ? (v.x_nt * d.x_nt + v.y_nt * d.y_nt) / v.h_nt : 0.0;
  d.f_nt = v.f_nt > 0.0 ? (v.x_nt * d.x_nt + v.y_nt * d.y_nt + v.z_nt * d.z_nt) / v.f_nt : 0.0;
  d.declination_deg = h2 > 0.0 ? (v.x_nt * d.y_nt - v.y_nt * d.x_nt) / h2 * kRadToDeg : 0.0;
  d.inclination_deg = f2 > 0.0 ? (v.h_nt * d.z_nt - v.z_nt * d.h_nt) / f2 * kRadToDeg : 0.0;
  if (latitude_deg > kGridVariationLatitudeDeg) {
    v.grid_variation_deg = wrap_180(v.declination_deg - longitude_deg);
    d.grid_variation_deg = d.declination_deg;
  } else if (latitude_deg < -kGridVariationLatitudeDeg) {
    v.grid_variation_deg = wrap_180(v.declination_deg + longitude_deg);
    d.grid_variation_deg = d.declination_deg;
  } else {
    v.grid_variation_deg = std::numeric_limits<double>::quiet_NaN();
    d.grid_variation_deg = std::numeric_limits<double>::quiet_NaN();
  }
}

bool is_leap(int year) {
  return (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
}

int days_in_month(int year, int month) {
  constexpr int kDays[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
  return month == 2 && is_leap(year) ? 29 : kDays[month - 1];
}

}  // namespace

ModelValidity model_validity(GeomagModel model) {
  switch (model) {
    case GeomagModel::kWmm2025:
      return {detail::wmm2025_coefficients().epoch_year,
              detail::wmm2025_coefficients().epoch_year + 5.0};
    case GeomagModel::kWmm2020:
      return {detail::wmm2020_coefficients().epoch_year,
              detail::wmm2020_coefficients().epoch_year + 5.0};
    case GeomagModel::kIgrf14:
      break;
  }
  const detail::IgrfCoefficients& c = detail::igrf14_coefficients();
  return {c.epoch_year[0], c.epoch_year[detail::kIgrfEpochs - 1]};
}

const char* model_name(GeomagModel model) {
  switch (model) {
    case GeomagModel::kWmm2025:
      return detail::wmm2025_coefficients().name;
    case GeomagModel::kWmm2020:
      return detail::wmm2020_coefficients().name;
    case GeomagModel::kIgrf14:
      break;
  }
  return "IGRF-14";
}

int model_max_degree(GeomagModel model) {
  return model == GeomagModel::kIgrf14 ? detail::kIgrfMaxDegree : detail::kWmmMaxDegree;
}

GeocentricPoint geodetic_to_geocentric(const GeodeticPoint& point) {
  const double lat = point.latitude_deg * kDegToRad;
  const double sin_lat = std::sin(lat), cos_lat = std::cos(lat);
  // Prime-vertical radius of curvature.
  const double n = kWgs84SemiMajorKm / std::sqrt(1.0 - kWgs84E2 * sin_lat * sin_lat);
  const double p = (n + point.height_km) * cos_lat;                     // distance from the axis
  const double z = (n * (1.0 - kWgs84E2) + point.height_km) * sin_lat;  // above the equator
  return {std::hypot(p, z), std::atan2(z, p) * kRadToDeg, point.longitude_deg};
}

GeomagStatus evaluate_field(GeomagModel model, const GeodeticPoint& point, double year,
                            FieldResult* result) {
  if (result == nullptr) return GeomagStatus::kBadInput;
  if (!std::isfinite(point.latitude_deg) || std::fabs(point.latitude_deg) > 90.0) {
    return GeomagStatus::kBadLatitude;
  }
  if (!std::isfinite(point.longitude_deg) || !std::isfinite(point.height_km) ||
      !std::isfinite(year) || point.height_km < kLowestHeightKm) {
    return GeomagStatus::kBadInput;
  }
  const GeocentricPoint gc = geodetic_to_geocentric(point);
  const double lat_c = gc.latitude_deg * kDegToRad;
  const Spherical s = synthesize(Coefficients(model, year), gc.radius_km, std::sin(lat_c),
                                 std::cos(lat_c), point.longitude_deg * kDegToRad);

  // Rotate from the geocentric to the geodetic north-down plane (the report's equation (17)).
  const double psi = lat_c - point.latitude_deg * kDegToRad;
  const double cp = std::cos(psi), sp = std::sin(psi);
  FieldResult r;
  r.value.x_nt = s.x * cp - s.z * sp;
  r.value.y_nt = s.y;
  r.value.z_nt = s.x * sp + s.z * cp;
  r.rate_per_year.x_nt = s.x_rate * cp - s.z_rate * sp;
  r.rate_per_year.y_nt = s.y_rate;
  r.rate_per_year.z_nt = s.x_rate * sp + s.z_rate * cp;
  derive(point.latitude_deg, point.longitude_deg, &r);
  *result = r;

  const ModelValidity v = model_validity(model);
  return year < v.first_year || year > v.last_year ? GeomagStatus::kOutsideValidity
                                                   : GeomagStatus::kOk;
}

bool is_valid_date(int year, int month, int day) {
  if (year < 1 || year > 9999 || month < 1 || month > 12 || day < 1) return false;
  return day <= days_in_month(year, month);
}

double decimal_year(int year, int month, int day) {
  if (!is_valid_date(year, month, day)) return std::numeric_limits<double>::quiet_NaN();
  int day_of_year = day;
  for (int m = 1; m < month; ++m) day_of_year += days_in_month(year, m);
  const int days = is_leap(year) ? 366 : 365;
  return year + static_cast<double>(day_of_year - 1) / days;
}

}  // namespace magcal::core
