#include "magcal/io/log_samples.hpp"

#include <algorithm>
#include <cstring>
#include <string_view>

namespace magcal::io {

namespace {

constexpr std::size_t kHeadBytes = 4096;

/// A line of `text` begins with `prefix` (at the start, or after a line end).
bool line_begins_with(std::string_view text, std::string_view prefix) {
  for (std::size_t at = 0; at < text.size();) {
    if (text.substr(at, prefix.size()) == prefix) return true;
    const std::size_t nl = text.find('\n', at);
    if (nl == std::string_view::npos) break;
    at = nl + 1;
  }
  return false;
}

}  // namespace

InputFormat detect_format(std::span<const unsigned char> head) {
  head = head.first(std::min(head.size(), kHeadBytes));
  static constexpr unsigned char kUlogMagic[7] = {'U', 'L', 'o', 'g', 0x01, 0x12, 0x35};
  if (head.size() >= sizeof kUlogMagic && std::memcmp(head.data(), kUlogMagic, 7) == 0)
    return InputFormat::kUlog;
  // A DataFlash log begins with its FMT messages: 0xA3 0x95, then message type 128 (FMT).
  if (head.size() >= 3 && head[0] == 0xA3 && head[1] == 0x95 && head[2] == 128)
    return InputFormat::kDataflash;
  const std::string_view text(reinterpret_cast<const char*>(head.data()), head.size());
  if (line_begins_with(text, "Raw:") || line_begins_with(text, "Uni:"))
    return InputFormat::kSerialCapture;
  return InputFormat::kDelimitedText;
}

}  // namespace magcal::io
