// The named calibration methods of `magcal fit --method NAME`, run on samples held in memory.
#pragma once

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "magcal/core/calibration.hpp"
#include "magcal/core/circle_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/types.hpp"

namespace magcal::cli {

/// Every method name, in the order `--compare` prints them.
const std::vector<std::string>& method_names();

struct FitSettings {
  std::string model = "auto";            ///< ml only: auto, offset, diagonal, full, offset-2d
  std::string robust = "auto";           ///< ml only: auto, none, huber, cauchy (core::RobustLoss)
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
  // ml only:
  std::optional<core::MlUncertainty<double>> uncertainty;
  core::RobustLoss loss = core::RobustLoss::kNone;
  double loss_scale = 0;           ///< robust sigma, input units
  double rejection_threshold = 0;  ///< |geometric residual| above this is rejected; 0 = none
  // model offset-2d only:
  std::optional<core::CircleFitSummary<double>> circle;
};

/// The streaming methods (minmax, ellipsoid-rls), updated one sample at a time: `magcal fit` feeds
/// them every row while reading, so that they see the whole stream even when --max-samples keeps
/// only a selection of it in memory. For any other method active() is false.
class StreamingFit {
 public:
  StreamingFit(const std::string& method, const FitSettings& settings);
  bool active() const { return active_; }
  void update(const Eigen::Vector3d& x);
  /// The run as run_method() would return it on the same samples.
  MethodRun result() const;

 private:
  std::string method_;
  FitSettings settings_;
  bool active_ = false;
  core::MinMaxCalibrator<double> minmax_;
  core::EllipsoidRls<double> rls_;
};

/// Runs one method. Throws std::invalid_argument for an unknown method or model name.
MethodRun run_method(const std::string& method, std::span<const Eigen::Vector3d> samples,
                     const FitSettings& settings);

/// Why a fit was refused, in words, with what to do next.
std::string refusal_reason(const MethodRun& run, std::size_t samples);

}  // namespace magcal::cli
