// Compiled only into the strict (-fno-exceptions -fno-rtti -Werror) object library: includes every
// public core header so that each of them, not only the sources, is held to the firmware contract.
#include "magcal/core/alignment.hpp"
#include "magcal/core/calibration.hpp"
#include "magcal/core/calibrator.hpp"
#include "magcal/core/circle_fit.hpp"
#include "magcal/core/coverage.hpp"
#include "magcal/core/crb.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/geomag.hpp"
#include "magcal/core/geometry.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/normalization.hpp"
#include "magcal/core/orientation_filter.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/core/robust_scale.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/core/types.hpp"

namespace magcal::core {
template struct Calibration<float>;
template struct Calibration<double>;
template class ResidualAccumulator<float>;
template class ResidualAccumulator<double>;
template struct Normalization<float>;
template struct Normalization<double>;
template SampleGeometry sample_geometry<float>(std::span<const Vector3<float>>);
template float geometric_residual<float>(const Calibration<float>&, const Vector3<float>&);
template double robust_sigma<float>(std::span<const Vector3<float>>, const Calibration<float>&);
template void CoverageMap::update<float>(const Vector3<float>&);
template Heading tilt_compensated_heading<float>(const Vector3<float>&, const Vector3<float>&,
                                                 TiltMethod);
template Heading level_heading<float>(const Vector3<float>&);
template bool gravity_plausible<float>(const Vector3<float>&);
}  // namespace magcal::core
