// magcal/core.hpp - every header of magcal::core, the firmware tier (fixed-size Eigen, no heap in
// streaming paths, no exceptions, no I/O). Link magcal::core; it needs only Eigen.
#pragma once

#include "magcal/core/alignment.hpp"
#include "magcal/core/calibration.hpp"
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
#include "magcal/core/residuals.hpp"
#include "magcal/core/robust_scale.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/core/task_runner.hpp"
#include "magcal/core/types.hpp"
