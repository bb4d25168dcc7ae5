// magcal/io.hpp - every header of magcal::io, the desktop tier's readers and writers: sample
// files, the calibration JSON, atomic outputs, the HTML report, the simulator. Link magcal::io.
// The calibration pipeline (fit, gate, quality, verdict) is magcal/pipeline.hpp.
#pragma once

#include "magcal/io/atomic_file.hpp"
#include "magcal/io/axis_remap.hpp"
#include "magcal/io/bounded_samples.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/html_report.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/io/simulate.hpp"
#include "magcal/io/svg_plot.hpp"
#include "magcal/io/thread_runner.hpp"
