// magcal/io/calibration_json.hpp - the calibration file: writing it and reading it back, checked.
//
// The file (version 1; keys in this order when written, more keys allowed):
//
//     {
//       "format": "magcal-calibration",
//       "version": 1,
//       "model": "full",                      // core::to_string(ModelKind): offset|diagonal|full
//       "method": "ml",                       // ml|minmax|sphere-newton|ellipsoid-rls|ellipsoid
//       "hard_iron": [bx, by, bz],            // b, input units, SUBTRACTED: m_cal = W (m_raw - b)
//       "soft_iron": [[w00, w01, w02], [w10, w11, w12], [w20, w21, w22]],   // W, row-major, SPD
//       "field_strength": F,                  // expected |m_cal|, > 0
//       "units": "uT",                        // optional: the input's units, when known
//       "counts_per_gauss": 1090,             // optional, with "units": "counts": the scale
//       "frame": "sensor",                    // optional: the samples' frame, when known
//       "quality": {"samples": N, "rms_residual": r, "rms_residual_percent": p,
//                   "residual_std": s, "residual_std_percent": sp, "residual_max": mx,
//                   "iterations": k, "status": "converged", "coverage_percent": c,
//                   "geometry": {..}, "stop_reason": "step_tolerance", "outliers": {..},
//                   "uncertainty": {..},
//                   "verdict": {"rating": "good", "reasons": [..]}},   // docs/quality.md
//       ...                                   // any further keys (CalibrationRecord::extra)
//     }
//
// Numbers are written in the shortest form that reads back to the identical double.
//
// Loading checks everything a program needs before it applies the calibration:
//   - the text: at most 1 MiB (kMaxCalibrationFileBytes), arrays and objects nested at most 64
//     deep (kMaxCalibrationDepth; checked by a streaming pass before the document is built), no
//     key twice in one object (JSON leaves duplicates undefined; "the last wins" would hide an
//     edit), valid UTF-8 JSON;
//   - the format tag, the version, the model name, b (3 finite numbers), W (3x3 finite, symmetric
//     to 1e-9 of its Frobenius norm, positive definite) and F (finite, > 0);
//   - the magnitudes (calibration_range_problem): |b_i| <= 1e150, 1e-150 <= F <= 1e150, W's
//     eigenvalues within 1e-100 .. 1e100 (det(W) and W^-1 finite), and the raw ellipsoid's
//     semi-axes F / eigenvalue(W) within 1e-150 .. 1e150 and at least 1e-12 of the largest
//     |b_i|, so that applying the calibration to the samples it describes stays finite (squares
//     included) and tells them from b;
//   - the keys magcal itself reads back from `extra`: "sensor" ("magnetometer" or
//     "accelerometer"; missing = magnetometer), "input" (an object) with "input"."axes" (a
//     remap string such as "x,-y,-z"), and "alignment" (a 3x3 rotation, R^T R = I to 1e-6,
//     det > 0).
// "quality" is optional (missing -> the defaults below); "method" and "units" are optional
// strings. Any failure is a CalibrationError whose what() names the file and the key, says what
// was found and what was expected, and what to do.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "magcal/core/calibration.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/io/input_error.hpp"

namespace magcal::io {

/// A calibration file that cannot be read or is not a valid magcal calibration. It is an
/// InputError (what() = "FILE[:LINE:COL]: message"; LINE:COL only for JSON syntax errors, where
/// COL is the 1-based character column), hence also a std::runtime_error.
class CalibrationError : public InputError {
 public:
  /// An error about the file as a whole.
  CalibrationError(std::string file, std::string message)
      : InputError(std::move(file), 0, 0, std::move(message)) {}
  /// An error at a place in the text (1-based line and column).
  CalibrationError(std::string file, std::size_t line, std::size_t column, std::string message)
      : InputError(std::move(file), line, column, std::move(message)) {}
};

/// The "format" tag and the one "version" this magcal reads and writes.
inline constexpr std::string_view kCalibrationFormat = "magcal-calibration";
inline constexpr int kCalibrationVersion = 1;

/// The largest calibration file read (a calibration is about 2 KB).
inline constexpr std::size_t kMaxCalibrationFileBytes = std::size_t{1} << 20;
/// The deepest nesting of arrays and objects read (magcal writes 5 levels).
inline constexpr std::size_t kMaxCalibrationDepth = 64;
/// The magnitudes a calibration holds (see the top of this file): squares and sums of squares
/// of such numbers are normal doubles.
inline constexpr double kMaxCalibrationMagnitude = 1e150;
inline constexpr double kMinCalibrationMagnitude = 1e-150;

/// Which sensor a calibration is for: its "sensor" key (missing = magnetometer).
enum class CalibrationSensor { kMagnetometer, kAccelerometer };

/// The fields of "quality": how well the calibration fits the samples it came from.
struct CalibrationQuality {
  std::size_t samples = 0;
  double rms_residual = 0;          ///< RMS of |m_cal| - F, in the units of F.
  double rms_residual_percent = 0;  ///< rms_residual / F * 100.
  double residual_std = 0;          ///< Standard deviation of |m_cal| - F.
  double residual_std_percent = 0;  ///< residual_std / F * 100.
  double residual_max = 0;          ///< max ||m_cal| - F|.
  int iterations = 0;
  std::string status = "converged";  ///< core::to_string(FitStatus) of the fit.
  /// Share of the 100 equal-area cells of the sphere of directions reached (core/coverage.hpp).
  std::optional<double> coverage_percent;
  /// Further "quality" keys, written after the known ones in this order ("geometry", "outliers",
  /// "uncertainty", "verdict" from magcal fit: docs/quality.md); on load, every unknown key of
  /// "quality" lands here. Must be an object.
  nlohmann::ordered_json extra = nlohmann::ordered_json::object();
};

/// The residual figures of a calibration on its samples as the "quality" block.
inline CalibrationQuality make_quality(const core::ResidualStats<double>& res, int iterations,
                                       std::string status) {
  CalibrationQuality q;
  q.samples = res.samples;
  q.rms_residual = res.rms;
  q.rms_residual_percent = res.rms_percent;
  q.residual_std = res.std_dev;
  q.residual_std_percent = res.std_percent;
  q.residual_max = res.max_abs;
  q.iterations = iterations;
  q.status = std::move(status);
  return q;
}

/// Everything a calibration file holds.
struct CalibrationRecord {
  core::Calibration<double> calibration;
  std::string method;  ///< "ml", "minmax", "sphere-newton", "ellipsoid-rls", "ellipsoid".
  CalibrationQuality quality;
  std::string units;  ///< The input's units if known ("uT", "gauss", ...); "" = unknown (omitted).
  /// With units "counts": the sensor's raw counts per gauss, when known (the datasheet's
  /// sensitivity); nullopt = unknown (omitted). Exports convert counts with it.
  std::optional<double> counts_per_gauss;
  /// The frame the samples (hence b and W) are in, when known: "sensor" (the chip's axes, before
  /// any autopilot orientation parameter), "ardupilot-body" (after COMPASS_ORIENT and
  /// AHRS_ORIENTATION); "" = unknown (omitted). magcal/io/exports.hpp converts between them.
  std::string frame;
  /// Further top-level keys (e.g. "model_selection", "input"), written as they are after the
  /// known keys; on load, every unknown top-level key lands here. Keys that collide with the
  /// known ones are ignored when writing. Must be a JSON object.
  nlohmann::json extra = nlohmann::json::object();
};

/// The record as a JSON object (nlohmann::json sorts keys; to_json_string keeps the file order).
nlohmann::json to_json(const CalibrationRecord& record);

/// The record as the text of a calibration file, keys in the order documented above.
/// pretty: 2-space indent, arrays of numbers on one line, soft_iron one row per line, and a
/// final newline. Otherwise one compact line without a newline.
/// A non-finite number (NaN, inf) is written as null, which load_calibration rejects.
std::string to_json_string(const CalibrationRecord& record, bool pretty = true);

/// "" when the magnitudes of `c` are within the bounds above (and finite), else what is out of
/// range, naming the file's key ("hard_iron", "soft_iron", "field_strength"). The loader refuses
/// such a file; the pipeline refuses to produce one.
std::string calibration_range_problem(const core::Calibration<double>& c);

/// The sensor a record is for, from its "sensor" key (records from parse_calibration are
/// checked; any other value reads as the magnetometer).
CalibrationSensor sensor_of(const CalibrationRecord& record);

/// Parses and checks the text of a calibration file; `display_name` names it in messages.
/// Throws CalibrationError.
CalibrationRecord parse_calibration(std::string_view text, const std::string& display_name);

/// Reads and checks the calibration file at `path` ("-" reads standard input, named "<stdin>").
/// A file over kMaxCalibrationFileBytes is refused before it is read in full. The calibration
/// must be for `expected` (its "sensor" key): apply, heading and report use the magnetometer's.
/// Throws CalibrationError, also when the file cannot be read (with the system's reason).
CalibrationRecord load_calibration(const std::string& path,
                                   CalibrationSensor expected = CalibrationSensor::kMagnetometer);

}  // namespace magcal::io
