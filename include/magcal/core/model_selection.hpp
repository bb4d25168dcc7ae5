// magcal/core/model_selection.hpp - `ml --model auto`: the smallest model the data supports.
//
// The three ML models are nested (offset, 4 parameters; diagonal, 6; full, 9). Each is fitted and
// scored by the Bayesian information criterion of its Gaussian residuals,
//     BIC = N ln(RSS / N) + k ln N,      RSS = sum_i r_i^2  (the ML fit's geometric residuals),
// and the model with the lowest BIC is chosen: a larger model must lower the residual variance by a
// factor exp(-(dk ln N) / N) to be preferred, so extra parameters are paid for in evidence. RSS / N
// is floored at (1e-12 F)^2 so that noise-free data (RSS = 0 to rounding) picks the smallest exact
// model. The full model starts from the ellipsoid fit (fit_ml), the diagonal and offset ones from
// the full result projected onto them (its diagonal; cbrt(det W) I), so the three fits cost little
// more than one.
#pragma once

#include <array>
#include <span>

#include "magcal/core/ml_fit.hpp"

namespace magcal::core {

template <typename Scalar>
struct ModelSelection {
  /// The chosen model's calibration (best().calibration); the default calibration when !ok.
  Calibration<Scalar> calibration;
  /// The chosen fit's status when a model could be fitted (usable(status) == ok); otherwise the
  /// status of the full model's failed fit, the largest model's reason.
  FitStatus status = FitStatus::kTooFewSamples;
  /// The chosen fit's stop_reason (best().stop_reason); the full fit's when none could be fitted.
  StopReason stop_reason = StopReason::kNotRun;
  std::array<MlFitSummary<Scalar>, 3> fits;  ///< indexed by ModelKind: offset, diagonal, full
  std::array<double, 3> bic{};               ///< +inf for a model whose fit failed
  ModelKind chosen = ModelKind::kFull;       ///< lowest BIC; meaningful only when ok
  bool ok = false;  ///< false when no model could be fitted (fits[..].status say why)

  /// The chosen model's fit.
  const MlFitSummary<Scalar>& best() const { return fits[static_cast<int>(chosen)]; }
};

/// Fits the three ML models; options.model is ignored.
template <typename Scalar>
ModelSelection<Scalar> fit_ml_auto(std::span<const Vector3<Scalar>> samples,
                                   const MlFitOptions<Scalar>& options = {});

extern template ModelSelection<float> fit_ml_auto(std::span<const Vector3<float>>,
                                                  const MlFitOptions<float>&);
extern template ModelSelection<double> fit_ml_auto(std::span<const Vector3<double>>,
                                                   const MlFitOptions<double>&);

}  // namespace magcal::core
