// Place, date and model options shared by `field`, `fit` and `heading`, and their evaluation.
#pragma once

#include <map>
#include <string>

#include "magcal/core/geomag.hpp"

namespace magcal::cli {

/// "wmm2025", "wmm2020", "igrf14".
const std::map<std::string, core::GeomagModel>& geomag_models();

/// YYYY-MM-DD (a real calendar date), or a decimal year such as 2027.5 as the WMM tables use.
/// NaN when the text is neither.
double parse_date(const std::string& s);

/// "LAT,LON[,ALT_KM]" in degrees and km. Throws std::invalid_argument with a clear message.
core::GeodeticPoint parse_location(const std::string& s);

/// The main field at a place and date, for `command`'s messages. Throws std::invalid_argument for
/// a bad date, latitude or position; prints a warning to standard error when the date is outside
/// the model's validity.
core::FieldResult local_field(const std::string& command, const core::GeodeticPoint& where,
                              const std::string& date, const std::string& model);

}  // namespace magcal::cli
