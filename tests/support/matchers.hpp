// Comparisons the tests share: counting a string in a program's output, angles modulo 360 degrees.
#pragma once

#include <cmath>
#include <cstddef>
#include <string>

namespace magcal::test {

/// How often `what` occurs in `text` (overlapping occurrences count).
inline std::size_t count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t pos = text.find(what); pos != std::string::npos; pos = text.find(what, pos + 1))
    ++n;
  return n;
}

/// a - b in degrees, wrapped to [-180, 180]: 0 when two headings agree, whatever their turns.
inline double angle_diff_deg(double a, double b) {
  return std::remainder(a - b, 360.0);
}

}  // namespace magcal::test
