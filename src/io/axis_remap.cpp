// AxisRemap: parsing "x,-y,-z", printing it back.
#include "magcal/io/axis_remap.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <stdexcept>

#include "text_fields.hpp"

namespace magcal::io {

AxisRemap AxisRemap::parse(std::string_view spec) {
  const auto fail = [&] {
    return std::invalid_argument(fmt::format(
        "expected three items like x,-y,-z each naming x, y or z once, found '{}'", spec));
  };
  AxisRemap r;
  std::array<bool, 3> used{false, false, false};
  std::size_t count = 0, b = 0;
  for (;;) {
    const std::size_t e = std::min(spec.find(',', b), spec.size());
    std::string_view item = detail::trim(spec.substr(b, e - b));
    if (count >= 3 || item.empty()) throw fail();
    int sign = 1;
    if (item.front() == '-' || item.front() == '+') {
      sign = item.front() == '-' ? -1 : 1;
      item = detail::trim(item.substr(1));
    }
    if (item.size() != 1) throw fail();
    const char c = detail::lower(item[0]);
    if (c < 'x' || c > 'z' || used[c - 'x']) throw fail();
    used[c - 'x'] = true;
    r.source[count] = c - 'x';
    r.sign[count] = sign;
    ++count;
    if (e == spec.size()) break;
    b = e + 1;
  }
  if (count != 3) throw fail();
  return r;
}

bool AxisRemap::is_identity() const {
  return source == std::array<int, 3>{0, 1, 2} && sign == std::array<int, 3>{1, 1, 1};
}

std::string AxisRemap::to_string() const {
  std::string s;
  for (int i = 0; i < 3; ++i) {
    if (i) s += ',';
    if (sign[i] < 0) s += '-';
    s += static_cast<char>('x' + source[i]);
  }
  return s;
}

}  // namespace magcal::io
