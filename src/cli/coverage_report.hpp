// Coverage of the sphere of directions, in words and as a small terminal map.
#pragma once

#include <string>
#include <vector>

#include "magcal/core/coverage.hpp"

namespace magcal::cli {

/// Six rows, +z cap at the top, one character per cell: '#' reached, '.' missing. Each band is
/// centred; azimuth runs left to right from +x through +y.
std::string coverage_map_text(const core::CoverageMap& map, const std::string& indent);

/// One sentence per sensor axis direction (+X ... -Z) around which fewer than half of the cells
/// within 50 degrees are reached, saying how to turn the device.
std::vector<std::string> missing_directions(const core::CoverageMap& map);

}  // namespace magcal::cli
