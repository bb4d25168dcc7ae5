// Names of the pipeline's options, as the CLI, the JSON and the Python module spell them.
#include "magcal/pipeline/options.hpp"

namespace magcal::pipeline {

const char* to_string(Method m) {
  switch (m) {
    case Method::kMinMax:
      return "minmax";
    case Method::kSphereNewton:
      return "sphere-newton";
    case Method::kEllipsoidRls:
      return "ellipsoid-rls";
    case Method::kEllipsoid:
      return "ellipsoid";
    case Method::kMl:
      return "ml";
  }
  return "ml";
}

std::optional<Method> parse_method(std::string_view name) {
  for (const Method m : kAllMethods)
    if (name == to_string(m)) return m;
  return std::nullopt;
}

const char* to_string(const ModelChoice& m) {
  return m ? core::to_string(*m) : "auto";
}

bool parse_model(std::string_view name, ModelChoice* out) {
  if (name == "auto") {
    out->reset();
    return true;
  }
  for (const auto k : {core::ModelKind::kOffset, core::ModelKind::kDiagonal, core::ModelKind::kFull,
                       core::ModelKind::kOffset2d})
    if (name == core::to_string(k)) {
      *out = k;
      return true;
    }
  return false;
}

std::optional<core::RobustLoss> parse_robust(std::string_view name) {
  for (const auto l : {core::RobustLoss::kAuto, core::RobustLoss::kNone, core::RobustLoss::kHuber,
                       core::RobustLoss::kCauchy})
    if (name == core::to_string(l)) return l;
  return std::nullopt;
}

}  // namespace magcal::pipeline
