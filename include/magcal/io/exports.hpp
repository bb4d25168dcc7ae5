// magcal/io/exports.hpp - a calibration in the form another program loads: ArduPilot and PX4
// parameter files, MotionCal's packet, a C or Arduino header, or magcal's own JSON.
//
// Each target's formula, frame and units (docs/formats.md, "Exports"), with magcal's
// m_cal = W (m_raw - b) for samples in the calibration's units u, and k the target's units per u:
//
//   ardupilot  field_mG = M * (s * (raw_mG + OFS)), M = [DIA_X ODI_X ODI_Y; ODI_X DIA_Y ODI_Z;
//              ODI_Y ODI_Z DIA_Z], s = COMPASS_SCALE, in the body frame (after COMPASS_ORIENT /
//              AHRS_ORIENTATION). Exported: OFS = -k b (mGauss), M = W / s, s = 1 unless W's
//              entries are outside ArduPilot's limits and a scale within its own limits brings
//              them inside (then s = cbrt(det W)). The output is k m_cal.
//   px4        field_G = S (raw_G - OFF), S = [XSCALE XODIAG YODIAG; XODIAG YSCALE ZODIAG;
//              YODIAG ZODIAG ZSCALE], in the sensor frame (before CAL_MAGn_ROT rotates it).
//              Exported: OFF = k b (gauss), S = W. The output is k m_cal.
//   motioncal  the 68-byte packet (magcal/io/motioncal_packet.hpp): V = k b, B = k F (uT),
//              invW = W; the receiver computes W (raw_uT - V) = k m_cal.
//   c          a C99 header: b, W, F in the calibration's units (k = 1) and magcal_apply().
//   arduino    the same header with b and F in uT (Adafruit's unified sensors report uT).
//   json       the calibration file, with any units and frame declared (ExportOptions) recorded.
//
// Units: the calibration's "units" (or ExportOptions::units when it records none); "counts"
// needs counts_per_gauss. A target in physical units refuses a calibration without them
// (ExportRefused, saying what to pass). Frames: ardupilot's parameters apply in
// "ardupilot-body", px4's in "sensor" (magcal/io/frames.hpp); a calibration in the other one is
// rotated with ExportOptions::orientation, and refused without it. A calibration whose frame is
// unknown is exported as it is, with a note saying which frame the target assumes.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "magcal/io/calibration_json.hpp"

namespace magcal::io {

enum class ExportFormat { kArdupilot, kPx4, kMotionCal, kC, kArduino, kJson };

/// "ardupilot", "px4", "motioncal", "c", "arduino", "json".
const char* to_string(ExportFormat f);
/// The format named `name` (as to_string), or nullopt.
std::optional<ExportFormat> parse_export_format(std::string_view name);

/// Gauss per unit of `units` (nT, uT, mT, T, gauss, mG; counts: 1 / counts_per_gauss when
/// given); nullopt for an unknown name, "", or counts without a scale.
std::optional<double> gauss_per_unit(std::string_view units,
                                     std::optional<double> counts_per_gauss);

struct ExportOptions {
  ExportFormat format = ExportFormat::kJson;
  /// ArduPilot's compass instance 1..3 (COMPASS_OFS_X, COMPASS_OFS2_X, ...; default 1), PX4's
  /// calibration slot 0..3 (CAL_MAG0_XOFF, ...; default 0). nullopt = the default.
  std::optional<int> instance;
  /// The calibration's input units when it records none ("" = not declared).
  std::string units;
  std::optional<double> counts_per_gauss;  ///< when the calibration records none
  /// The calibration's frame when it records none ("" = not declared; io/frames.hpp names).
  std::string frame;
  /// R with v_ardupilot_body = R v_sensor (ArduPilot's COMPASS_ORIENT / AHRS_ORIENTATION),
  /// for moving the calibration between the two frames.
  std::optional<Eigen::Matrix3d> orientation;
  bool hex = false;         ///< motioncal: the packet as hex text instead of the 68 bytes
  std::string source_name;  ///< the calibration file, named in the output's comments
};

/// The export is impossible without something the calibration does not record (units, a
/// scale, the orientation) or is contradicted by the options: what() says what to pass.
class ExportRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct ExportResult {
  std::string contents;  ///< the file: text, or the packet's bytes
  bool binary = false;   ///< contents is not text (the motioncal packet without hex)
  /// Plain-language warnings (a limit of the target exceeded, a poor verdict) and notes (what
  /// frame or units were assumed), each a whole sentence.
  std::vector<std::string> warnings, notes;
};

/// The calibration converted for opt.format. Throws ExportRefused (above) and
/// std::invalid_argument for options out of range (an instance, a frame name).
ExportResult export_calibration(const CalibrationRecord& record, const ExportOptions& opt);

/// The calibration in the target's units and frame, as the writers above use it: b and F times
/// k, rotated into the target's frame. `units_out`: the target units' name ("mG", "gauss",
/// "uT", or the calibration's own units). Throws as export_calibration.
core::Calibration<double> target_calibration(const CalibrationRecord& record,
                                             const ExportOptions& opt, std::string* units_out,
                                             std::vector<std::string>* notes);

}  // namespace magcal::io
