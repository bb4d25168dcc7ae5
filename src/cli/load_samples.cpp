#include "load_samples.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <fstream>
#include <limits>

namespace magcal::cli {

LoadedSamples load_samples(const std::string& path, const io::ReaderOptions& options) {
  io::SampleReader reader(path, options);
  LoadedSamples out;
  reader.read_all(&out.mag, &out.accel, &out.lines);
  out.info = reader.info();
  out.name = reader.name();
  return out;
}

namespace {

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '"'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '"' || s.back() == '\r'))
    s.remove_suffix(1);
  return s;
}

// Field `column` of a line, split as the reader splits it (docs/formats.md): runs of blanks for
// ' ', otherwise the separator outside double quotes.
std::string_view field(std::string_view line, char separator, std::size_t column) {
  std::size_t index = 0, i = 0;
  if (separator == ' ') {
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t' || line[i] == '\r')) ++i;
      if (i == line.size()) break;
      const std::size_t start = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t' && line[i] != '\r') ++i;
      if (index++ == column) return line.substr(start, i - start);
    }
    return {};
  }
  std::size_t start = 0;
  bool quoted = false;
  for (; i <= line.size(); ++i) {
    if (i < line.size() && line[i] == '"') quoted = !quoted;
    if (i == line.size() || (!quoted && line[i] == separator)) {
      if (index++ == column) return trim(line.substr(start, i - start));
      start = i + 1;
    }
  }
  return {};
}

}  // namespace

std::optional<std::size_t> find_column(const io::ReaderInfo& info,
                                       std::initializer_list<std::string_view> names) {
  if (!info.has_header) return std::nullopt;
  for (const auto name : names)
    for (std::size_t i = 0; i < info.header.size(); ++i)
      if (iequals(info.header[i], name)) return i;
  return std::nullopt;
}

std::optional<std::vector<double>> read_column(const std::string& path, const io::ReaderInfo& info,
                                               std::span<const std::size_t> lines,
                                               std::size_t column) {
  if (path == "-") return std::nullopt;
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::vector<double> out(lines.size(), std::numeric_limits<double>::quiet_NaN());
  std::string text;
  std::size_t line_no = 0, k = 0;
  while (k < lines.size() && std::getline(in, text)) {
    ++line_no;
    if (line_no != lines[k]) continue;
    std::string_view f = field(text, info.separator, column);
    if (!f.empty() && f.front() == '+') f.remove_prefix(1);
    double v = 0;
    const auto [end, ec] = std::from_chars(f.data(), f.data() + f.size(), v);
    if (ec == std::errc() && end == f.data() + f.size() && !f.empty()) out[k] = v;
    ++k;
  }
  return out;
}

}  // namespace magcal::cli
