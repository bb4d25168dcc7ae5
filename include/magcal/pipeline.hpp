// magcal/pipeline.hpp - the calibration pipeline of the desktop tier: typed options,
// pipeline::calibrate() and its one Outcome, the record and report built from it. Link
// magcal::pipeline (it brings magcal::io and magcal::core).
#pragma once

#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/options.hpp"
#include "magcal/pipeline/outcome.hpp"
#include "magcal/pipeline/record.hpp"
