// magcal field: the Earth's main field (WMM2025, WMM2020, IGRF-14) at a place and date.
#include <fmt/format.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <system_error>

#include "commands.hpp"
#include "geomag_options.hpp"
#include "magcal/core/geomag.hpp"

namespace magcal::cli {
namespace {

namespace core = magcal::core;

struct FieldArgs {
  double latitude_deg = 0.0;
  double longitude_deg = 0.0;
  double height_km = 0.0;
  std::string date;
  std::string model = "wmm2025";
  bool json = false;
};

nlohmann::json elements_json(const core::FieldElements& e) {
  nlohmann::json j;
  j["x_nt"] = e.x_nt;
  j["y_nt"] = e.y_nt;
  j["z_nt"] = e.z_nt;
  j["h_nt"] = e.h_nt;
  j["f_nt"] = e.f_nt;
  j["declination_deg"] = e.declination_deg;
  j["inclination_deg"] = e.inclination_deg;
  // null where it is not defined (|latitude| <= 55 deg)
  j["grid_variation_deg"] = std::isnan(e.grid_variation_deg) ? nlohmann::json(nullptr)
                                                             : nlohmann::json(e.grid_variation_deg);
  return j;
}

int run_field(const FieldArgs& a) {
  const core::GeomagModel model = geomag_models().at(a.model);
  const double year = parse_date(a.date);
  if (std::isnan(year)) {
    fmt::print(stderr,
               "magcal field: error: --date '{}' is not a date: expected YYYY-MM-DD (a real "
               "calendar day, e.g. 2025-06-30) or a decimal year (e.g. 2027.5)\n",
               a.date);
    return kExitUsage;
  }
  core::FieldResult r;
  const core::GeodeticPoint point{a.latitude_deg, a.longitude_deg, a.height_km};
  const core::GeomagStatus status = core::evaluate_field(model, point, year, &r);
  const core::ModelValidity v = core::model_validity(model);
  switch (status) {
    case core::GeomagStatus::kBadLatitude:
      fmt::print(stderr,
                 "magcal field: error: --lat {}: the latitude must be a number of degrees within "
                 "[-90, 90] (positive north)\n",
                 a.latitude_deg);
      return kExitUsage;
    case core::GeomagStatus::kBadInput:
      fmt::print(stderr,
                 "magcal field: error: --lon {} / --alt-km {}: expected finite numbers, the "
                 "height above the WGS-84 ellipsoid in km (the model is specified from -1 to "
                 "850 km)\n",
                 a.longitude_deg, a.height_km);
      return kExitUsage;
    case core::GeomagStatus::kOutsideValidity:
      fmt::print(stderr,
                 "magcal field: warning: {:.3f} is outside {}'s validity ({:.1f} to {:.1f}); the "
                 "secular variation is extrapolated and the values are less accurate\n",
                 year, core::model_name(model), v.first_year, v.last_year);
      break;
    case core::GeomagStatus::kOk:
      break;
  }
  if (a.json) {
    nlohmann::json j;
    j["model"] = a.model;
    j["model_name"] = core::model_name(model);
    j["decimal_year"] = year;
    j["latitude_deg"] = a.latitude_deg;
    j["longitude_deg"] = a.longitude_deg;
    j["height_km"] = a.height_km;
    j["within_validity"] = status == core::GeomagStatus::kOk;
    j["field"] = elements_json(r.value);
    j["rate_per_year"] = elements_json(r.rate_per_year);
    fmt::print("{}\n", j.dump(2));
    return kExitOk;
  }
  const core::FieldElements& f = r.value;
  const core::FieldElements& d = r.rate_per_year;
  fmt::print("model           {} (valid {:.1f} to {:.1f})\n", core::model_name(model), v.first_year,
             v.last_year);
  fmt::print("date            {} (decimal year {:.4f})\n", a.date, year);
  fmt::print("position        lat {} deg, lon {} deg, height {} km (WGS-84)\n", a.latitude_deg,
             a.longitude_deg, a.height_km);
  fmt::print("                {:>12}   {:>10}\n", "value", "per year");
  fmt::print("X north         {:12.1f}   {:10.1f}   nT\n", f.x_nt, d.x_nt);
  fmt::print("Y east          {:12.1f}   {:10.1f}   nT\n", f.y_nt, d.y_nt);
  fmt::print("Z down          {:12.1f}   {:10.1f}   nT\n", f.z_nt, d.z_nt);
  fmt::print("H horizontal    {:12.1f}   {:10.1f}   nT\n", f.h_nt, d.h_nt);
  fmt::print("F total         {:12.1f}   {:10.1f}   nT\n", f.f_nt, d.f_nt);
  fmt::print("D declination   {:12.2f}   {:10.2f}   deg (east of true north)\n", f.declination_deg,
             d.declination_deg);
  fmt::print("I inclination   {:12.2f}   {:10.2f}   deg (positive down)\n", f.inclination_deg,
             d.inclination_deg);
  if (!std::isnan(f.grid_variation_deg)) {
    fmt::print("GV grid var.    {:12.2f}   {:10.2f}   deg (polar grid, |lat| > 55)\n",
               f.grid_variation_deg, d.grid_variation_deg);
  }
  return kExitOk;
}

}  // namespace

void add_field_command(CLI::App& app, int* exit_code) {
  auto args = std::make_shared<FieldArgs>();
  CLI::App* cmd = app.add_subcommand(
      "field",
      "The Earth's main magnetic field at a place and date (World Magnetic Model or IGRF):\n"
      "X north, Y east, Z down, H, F in nT, declination D and inclination I in degrees, the grid\n"
      "variation GV beyond 55 deg latitude, and their yearly rates. Positions are WGS-84.");
  cmd->add_option("--lat", args->latitude_deg, "Geodetic latitude, degrees, positive north")
      ->required();
  cmd->add_option("--lon", args->longitude_deg, "Longitude, degrees, positive east")->required();
  cmd->add_option("--alt-km", args->height_km, "Height above the WGS-84 ellipsoid, km (default 0)");
  cmd->add_option("--date", args->date,
                  "YYYY-MM-DD (00:00 of that day), or a decimal year such as 2027.5")
      ->required();
  cmd->add_option("--model", args->model, "wmm2025 (default), wmm2020 or igrf14")
      ->check(CLI::IsMember({"wmm2025", "wmm2020", "igrf14"}));
  cmd->add_flag("--json", args->json, "Print one JSON object (keys: see docs/geomag.md)");
  cmd->callback([args, exit_code]() { *exit_code = run_field(*args); });
}

}  // namespace magcal::cli
