// Reading a sample file into memory with what a report needs beyond the magnetometer triad: the
// accelerometer (when the file has one), each sample's input line, and extra numeric columns (a
// time column, a truth heading column) read by the reader with the rows.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

struct LoadedSamples {
  std::vector<Eigen::Vector3d> mag;    ///< options.axes applied, input units
  std::vector<Eigen::Vector3d> accel;  ///< one per sample when info.has_accel, else empty
  std::vector<std::size_t> lines;      ///< 1-based input line of each sample
  /// One per requested extra column (info.extra_columns says where each was found), a value per
  /// sample: NaN where the column is absent or its field is not a number.
  std::vector<std::vector<double>> extra;
  io::ReaderInfo info;
  std::string name;  ///< the input as messages name it ("<stdin>" for standard input)
};

/// Reads every row of `path` ("-" = standard input), with the extra columns `extra` (in place
/// of options.extra_columns). Throws io::InputError for bad input and std::invalid_argument for
/// malformed options, as io::SampleReader does.
LoadedSamples load_samples(const std::string& path, io::ReaderOptions options,
                           std::vector<io::ExtraColumn> extra = {});

}  // namespace magcal::cli
