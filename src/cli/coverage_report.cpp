#include "coverage_report.hpp"

#include <fmt/format.h>

#include <cmath>

namespace magcal::cli {

std::string coverage_map_text(const core::CoverageMap& map, const std::string& indent) {
  std::string out;
  int cell = 0;
  const int width = core::CoverageMap::kBandCells[2];
  for (int b = 0; b < core::CoverageMap::kBands; ++b) {
    const int cells = core::CoverageMap::kBandCells[static_cast<std::size_t>(b)];
    std::string row(static_cast<std::size_t>((width - cells) / 2), ' ');
    for (int i = 0; i < cells; ++i, ++cell) row += map.covered(cell) ? '#' : '.';
    out += fmt::format("{}{}   {}\n", indent, fmt::format("{:<{}}", row, width),
                       b == 0                               ? "+Z"
                       : b == core::CoverageMap::kBands - 1 ? "-Z"
                                                            : "");
  }
  return out;
}

std::vector<std::string> missing_directions(const core::CoverageMap& map) {
  static const char* names[6] = {"+X", "-X", "+Y", "-Y", "+Z", "-Z"};
  std::vector<std::string> out;
  for (int a = 0; a < 6; ++a) {
    Eigen::Vector3d axis = Eigen::Vector3d::Zero();
    axis(a / 2) = a % 2 == 0 ? 1.0 : -1.0;
    int near = 0, reached = 0;
    for (int c = 0; c < core::CoverageMap::kCells; ++c) {
      if (core::CoverageMap::centre_of(c).dot(axis) < std::cos(50.0 * M_PI / 180.0)) continue;
      ++near;
      reached += map.covered(c) ? 1 : 0;
    }
    if (near > 0 && 2 * reached < near)
      out.push_back(fmt::format(
          "few samples with the field along the sensor's {0} axis ({1} of {2} cells around it): "
          "turn the device so that its {0} axis points along the field (down and towards "
          "magnetic north; straight down near the poles)",
          names[a], reached, near));
  }
  return out;
}

}  // namespace magcal::cli
