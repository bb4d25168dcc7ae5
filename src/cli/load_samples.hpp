// Reading a sample file into memory with what a report needs beyond the magnetometer triad: the
// accelerometer (when the file has one), each sample's input line, and extra numeric columns by
// header name (a time column, a truth heading column).
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <initializer_list>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/io/sample_reader.hpp"

namespace magcal::cli {

struct LoadedSamples {
  std::vector<Eigen::Vector3d> mag;    ///< options.axes applied, input units
  std::vector<Eigen::Vector3d> accel;  ///< one per sample when info.has_accel, else empty
  std::vector<std::size_t> lines;      ///< 1-based input line of each sample
  io::ReaderInfo info;
  std::string name;  ///< the input as messages name it ("<stdin>" for standard input)
};

/// Reads every row of `path` ("-" = standard input). Throws io::InputError for bad input and
/// std::invalid_argument for malformed options, as io::SampleReader does.
LoadedSamples load_samples(const std::string& path, const io::ReaderOptions& options);

/// 0-based index of the first header field equal (case-insensitively, as written) to one of
/// `names`, tried in order; nullopt without a header or a match.
std::optional<std::size_t> find_column(const io::ReaderInfo& info,
                                       std::initializer_list<std::string_view> names);

/// The numbers in 0-based column `column` of the given input lines (1-based, increasing), read
/// again from the file at `path` with the separator the reader found. A field that is not a
/// number gives NaN. Standard input cannot be read twice: returns nullopt for "-", as it does
/// when the file cannot be opened again.
std::optional<std::vector<double>> read_column(const std::string& path, const io::ReaderInfo& info,
                                               std::span<const std::size_t> lines,
                                               std::size_t column);

}  // namespace magcal::cli
