#include "magcal/core/model_selection.hpp"

#include <cmath>
#include <limits>

#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/sphere_fit.hpp"

namespace magcal::core {

template <typename Scalar>
ModelSelection<Scalar> fit_ml_auto(std::span<const Vector3<Scalar>> samples,
                                   const MlFitOptions<Scalar>& options) {
  ModelSelection<Scalar> sel;
  MlFitOptions<Scalar> o = options;

  o.model = ModelKind::kFull;
  auto& full = sel.fits[static_cast<int>(ModelKind::kFull)];
  full = fit_ml(samples, o);

  o.model = ModelKind::kDiagonal;
  auto& diag = sel.fits[static_cast<int>(ModelKind::kDiagonal)];
  diag = usable(full.status) ? refine_ml(samples, full.calibration, o) : fit_ml(samples, o);

  o.model = ModelKind::kOffset;
  auto& offset = sel.fits[static_cast<int>(ModelKind::kOffset)];
  offset = usable(full.status) ? refine_ml(samples, full.calibration, o) : fit_ml(samples, o);

  const double n = static_cast<double>(samples.size());
  double best = std::numeric_limits<double>::infinity();
  for (int m = 0; m < 3; ++m) {
    const auto& f = sel.fits[m];
    sel.bic[m] = std::numeric_limits<double>::infinity();
    if (!usable(f.status)) continue;
    const double field = static_cast<double>(f.calibration.field_strength);
    const double floor = 1e-24 * field * field;
    const double mse = std::max(2.0 * static_cast<double>(f.final_cost) / n, floor);
    sel.bic[m] = n * std::log(mse) + parameter_count(static_cast<ModelKind>(m)) * std::log(n);
    if (sel.bic[m] < best) {  // strict: ties go to the smaller model, visited first
      best = sel.bic[m];
      sel.chosen = static_cast<ModelKind>(m);
      sel.ok = true;
    }
  }
  // When no model could be fitted, chosen stays kFull: the full fit's failure is reported.
  const MlFitSummary<Scalar>& reported = sel.best();
  sel.status = reported.status;
  sel.stop_reason = reported.stop_reason;
  if (sel.ok) sel.calibration = reported.calibration;
  return sel;
}

template ModelSelection<float> fit_ml_auto(std::span<const Vector3<float>>,
                                           const MlFitOptions<float>&);
template ModelSelection<double> fit_ml_auto(std::span<const Vector3<double>>,
                                            const MlFitOptions<double>&);

}  // namespace magcal::core
