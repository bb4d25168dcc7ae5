#include "load_samples.hpp"

#include <utility>

namespace magcal::cli {

LoadedSamples load_samples(const std::string& path, io::ReaderOptions options,
                           std::vector<io::ExtraColumn> extra) {
  options.extra_columns = std::move(extra);
  io::SampleReader reader(path, std::move(options));
  LoadedSamples out;
  reader.read_all(&out.mag, &out.accel, &out.lines, 0, &out.extra);
  out.info = reader.info();
  out.name = reader.name();
  return out;
}

}  // namespace magcal::cli
