// Exports of a calibration for other programs (include/magcal/io/exports.hpp).
#include "magcal/io/exports.hpp"

#include <fmt/format.h>

#include <Eigen/LU>
#include <array>
#include <cmath>
#include <limits>
#include <utility>

#include "magcal/io/frames.hpp"
#include "magcal/io/motioncal_packet.hpp"

namespace magcal::io {
namespace {

// ArduPilot's acceptance limits (libraries/AP_Compass: CompassCalibrator::fit_acceptable,
// COMPASS_OFFSETS_MAX_DEFAULT, FIELD_RADIUS_MIN/MAX, COMPASS_MIN/MAX_SCALE_FACTOR).
constexpr double kApOffsetMax = 1800;  // mGauss, COMPASS_OFFS_MAX's default
constexpr double kApDiagMin = 0.2, kApDiagMax = 5.0;
constexpr double kApOffdiagMax = 1.0;
constexpr double kApFieldMin = 150, kApFieldMax = 950;  // mGauss
constexpr double kApScaleMax = 1.5, kApScaleMin = 1.0 / kApScaleMax;

constexpr const char* kUnitsList = "nT, uT, mT, T, gauss, mG, or counts with --counts-per-gauss N";

struct Target {
  const char* units;       // nullptr: the calibration's own units (k = 1)
  double gauss_per_out;    // gauss per target unit
  std::string_view frame;  // "" = applied in whatever frame the calibration is in
  const char* why;         // why the units are needed, for the refusal
};

Target target_of(ExportFormat f) {
  switch (f) {
    case ExportFormat::kArdupilot:
      return {"mG", 1e-3, kFrameArdupilotBody, "COMPASS_OFS is in milligauss"};
    case ExportFormat::kPx4:
      return {"gauss", 1.0, kFrameSensor, "CAL_MAGn_XOFF is in gauss"};
    case ExportFormat::kMotionCal:
      return {"uT", 1e-2, "", "the packet's offsets are in microtesla"};
    case ExportFormat::kArduino:
      return {"uT", 1e-2, "", "Adafruit's unified sensors report microtesla"};
    case ExportFormat::kC:
    case ExportFormat::kJson:
      break;
  }
  return {nullptr, 1.0, "", ""};
}

// The value the record holds, else the one the options declare; a contradiction is refused.
std::string declared(const std::string& recorded, const std::string& given, const char* key,
                     const char* option, const std::string& file) {
  if (!recorded.empty() && !given.empty() && recorded != given)
    throw ExportRefused(fmt::format(
        "{}: the calibration records \"{}\": \"{}\", and {} {} contradicts it; drop {} (it only "
        "declares what a calibration without \"{}\" leaves unknown)",
        file, key, recorded, option, given, option, key));
  return recorded.empty() ? given : recorded;
}

// k: target units per calibration unit.
double unit_factor(const CalibrationRecord& rec, const ExportOptions& opt, const Target& t,
                   std::string* units) {
  const std::string& file = opt.source_name;
  *units = declared(rec.units, opt.units, "units", "--units", file);
  if (!t.units) return 1.0;
  if (units->empty())
    throw ExportRefused(fmt::format(
        "{}: the calibration records no units, and --format {} needs them ({}); pass --units U "
        "({}): the units of the samples it was fitted to (or fit again with --units)",
        file, to_string(opt.format), t.why, kUnitsList));
  std::optional<double> cpg = rec.counts_per_gauss ? rec.counts_per_gauss : opt.counts_per_gauss;
  if (rec.counts_per_gauss && opt.counts_per_gauss &&
      *rec.counts_per_gauss != *opt.counts_per_gauss)
    throw ExportRefused(fmt::format(
        "{}: the calibration records \"counts_per_gauss\": {}, and --counts-per-gauss {} "
        "contradicts it; drop --counts-per-gauss",
        file, *rec.counts_per_gauss, *opt.counts_per_gauss));
  const std::optional<double> g = gauss_per_unit(*units, cpg);
  if (!g && *units == "counts")
    throw ExportRefused(fmt::format(
        "{}: the calibration is in raw counts without a scale, and --format {} needs physical "
        "units ({}); pass --counts-per-gauss N, the sensor's sensitivity from its datasheet "
        "(e.g. 1090 for an HMC5883L at +-1.3 Ga)",
        file, to_string(opt.format), t.why));
  if (!g)
    throw ExportRefused(
        fmt::format("{}: unknown units \"{}\"; expected {}", file, *units, kUnitsList));
  *units = t.units;
  return *g / t.gauss_per_out;
}

// The rotation into the target's frame (identity when none is needed), with notes.
Eigen::Matrix3d frame_rotation(const CalibrationRecord& rec, const ExportOptions& opt,
                               const Target& t, std::vector<std::string>* notes) {
  const std::string& file = opt.source_name;
  if (!is_known_frame(opt.frame))
    throw std::invalid_argument(
        fmt::format("--frame {}: expected {} or {}", opt.frame, kFrameSensor, kFrameArdupilotBody));
  const std::string frame = declared(rec.frame, opt.frame, "frame", "--frame", file);
  if (frame.empty() && opt.orientation && !t.frame.empty())
    throw std::invalid_argument(fmt::format(
        "--orientation rotates a calibration between frames, and {} records no frame; pass "
        "--frame {} or --frame {} to say which frame its samples were in",
        file.empty() ? "the calibration" : file, kFrameSensor, kFrameArdupilotBody));
  if (t.frame.empty() || frame == t.frame) {
    if (opt.orientation)
      notes->push_back(fmt::format(
          "--orientation ignored: {}",
          t.frame.empty() ? fmt::format("{} applies the calibration in the frame it was "
                                        "fitted in",
                                        to_string(opt.format))
                          : fmt::format("the calibration is already in {}'s \"{}\" "
                                        "frame",
                                        to_string(opt.format), t.frame)));
    return Eigen::Matrix3d::Identity();
  }
  if (frame.empty()) {
    notes->push_back(fmt::format(
        "the calibration records no frame: the {} parameters assume its samples were in the "
        "\"{}\" frame{}; pass --frame to say which frame they were in",
        to_string(opt.format), t.frame,
        t.frame == kFrameSensor ? " (the magnetometer's axes, before CAL_MAGn_ROT)"
                                : " (after COMPASS_ORIENT / AHRS_ORIENTATION)"));
    return Eigen::Matrix3d::Identity();
  }
  if (!is_known_frame(frame))
    throw ExportRefused(fmt::format(
        "{}: the calibration's frame \"{}\" is not one magcal can convert to {}'s \"{}\" "
        "frame (known: {}, {})",
        file, frame, to_string(opt.format), t.frame, kFrameSensor, kFrameArdupilotBody));
  if (!opt.orientation)
    throw ExportRefused(fmt::format(
        "{}: the calibration is in the \"{}\" frame and {} applies its parameters in the \"{}\" "
        "frame; pass --orientation NAME|MATRIX, the rotation from the sensor to ArduPilot's "
        "body frame (COMPASS_ORIENT, or AHRS_ORIENTATION for an internal compass), e.g. "
        "--orientation yaw-90 or roll-180",
        file, frame, to_string(opt.format), t.frame));
  // v_body = R v_sensor.
  return t.frame == kFrameArdupilotBody ? *opt.orientation : opt.orientation->transpose();
}

// A float as the target stores it, in its shortest exact form.
std::string float_text(double v) {
  return fmt::format("{}", static_cast<float>(v));
}

// A C float literal: shortest exact float form with a '.' or exponent, and 'f'.
std::string c_float(double v) {
  std::string s = float_text(v);
  if (s.find_first_of(".e") == std::string::npos) s += ".0";
  return s + "f";
}

void check_float_range(const core::Calibration<double>& c, const std::string& file) {
  const double lim = std::numeric_limits<float>::max();
  bool ok = c.field_strength < lim;
  for (int i = 0; i < 3; ++i) ok = ok && std::fabs(c.hard_iron[i]) < lim;
  if (!ok)
    throw ExportRefused(
        fmt::format("{}: the calibration's offset or field strength in the "
                    "target's units is beyond the range of a float (3.4e38)",
                    file));
}

// The first comment lines of every text export: where it came from and how good it is.
std::string header_comment(const CalibrationRecord& rec, const ExportOptions& opt,
                           const std::string& prefix) {
  const std::string verdict =
      rec.quality.extra.contains("verdict")
          ? ", verdict " + rec.quality.extra["verdict"].value("rating", std::string("?"))
          : "";
  return fmt::format(
      "{0}magcal calibration for {1}, from {2}\n"
      "{0}method {3}, model {4}, {5} samples, rms residual {6:.3g} %{7}\n",
      prefix, to_string(opt.format), opt.source_name.empty() ? "<calibration>" : opt.source_name,
      rec.method.empty() ? "unknown" : rec.method, core::to_string(rec.calibration.model),
      rec.quality.samples, rec.quality.rms_residual_percent, verdict);
}

}  // namespace

const char* to_string(ExportFormat f) {
  switch (f) {
    case ExportFormat::kArdupilot:
      return "ardupilot";
    case ExportFormat::kPx4:
      return "px4";
    case ExportFormat::kMotionCal:
      return "motioncal";
    case ExportFormat::kC:
      return "c";
    case ExportFormat::kArduino:
      return "arduino";
    case ExportFormat::kJson:
      return "json";
  }
  return "unknown";
}

std::optional<ExportFormat> parse_export_format(std::string_view name) {
  for (const ExportFormat f :
       {ExportFormat::kArdupilot, ExportFormat::kPx4, ExportFormat::kMotionCal, ExportFormat::kC,
        ExportFormat::kArduino, ExportFormat::kJson})
    if (name == to_string(f)) return f;
  return std::nullopt;
}

std::optional<double> gauss_per_unit(std::string_view units,
                                     std::optional<double> counts_per_gauss) {
  static constexpr std::array<std::pair<std::string_view, double>, 6> kPerGauss = {
      {{"nT", 1e-5}, {"uT", 1e-2}, {"mT", 10.0}, {"T", 1e4}, {"gauss", 1.0}, {"mG", 1e-3}}};
  for (const auto& [name, g] : kPerGauss)
    if (units == name) return g;
  if (units == "counts" && counts_per_gauss && *counts_per_gauss > 0 &&
      std::isfinite(*counts_per_gauss))
    return 1.0 / *counts_per_gauss;
  return std::nullopt;
}

core::Calibration<double> target_calibration(const CalibrationRecord& record,
                                             const ExportOptions& opt, std::string* units_out,
                                             std::vector<std::string>* notes) {
  const Target t = target_of(opt.format);
  const double k = unit_factor(record, opt, t, units_out);
  const Eigen::Matrix3d r = frame_rotation(record, opt, t, notes);
  core::Calibration<double> c = rotated(record.calibration, r);
  c.hard_iron *= k;
  c.field_strength *= k;
  check_float_range(c, opt.source_name);
  return c;
}

namespace {

// ---- ArduPilot ---------------------------------------------------------------------------

int instance_of(const ExportOptions& opt, int lo, int hi, int dflt) {
  const int n = opt.instance.value_or(dflt);
  if (n < lo || n > hi)
    throw std::invalid_argument(
        fmt::format("--instance {}: {} has instances {} to {}", n, to_string(opt.format), lo, hi));
  return n;
}

// s = COMPASS_SCALE: 1 unless W's entries break ArduPilot's limits and a scale within its own
// limits mends them.
double ardupilot_scale(const Eigen::Matrix3d& w) {
  const auto inside = [](const Eigen::Matrix3d& m) {
    for (int i = 0; i < 3; ++i)
      if (!(m(i, i) > kApDiagMin && m(i, i) < kApDiagMax)) return false;
    return std::fabs(m(0, 1)) < kApOffdiagMax && std::fabs(m(0, 2)) < kApOffdiagMax &&
           std::fabs(m(1, 2)) < kApOffdiagMax;
  };
  if (inside(w)) return 1.0;
  const double s = std::clamp(std::cbrt(w.determinant()), kApScaleMin, kApScaleMax);
  return inside(w / s) ? s : 1.0;
}

void ardupilot_limits(const core::Calibration<double>& c, const Eigen::Matrix3d& m,
                      const std::string& suffix, std::vector<std::string>* warnings) {
  static constexpr std::array<char, 3> kAxis = {'X', 'Y', 'Z'};
  for (int i = 0; i < 3; ++i) {
    if (!(std::fabs(c.hard_iron[i]) < kApOffsetMax))
      warnings->push_back(fmt::format(
          "COMPASS_OFS{}_{} = {:.6g} mGauss is beyond ArduPilot's offset limit COMPASS_OFFS_MAX "
          "(default {}): its calibrator and arming check reject it (raise COMPASS_OFFS_MAX, or "
          "mount the compass away from the iron)",
          suffix, kAxis[i], -c.hard_iron[i], kApOffsetMax));
    if (!(m(i, i) > kApDiagMin && m(i, i) < kApDiagMax))
      warnings->push_back(fmt::format(
          "COMPASS_DIA{}_{} = {:.6g} is outside ArduPilot's calibrator limits {} < DIA < {}",
          suffix, kAxis[i], m(i, i), kApDiagMin, kApDiagMax));
  }
  const std::array<std::pair<char, double>, 3> odi = {
      {{'X', m(0, 1)}, {'Y', m(0, 2)}, {'Z', m(1, 2)}}};
  for (const auto& [axis, v] : odi)
    if (!(std::fabs(v) < kApOffdiagMax))
      warnings->push_back(fmt::format(
          "COMPASS_ODI{}_{} = {:.6g} is outside ArduPilot's calibrator limit |ODI| < {}", suffix,
          axis, v, kApOffdiagMax));
  if (!(c.field_strength > kApFieldMin && c.field_strength < kApFieldMax))
    warnings->push_back(fmt::format(
        "the calibrated field strength {:.6g} mGauss is outside ArduPilot's calibrator limits "
        "FIELD_RADIUS_MIN {} to FIELD_RADIUS_MAX {} mGauss (a calibration rescaled with -F, or "
        "the wrong --units)",
        c.field_strength, kApFieldMin, kApFieldMax));
}

std::string ardupilot_file(const CalibrationRecord& rec, const ExportOptions& opt,
                           const core::Calibration<double>& c, std::vector<std::string>* warn) {
  const int n = instance_of(opt, 1, 3, 1);
  const std::string sfx = n == 1 ? "" : std::to_string(n);
  const double s = ardupilot_scale(c.soft_iron);
  const Eigen::Matrix3d m = c.soft_iron / s;
  ardupilot_limits(c, m, sfx, warn);
  std::string out = header_comment(rec, opt, "# ");
  out += fmt::format(
      "# ArduPilot applies, in milligauss, in the body frame (after COMPASS_ORIENT /\n"
      "# AHRS_ORIENTATION): field = M * (COMPASS_SCALE{0} * (raw + COMPASS_OFS{0})), with\n"
      "# M = [DIA_X ODI_X ODI_Y; ODI_X DIA_Y ODI_Z; ODI_Y ODI_Z DIA_Z]. OFS = -b (ArduPilot adds\n"
      "# its offset; magcal subtracts b); M * COMPASS_SCALE = W. Load with Mission Planner\n"
      "# (Config > Full Parameter List > Load from file) or MAVProxy (param load FILE).\n",
      sfx);
  const auto line = [&](const std::string& name, double v) {
    out += fmt::format("{},{}\n", name, float_text(v));
  };
  static constexpr std::array<char, 3> kAxis = {'X', 'Y', 'Z'};
  for (int i = 0; i < 3; ++i) line(fmt::format("COMPASS_OFS{}_{}", sfx, kAxis[i]), -c.hard_iron[i]);
  for (int i = 0; i < 3; ++i) line(fmt::format("COMPASS_DIA{}_{}", sfx, kAxis[i]), m(i, i));
  line(fmt::format("COMPASS_ODI{}_X", sfx), m(0, 1));
  line(fmt::format("COMPASS_ODI{}_Y", sfx), m(0, 2));
  line(fmt::format("COMPASS_ODI{}_Z", sfx), m(1, 2));
  line(fmt::format("COMPASS_SCALE{}", sfx), s);
  return out;
}

// ---- PX4 ---------------------------------------------------------------------------------

std::string px4_file(const CalibrationRecord& rec, const ExportOptions& opt,
                     const core::Calibration<double>& c) {
  const int n = instance_of(opt, 0, 3, 0);
  std::string out = header_comment(rec, opt, "# ");
  out += fmt::format(
      "# PX4 applies, in gauss, in the sensor frame (then CAL_MAG{0}_ROT rotates the result):\n"
      "# field = S * (raw - OFF), S = [XSCALE XODIAG YODIAG; XODIAG YSCALE ZODIAG;\n"
      "# YODIAG ZODIAG ZSCALE]. OFF = b, S = W. Load in QGroundControl (Parameters > Tools >\n"
      "# Load from file); slot {0} applies to the magnetometer whose device id CAL_MAG{0}_ID "
      "holds.\n"
      "#\n# Vehicle-Id Component-Id Name Value Type\n",
      n);
  const auto line = [&](const char* name, double v) {
    // Type 9: MAV_PARAM_TYPE_REAL32.
    out += fmt::format("1\t1\tCAL_MAG{}_{}\t{}\t9\n", n, name, float_text(v));
  };
  line("XOFF", c.hard_iron.x());
  line("YOFF", c.hard_iron.y());
  line("ZOFF", c.hard_iron.z());
  line("XSCALE", c.soft_iron(0, 0));
  line("YSCALE", c.soft_iron(1, 1));
  line("ZSCALE", c.soft_iron(2, 2));
  line("XODIAG", c.soft_iron(0, 1));
  line("YODIAG", c.soft_iron(0, 2));
  line("ZODIAG", c.soft_iron(1, 2));
  return out;
}

// ---- MotionCal ---------------------------------------------------------------------------

std::string motioncal_contents(const core::Calibration<double>& c, bool hex) {
  // c is already in uT: the packet's unit conversion is 1.
  const auto packet = motioncal_packet(c, 1.0);
  if (!hex) return std::string(packet.begin(), packet.end());
  std::string out;
  for (std::size_t i = 0; i < packet.size(); ++i)
    out += fmt::format("{:02x}{}", packet[i],
                       (i + 1) % 16 == 0 || i + 1 == packet.size() ? "\n" : " ");
  return out;
}

// ---- C and Arduino -------------------------------------------------------------------------

std::string c_header(const CalibrationRecord& rec, const ExportOptions& opt,
                     const core::Calibration<double>& c, const std::string& units) {
  const bool arduino = opt.format == ExportFormat::kArduino;
  std::string out = "/* " + header_comment(rec, opt, " * ").substr(3);
  out += fmt::format(
      " * m_cal = W (m_raw - b): b subtracted, W symmetric; |m_cal| = F for a calibrated\n"
      " * sensor.\n * Units of m_raw, b and F: {}.\n * Frame: {}.{} */\n",
      units.empty() ? "the calibration's input units (not recorded)" : units,
      rec.frame.empty() && opt.frame.empty() ? "as the samples were (not recorded)"
                                             : (rec.frame.empty() ? opt.frame : rec.frame),
      arduino ? "\n * Adafruit unified sensors: magcal_apply(&event.magnetic.x, ...) as below."
              : "");
  out += "#ifndef MAGCAL_CALIBRATION_H\n#define MAGCAL_CALIBRATION_H\n\n";
  out += fmt::format("#define MAGCAL_FIELD_STRENGTH {}\n\n", c_float(c.field_strength));
  out += fmt::format("static const float magcal_hard_iron[3] = {{{}, {}, {}}};\n",
                     c_float(c.hard_iron.x()), c_float(c.hard_iron.y()), c_float(c.hard_iron.z()));
  out += "static const float magcal_soft_iron[3][3] = {\n";
  for (int i = 0; i < 3; ++i)
    out += fmt::format("    {{{}, {}, {}}}{}\n", c_float(c.soft_iron(i, 0)),
                       c_float(c.soft_iron(i, 1)), c_float(c.soft_iron(i, 2)), i < 2 ? "," : "");
  out += "};\n\n";
  out +=
      "/* Calibrates one sample in place: (*x, *y, *z) = W ((*x, *y, *z) - b). */\n"
      "static inline void magcal_apply(float *x, float *y, float *z) {\n"
      "  const float d[3] = {*x - magcal_hard_iron[0], *y - magcal_hard_iron[1],\n"
      "                      *z - magcal_hard_iron[2]};\n"
      "  float m[3];\n"
      "  int i;\n"
      "  for (i = 0; i < 3; ++i)\n"
      "    m[i] = magcal_soft_iron[i][0] * d[0] + magcal_soft_iron[i][1] * d[1] +\n"
      "           magcal_soft_iron[i][2] * d[2];\n"
      "  *x = m[0];\n  *y = m[1];\n  *z = m[2];\n}\n\n#endif /* MAGCAL_CALIBRATION_H */\n";
  return out;
}

}  // namespace

ExportResult export_calibration(const CalibrationRecord& record, const ExportOptions& opt) {
  ExportResult res;
  std::string units;
  if (opt.format == ExportFormat::kJson) {
    CalibrationRecord r = record;
    r.units = declared(record.units, opt.units, "units", "--units", opt.source_name);
    if (!r.counts_per_gauss) r.counts_per_gauss = opt.counts_per_gauss;
    if (!is_known_frame(opt.frame))
      throw std::invalid_argument(fmt::format("--frame {}: expected {} or {}", opt.frame,
                                              kFrameSensor, kFrameArdupilotBody));
    r.frame = declared(record.frame, opt.frame, "frame", "--frame", opt.source_name);
    res.contents = to_json_string(r) + "\n";
    return res;
  }
  // Options out of range before anything the calibration lacks (a usage error comes first).
  if (opt.format == ExportFormat::kArdupilot) (void)instance_of(opt, 1, 3, 1);
  if (opt.format == ExportFormat::kPx4) (void)instance_of(opt, 0, 3, 0);
  const core::Calibration<double> c = target_calibration(record, opt, &units, &res.notes);
  if (record.quality.extra.contains("verdict") &&
      record.quality.extra["verdict"].value("rating", "") == "poor")
    res.warnings.push_back(
        "the calibration's verdict is poor (it was written with --accept-poor): check its "
        "reasons before loading it");
  if (opt.format == ExportFormat::kArdupilot || opt.format == ExportFormat::kPx4)
    res.notes.push_back(fmt::format(
        "the exported parameters replace the old ones (the autopilot's current {}): they "
        "calibrate the uncorrected field, as a log's magnetometer is read by default, so load "
        "every line in place of the old values, not on top of them",
        opt.format == ExportFormat::kArdupilot ? "COMPASS_OFS/DIA/ODI/SCALE" : "CAL_MAGn_*"));
  switch (opt.format) {
    case ExportFormat::kArdupilot:
      res.contents = ardupilot_file(record, opt, c, &res.warnings);
      break;
    case ExportFormat::kPx4:
      res.contents = px4_file(record, opt, c);
      break;
    case ExportFormat::kMotionCal:
      res.contents = motioncal_contents(c, opt.hex);
      res.binary = !opt.hex;
      break;
    case ExportFormat::kC:
    case ExportFormat::kArduino:
      res.contents = c_header(record, opt, c, units);
      break;
    case ExportFormat::kJson:
      break;
  }
  return res;
}

}  // namespace magcal::io
