// Uses both installed tiers: parses a calibration JSON and applies it.
#include <cstdio>

#include "magcal/core/calibration.hpp"
#include "magcal/io/calibration_json.hpp"

int main() {
  const auto rec = magcal::io::parse_calibration(
      R"({"format": "magcal-calibration", "version": 1, "model": "offset", "method": "minmax",
          "hard_iron": [1, 2, 3], "soft_iron": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
          "field_strength": 2})",
      "inline");
  const auto m = rec.calibration.apply(Eigen::Vector3d(3, 2, 3));
  std::printf("%g\n", m.norm());
  return m.norm() == 2.0 ? 0 : 1;
}
