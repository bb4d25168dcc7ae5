// The named calibration methods of `magcal fit --method NAME`, run on samples held in memory.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "magcal/core/calibration.hpp"
#include "magcal/core/types.hpp"

namespace magcal::cli {

/// Every method name, in the order `--compare` prints them.
const std::vector<std::string>& method_names();

struct FitSettings {
  std::string model = "auto";            ///< ml only: auto, offset, diagonal, full
  std::optional<double> field_strength;  ///< rescale W so |m_cal| = F
  bool fix_radius = false;               ///< sphere-newton: R fixed at field_strength
  int max_iterations = 0;                ///< 0 = the method's default
  double tolerance = 0;                  ///< step tolerance, 0 = default
  double forgetting_factor = 1.0;        ///< ellipsoid-rls
};

struct MethodRun {
  std::string method;
  core::Calibration<double> calibration;
  core::FitStatus status = core::FitStatus::kTooFewSamples;
  int iterations = 0;
  double fitted_field_strength = 0;  ///< F before any --field-strength rescaling (det W = 1)
  std::string note;                  ///< e.g. why `auto` chose its model
  nlohmann::json extra = nlohmann::json::object();  ///< extra JSON keys (model selection)
};

/// Runs one method. Throws std::invalid_argument for an unknown method or model name.
MethodRun run_method(const std::string& method, std::span<const Eigen::Vector3d> samples,
                     const FitSettings& settings);

/// Why a fit was refused, in words, with what to do next.
std::string refusal_reason(const MethodRun& run, std::size_t samples);

}  // namespace magcal::cli
