// The Python module `magcal` (docs/python.md): NumPy arrays in, magcal::pipeline's Outcome out.
//
// A front end like the CLI: it turns arrays and keyword arguments into the pipeline's typed
// options, calls pipeline::calibrate() with the GIL released, and gives back the calibration
// record the CLI writes (the same JSON, read into Python objects). It fits nothing itself. One
// translation unit on purpose: pybind11 is heavy to compile. The signatures and defaults are
// those of python/magcal.pyi, the names those of the CLI's options without their dashes.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <Eigen/Core>
#include <array>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

#include "magcal/core/geomag.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/io/atomic_file.hpp"
#include "magcal/io/axis_remap.hpp"
#include "magcal/io/calibration_json.hpp"
#include "magcal/io/input_error.hpp"
#include "magcal/io/read_input.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/io/simulate.hpp"
#include "magcal/pipeline/calibrate.hpp"
#include "magcal/pipeline/record.hpp"

namespace py = pybind11;

namespace {

using magcal::io::CalibrationRecord;
using Samples = std::vector<Eigen::Vector3d>;
// Any float dtype and memory order, converted once (no Python loop) to C-ordered double.
using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// The (N, 3) array `a` as samples; ValueError naming the argument and the first bad row.
Samples to_samples(const py::object& obj, const char* what, std::size_t min_rows = 0) {
  if (obj.is_none())
    throw py::value_error(std::string(what) + ": expected an (N, 3) array, got None");
  const DoubleArray a = DoubleArray::ensure(obj);
  if (!a)
    throw py::value_error(std::string(what) +
                          ": expected an (N, 3) array of numbers (one row per sample: x, y, z)");
  if (a.ndim() != 2 || a.shape(1) != 3) {
    std::string shape;
    for (py::ssize_t i = 0; i < a.ndim(); ++i)
      shape += (i ? ", " : "") + std::to_string(a.shape(i));
    throw py::value_error(std::string(what) +
                          ": expected an (N, 3) array (one row per sample: x, y, z), got shape (" +
                          shape + (a.ndim() == 1 ? ",)" : ")"));
  }
  const std::size_t n = static_cast<std::size_t>(a.shape(0));
  if (n < min_rows)
    throw py::value_error(std::string(what) + ": " + std::to_string(n) + " rows; a fit needs at " +
                          "least " + std::to_string(min_rows) + " samples");
  Samples out(n);
  const double* p = a.data();
  for (std::size_t i = 0; i < n; ++i, p += 3) {
    out[i] = Eigen::Vector3d(p[0], p[1], p[2]);
    if (!out[i].allFinite()) {
      char buf[160];
      std::snprintf(buf, sizeof buf, ": row %zu (0-based) is not finite: [%g, %g, %g]; remove it",
                    i, p[0], p[1], p[2]);
      throw py::value_error(std::string(what) + buf);
    }
  }
  return out;
}

py::array_t<double> to_array(const Samples& v) {
  py::array_t<double> a({static_cast<py::ssize_t>(v.size()), py::ssize_t{3}});
  double* p = a.mutable_data();
  for (const auto& x : v) {
    p[0] = x.x(), p[1] = x.y(), p[2] = x.z();
    p += 3;
  }
  return a;
}

py::array_t<double> vector_array(const Eigen::Vector3d& v) {
  return to_array(Samples{v}).reshape({3});
}

py::array_t<double> matrix_array(const Eigen::Matrix3d& m) {
  py::array_t<double> a({py::ssize_t{3}, py::ssize_t{3}});
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) a.mutable_at(i, j) = m(i, j);
  return a;
}

template <typename T>
py::array_t<T> column(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

// JSON to Python objects through the json module: the very values the file holds.
py::object to_python(const nlohmann::json& j) {
  return py::module_::import("json").attr("loads")(j.dump());
}

// The record's "input"."axes" remap (identity when it has none).
magcal::io::AxisRemap recorded_axes(const CalibrationRecord& r) {
  if (r.extra.contains("input") && r.extra["input"].is_object() &&
      r.extra["input"].contains("axes"))
    return magcal::io::AxisRemap::parse(r.extra["input"]["axes"].get<std::string>());
  return {};
}

// A calibration record, as the file holds it.
struct PyCalibration {
  CalibrationRecord record;

  static PyCalibration from_json(const py::object& source) {
    std::string text;
    const bool path_like = py::isinstance(source, py::module_::import("os").attr("PathLike"));
    if (!path_like) text = py::str(source);
    const std::size_t start = text.find_first_not_of(" \t\r\n");
    PyCalibration c;
    if (!path_like && start != std::string::npos && text[start] == '{') {
      c.record = magcal::io::parse_calibration(text, "<string>");
    } else {
      const std::string path = py::str(py::module_::import("os").attr("fspath")(source));
      c.record = magcal::io::load_calibration(path, magcal::io::CalibrationSensor::kMagnetometer);
    }
    return c;
  }

  py::array_t<double> apply(const py::object& samples) const {
    Samples s = to_samples(samples, "samples");
    const magcal::io::AxisRemap axes = recorded_axes(record);
    {
      py::gil_scoped_release release;
      for (auto& x : s) x = record.calibration.apply(axes.apply(x));
    }
    return to_array(s);
  }
  std::string to_json(bool pretty) const { return magcal::io::to_json_string(record, pretty); }
  void save(const std::string& path) const {
    magcal::io::write_file_atomically(path, magcal::io::to_json_string(record) + "\n");
  }
  py::object quality() const { return to_python(magcal::io::to_json(record)["quality"]); }
  py::object as_dict() const { return to_python(magcal::io::to_json(record)); }
};

// What fit() returns: the accepted Outcome's record, with the verdict and notes beside it.
struct PyFitResult {
  PyCalibration calibration;
  std::string verdict;
  std::vector<std::string> reasons;
  std::string warning, note;
  std::size_t outliers = 0;
};

// magcal.Refused, made at import and never freed (the module lives as long as the interpreter).
py::handle refused_type;

[[noreturn]] void raise_refused(const magcal::pipeline::Refusal& r) {
  const char* kind = magcal::pipeline::to_string(r.kind);
  py::object e = refused_type(std::string("refused (") + kind + "): " + r.message);
  e.attr("kind") = kind;
  e.attr("reason") = r.message;
  PyErr_SetObject(refused_type.ptr(), e.ptr());
  throw py::error_already_set();
}

PyFitResult fit(const py::object& samples, const std::string& method, const std::string& model,
                const std::string& robust, std::optional<double> field_strength,
                const std::string& sensor, std::optional<double> dip, int max_iterations,
                double tolerance, double forgetting_factor, bool fix_radius, unsigned tasks,
                const std::string& name, const std::array<std::string, 3>& columns,
                std::size_t first_row, const std::optional<std::string>& units,
                const std::optional<std::string>& frame) {
  namespace pl = magcal::pipeline;
  pl::CalibrateOptions o;
  const auto m = pl::parse_method(method);
  if (!m)
    throw py::value_error("method '" + method +
                          "': expected ml, ellipsoid, ellipsoid-rls, sphere-newton or minmax");
  o.fit.method = *m;
  if (!pl::parse_model(model, &o.fit.model))
    throw py::value_error("model '" + model +
                          "': expected auto, offset, diagonal, full or offset-2d");
  const auto loss = pl::parse_robust(robust);
  if (!loss) throw py::value_error("robust '" + robust + "': expected auto, none, huber or cauchy");
  o.fit.robust = *loss;
  o.fit.field_strength = field_strength;
  o.fit.max_iterations = max_iterations;
  o.fit.tolerance = tolerance;
  o.fit.forgetting_factor = forgetting_factor;
  o.fit.fix_radius = fix_radius;
  o.fit.tasks = tasks;
  if (sensor != "mag" && sensor != "accel")
    throw py::value_error("sensor '" + sensor + "': expected mag or accel");
  o.sensor = sensor == "accel" ? pl::Sensor::kAccelerometer : pl::Sensor::kMagnetometer;
  if (dip && !(std::fabs(*dip) <= 90))
    throw py::value_error("dip must be within [-90, 90] degrees, got " + std::to_string(*dip));
  o.dip_deg = dip.value_or(60.0);
  if (first_row < 1) throw py::value_error("first_row is 1-based: give 1 or more");
  o.first_row = first_row;
  pl::validate(o.fit);  // OptionsError, a ValueError
  const Samples s = to_samples(samples, "samples", o.thresholds.min_samples);
  pl::Outcome out;
  {
    py::gil_scoped_release release;
    out = pl::calibrate(s, o);
  }
  if (!out.accepted()) raise_refused(out.refusal);
  PyFitResult r;
  r.calibration.record = pl::make_record(out, pl::InputDescription{name, columns, {}, o.sensor});
  // Recorded as 'magcal fit' records a log's (read()'s "units" and "frame"): known, or omitted.
  if (units) r.calibration.record.units = *units;
  if (frame) r.calibration.record.frame = *frame;
  r.verdict = pl::to_string(out.verdict.rating);
  r.reasons = out.verdict.reasons;
  r.warning = out.warning;
  r.note = out.run.note;
  r.outliers = out.outliers.count;
  return r;
}

// The reader on a delimited-text file: arrays and what it detected.
py::dict read_file(const std::string& path, const std::string& columns, const std::string& axes,
                   const std::string& accel_columns, bool skip_bad_rows, const std::string& topic,
                   std::optional<unsigned> instance, bool autopilot_corrected) {
  magcal::io::ReaderOptions ro;
  ro.log.topic = topic;
  ro.log.instance = instance;
  ro.log.autopilot_corrected = autopilot_corrected;
  ro.columns = columns;
  ro.accel_columns = accel_columns;
  ro.skip_bad_rows = skip_bad_rows;
  try {
    if (!axes.empty()) ro.axes = magcal::io::AxisRemap::parse(axes);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(std::string("axes: ") + e.what());
  }
  Samples mag, accel;
  std::vector<std::size_t> lines;
  magcal::io::ReaderInfo info;
  magcal::io::InputFormat format = magcal::io::InputFormat::kDelimitedText;
  std::optional<magcal::io::LogSamples> log;
  {
    py::gil_scoped_release release;
    // The one dispatch every front end reads through: delimited text, ULog, DataFlash, captures.
    magcal::io::InputReader reader(path, ro);
    reader.read_all(&mag, &accel, &lines);
    info = reader.info();
    format = reader.format();
    if (reader.log() != nullptr) log = *reader.log();
  }
  py::dict d;
  d["mag"] = to_array(mag);
  d["accel"] = info.has_accel ? py::object(to_array(accel)) : py::object(py::none());
  d["lines"] = column(lines);
  d["columns"] =
      py::make_tuple(info.mag_column_names[0], info.mag_column_names[1], info.mag_column_names[2]);
  d["accel_columns"] =
      info.has_accel
          ? py::object(py::make_tuple(info.accel_column_names[0], info.accel_column_names[1],
                                      info.accel_column_names[2]))
          : py::object(py::none());
  const auto opt = [](const std::optional<std::string>& v) {
    return v ? py::object(py::str(*v)) : py::object(py::none());
  };
  d["format"] = magcal::io::to_string(format);
  d["units"] = log ? opt(log->mag_units) : py::object(py::none());  // text does not say
  d["frame"] = log ? opt(log->mag_frame) : py::object(py::none());
  d["source"] = log ? py::object(py::str(log->mag.source)) : py::object(py::none());
  d["warnings"] = log ? log->warnings : std::vector<std::string>{};
  d["bad_rows_skipped"] = info.bad_rows_skipped;
  return d;
}

magcal::io::AxisRemap body_remap(const std::string& what, const std::string& axes,
                                 const std::string& frame) {
  try {
    if (!axes.empty()) return magcal::io::AxisRemap::parse(axes);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(what + ": " + e.what());
  }
  return frame == "enu" ? magcal::io::AxisRemap::parse("y,x,-z") : magcal::io::AxisRemap{};
}

// Heading per row as `magcal heading` computes it: the record's remap, the calibration, its
// alignment, the body-frame remaps, then the level or tilt-compensated heading (core/heading.hpp).
py::dict heading(const py::object& mag, const py::object& accel, const PyCalibration& cal,
                 std::optional<double> declination, const std::string& frame,
                 const std::string& mag_axes, const std::string& accel_axes,
                 const std::string& tilt) {
  if (frame != "ned" && frame != "enu")
    throw py::value_error("frame '" + frame + "': expected ned or enu");
  if (tilt != "standard" && tilt != "seed")
    throw py::value_error("tilt '" + tilt + "': expected standard or seed");
  if (declination && !(std::fabs(*declination) <= 180))
    throw py::value_error("declination must be within [-180, 180] degrees");
  const Samples m = to_samples(mag, "mag");
  const bool has_accel = !accel.is_none();
  const Samples a = has_accel ? to_samples(accel, "accel") : Samples{};
  if (has_accel && a.size() != m.size())
    throw py::value_error("accel has " + std::to_string(a.size()) + " rows, mag " +
                          std::to_string(m.size()) + ": give one accelerometer row per sample");
  const CalibrationRecord& rec = cal.record;
  const magcal::io::AxisRemap in_axes = recorded_axes(rec);
  magcal::io::AxisRemap mag_to_body = body_remap("mag_axes", mag_axes, frame);
  const magcal::io::AxisRemap accel_to_body = body_remap("accel_axes", accel_axes, frame);
  std::optional<Eigen::Matrix3d> alignment;
  if (rec.extra.contains("alignment")) {
    Eigen::Matrix3d r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) r(i, j) = rec.extra["alignment"].at(i).at(j).get<double>();
    alignment = r;
    mag_to_body = accel_to_body;  // the aligned field shares the accelerometer's remap
  }
  const auto method =
      tilt == "seed" ? magcal::core::TiltMethod::kSeed : magcal::core::TiltMethod::kStandard;
  const std::size_t n = m.size();
  std::vector<double> hdg(n), pitch(n, NAN), roll(n, NAN), dip(n), truth(n, NAN);
  std::vector<bool> ok(n);
  {
    py::gil_scoped_release release;
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d m_cal = rec.calibration.apply(in_axes.apply(m[i]));
      const Eigen::Vector3d m_body =
          mag_to_body.apply(alignment ? (*alignment * m_cal).eval() : m_cal);
      magcal::core::Heading h;
      if (has_accel) {
        const Eigen::Vector3d f = accel_to_body.apply(a[i]);
        h = magcal::core::tilt_compensated_heading<double>(m_body, f, method);
        if (!magcal::core::gravity_plausible<double>(a[i])) h.reliable = false;
        pitch[i] = h.attitude.pitch_deg;
        roll[i] = h.attitude.roll_deg;
      } else {
        h = magcal::core::level_heading<double>(m_body);
      }
      hdg[i] = h.heading_deg;
      dip[i] = h.dip_deg;
      ok[i] = h.reliable;
      if (declination) truth[i] = magcal::core::wrap_360(h.heading_deg + *declination);
    }
  }
  py::dict d;
  d["heading_deg"] = column(hdg);
  d["pitch_deg"] = column(pitch);
  d["roll_deg"] = column(roll);
  d["dip_deg"] = column(dip);
  py::array_t<bool> reliable(static_cast<py::ssize_t>(n));
  for (std::size_t i = 0; i < n; ++i) reliable.mutable_at(i) = ok[i];
  d["reliable"] = reliable;
  d["true_heading_deg"] = declination ? py::object(column(truth)) : py::object(py::none());
  return d;
}

// A date as a decimal year: "YYYY-MM-DD", a decimal year (2027.5, as a number or text), or an
// object with year, month and day (datetime.date).
double decimal_year(const py::object& date) {
  if (py::hasattr(date, "year") && py::hasattr(date, "month") && py::hasattr(date, "day"))
    return magcal::core::decimal_year(date.attr("year").cast<int>(), date.attr("month").cast<int>(),
                                      date.attr("day").cast<int>());
  if (py::isinstance<py::float_>(date) || py::isinstance<py::int_>(date))
    return date.cast<double>();
  const std::string s = py::str(date);
  int y = 0, mo = 0, d = 0;
  char tail = 0;
  if (std::sscanf(s.c_str(), "%4d-%2d-%2d%c", &y, &mo, &d, &tail) == 3)
    return magcal::core::decimal_year(y, mo, d);
  try {
    std::size_t pos = 0;
    const double v = std::stod(s, &pos);
    if (pos == s.size()) return v;
  } catch (const std::exception&) {
  }
  return NAN;
}

py::dict field(double lat, double lon, double alt_km, const py::object& date,
               const std::string& model) {
  using magcal::core::GeomagModel;
  GeomagModel gm;
  if (model == "wmm2025")
    gm = GeomagModel::kWmm2025;
  else if (model == "wmm2020")
    gm = GeomagModel::kWmm2020;
  else if (model == "igrf14")
    gm = GeomagModel::kIgrf14;
  else
    throw py::value_error("model '" + model + "': expected wmm2025, wmm2020 or igrf14");
  const double year = decimal_year(date);
  if (!std::isfinite(year))
    throw py::value_error("date '" + std::string(py::str(date)) +
                          "': expected YYYY-MM-DD (a real calendar date), a decimal year such "
                          "as 2027.5, or a datetime.date");
  if (!(std::fabs(lat) <= 90) || !(std::fabs(lon) <= 360) || !(alt_km >= -1 && alt_km <= 850))
    throw py::value_error(
        "expected latitude within [-90, 90] deg, longitude within [-360, 360] deg and alt_km "
        "within [-1, 850] km (the WMM's range)");
  magcal::core::FieldResult r;
  const auto status = magcal::core::evaluate_field(gm, {lat, lon, alt_km}, year, &r);
  if (status != magcal::core::GeomagStatus::kOk &&
      status != magcal::core::GeomagStatus::kOutsideValidity)
    throw py::value_error("the position or date is outside what the model can evaluate");
  if (status == magcal::core::GeomagStatus::kOutsideValidity) {
    const auto v = magcal::core::model_validity(gm);
    const int rc = PyErr_WarnEx(PyExc_UserWarning,
                                (std::string(magcal::core::model_name(gm)) + " is valid from " +
                                 std::to_string(v.first_year) + " to " +
                                 std::to_string(v.last_year) + "; the field is extrapolated")
                                    .c_str(),
                                1);
    if (rc < 0) throw py::error_already_set();
  }
  const auto& f = r.value;
  py::dict d;
  d["x_nt"] = f.x_nt, d["y_nt"] = f.y_nt, d["z_nt"] = f.z_nt, d["h_nt"] = f.h_nt;
  d["f_nt"] = f.f_nt, d["declination_deg"] = f.declination_deg;
  d["inclination_deg"] = f.inclination_deg, d["grid_variation_deg"] = f.grid_variation_deg;
  d["model"] = magcal::core::model_name(gm), d["year"] = year;
  return d;
}

std::optional<Eigen::Vector3d> optional_vector(const py::object& o) {
  if (o.is_none()) return std::nullopt;
  const Samples s = to_samples(DoubleArray::ensure(o).reshape({1, 3}), "hard_iron");
  return s[0];
}

py::dict simulate(std::size_t samples, std::uint64_t seed, const std::string& motion,
                  double cap_deg, double field_strength, double dip, double noise_percent,
                  double accel_noise, const py::object& hard_iron, double offset_ratio,
                  const py::object& soft_iron, double soft_iron_ratio, double outliers_percent,
                  std::size_t outlier_burst, double outlier_scale) {
  magcal::io::SimulationOptions o;
  o.samples = samples;
  o.seed = seed;
  o.cap_deg = cap_deg;
  o.field = field_strength;
  o.dip_deg = dip;
  o.noise_percent = noise_percent;
  o.accel_noise = accel_noise;
  o.hard_iron = optional_vector(hard_iron);
  o.offset_ratio = offset_ratio;
  if (!soft_iron.is_none()) {
    const Samples w = to_samples(soft_iron, "soft_iron");
    if (w.size() != 3) throw py::value_error("soft_iron: expected a 3x3 matrix");
    Eigen::Matrix3d m;
    for (int i = 0; i < 3; ++i) m.row(i) = w[static_cast<std::size_t>(i)].transpose();
    o.soft_iron = m;
  }
  o.soft_iron_ratio = soft_iron_ratio;
  o.outliers_percent = outliers_percent;
  o.outlier_burst = outlier_burst;
  o.outlier_scale = outlier_scale;
  magcal::io::Simulation sim;
  try {
    o.motion = magcal::io::parse_motion(motion);
    py::gil_scoped_release release;
    sim = magcal::io::simulate(o);
  } catch (const std::invalid_argument& e) {
    throw py::value_error(e.what());
  }
  const std::size_t n = sim.samples.size();
  Samples mag(n), acc(n);
  std::vector<double> h(n), p(n), r(n);
  std::vector<std::uint8_t> out(n);
  for (std::size_t i = 0; i < n; ++i) {
    const auto& s = sim.samples[i];
    mag[i] = s.mag, acc[i] = s.accel, h[i] = s.heading_deg, p[i] = s.pitch_deg, r[i] = s.roll_deg;
    out[i] = s.outlier;
  }
  py::dict d;
  d["mag"] = to_array(mag);
  d["accel"] = to_array(acc);
  d["heading_deg"] = column(h);
  d["pitch_deg"] = column(p);
  d["roll_deg"] = column(r);
  d["outlier"] = column(out).attr("astype")("bool");
  d["truth"] = PyCalibration{magcal::io::truth_record(sim)};
  return d;
}

}  // namespace

PYBIND11_MODULE(magcal, m) {
  m.doc() =
      "magcal: magnetometer calibration (hard and soft iron) and compass heading.\n\n"
      "Model: m_cal = W (m_raw - b); b (hard iron) in the input's units, subtracted; W (soft\n"
      "iron) symmetric positive definite, det(W) = 1 unless field_strength rescales it, so that\n"
      "F = |m_cal| is in the input's units. Frames: NED body frame (x forward, y right, z down);\n"
      "the accelerometer reads specific force, (0, 0, -g) when level (docs/conventions.md).";
  m.attr("__version__") = MAGCAL_VERSION;

  refused_type = py::handle(PyErr_NewExceptionWithDoc(
      "magcal.Refused",
      "The samples cannot support the calibration. .kind: the reason's name (too_few_samples,\n"
      "identical, collinear, planar, degenerate, not_an_ellipsoid, non_finite, ill_conditioned,\n"
      "out_of_range, lost_precision); .reason: why, and what to record instead.",
      PyExc_Exception, nullptr));
  if (!refused_type) throw py::error_already_set();
  m.attr("Refused") = refused_type;
  static py::exception<magcal::io::InputError> input_error(m, "InputError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const magcal::io::InputError& e) {
      PyErr_SetString(input_error.ptr(), e.what());
    } catch (const magcal::pipeline::OptionsError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<PyCalibration>(m, "Calibration",
                            "A calibration as magcal's JSON file holds it: m_cal = W (m_raw - b).")
      .def_static("from_json", &PyCalibration::from_json, py::arg("path_or_str"),
                  "A calibration from a file (str or os.PathLike path) or from JSON text (a str\n"
                  "starting with '{'), checked as 'magcal apply' checks it; InputError if not.")
      .def("apply", &PyCalibration::apply, py::arg("samples"),
           "m_cal = W (m_raw - b) for each row of an (N, 3) array of raw samples (input units),\n"
           "after the recorded input remap (input.axes) as 'magcal apply' does; (N, 3), units of "
           "F.")
      .def("to_json", &PyCalibration::to_json, py::arg("pretty") = true,
           "The calibration file's text (pretty: as 'magcal fit --json' prints it).")
      .def("save", &PyCalibration::save, py::arg("path"),
           "Writes the calibration file atomically (an existing file is replaced only whole).")
      .def("to_dict", &PyCalibration::as_dict, "The calibration file as Python objects.")
      .def_property_readonly(
          "hard_iron",
          [](const PyCalibration& c) { return vector_array(c.record.calibration.hard_iron); },
          "b, shape (3,), input units, subtracted")
      .def_property_readonly(
          "soft_iron",
          [](const PyCalibration& c) { return matrix_array(c.record.calibration.soft_iron); },
          "W, shape (3, 3), symmetric positive definite, dimensionless")
      .def_property_readonly(
          "field_strength",
          [](const PyCalibration& c) { return c.record.calibration.field_strength; },
          "F, the expected |m_cal| (input units when det(W) = 1)")
      .def_property_readonly(
          "model",
          [](const PyCalibration& c) {
            return magcal::core::to_string(c.record.calibration.model);
          },
          "offset, diagonal, full or offset-2d")
      .def_property_readonly("method", [](const PyCalibration& c) { return c.record.method; })
      .def_property_readonly("quality", &PyCalibration::quality,
                             "The JSON's \"quality\" object as a dict (docs/quality.md)")
      .def("__repr__", [](const PyCalibration& c) {
        const auto& b = c.record.calibration.hard_iron;
        char buf[200];
        std::snprintf(buf, sizeof buf, "<magcal.Calibration %s %s b=[%.6g, %.6g, %.6g] F=%.6g>",
                      c.record.method.c_str(), magcal::core::to_string(c.record.calibration.model),
                      b.x(), b.y(), b.z(), c.record.calibration.field_strength);
        return std::string(buf);
      });

  py::class_<PyFitResult>(m, "FitResult", "An accepted fit: the calibration and its verdict.")
      .def_readonly("calibration", &PyFitResult::calibration)
      .def_property_readonly(
          "hard_iron",
          [](const PyFitResult& r) {
            return vector_array(r.calibration.record.calibration.hard_iron);
          },
          "b, shape (3,), input units, subtracted")
      .def_property_readonly(
          "soft_iron",
          [](const PyFitResult& r) {
            return matrix_array(r.calibration.record.calibration.soft_iron);
          },
          "W, shape (3, 3), SPD")
      .def_property_readonly(
          "field_strength",
          [](const PyFitResult& r) { return r.calibration.record.calibration.field_strength; },
          "F = expected |m_cal|")
      .def_property_readonly(
          "model",
          [](const PyFitResult& r) {
            return magcal::core::to_string(r.calibration.record.calibration.model);
          })
      .def_property_readonly("method",
                             [](const PyFitResult& r) { return r.calibration.record.method; })
      .def_property_readonly(
          "quality", [](const PyFitResult& r) { return r.calibration.quality(); },
          "The JSON's \"quality\" dict")
      .def_readonly("verdict", &PyFitResult::verdict, "good, acceptable or poor")
      .def_readonly("reasons", &PyFitResult::reasons, "The verdict's reasons, each with its rating")
      .def_readonly("warning", &PyFitResult::warning, "e.g. the fallback to offset-2d; '' if none")
      .def_readonly("note", &PyFitResult::note, "e.g. why model auto chose its model")
      .def_readonly("outliers", &PyFitResult::outliers, "samples rejected by the robust loss")
      .def(
          "apply", [](const PyFitResult& r, const py::object& s) { return r.calibration.apply(s); },
          py::arg("samples"))
      .def(
          "to_json",
          [](const PyFitResult& r, bool pretty) { return r.calibration.to_json(pretty); },
          py::arg("pretty") = true)
      .def(
          "save", [](const PyFitResult& r, const std::string& p) { r.calibration.save(p); },
          py::arg("path"))
      .def("__repr__", [](const PyFitResult& r) {
        return "<magcal.FitResult " + r.verdict + " " +
               py::repr(py::cast(r.calibration)).cast<std::string>() + ">";
      });

  m.def("fit", &fit, py::arg("samples"), py::arg("method") = "ml", py::arg("model") = "auto",
        py::arg("robust") = "auto", py::arg("field_strength") = py::none(), py::kw_only(),
        py::arg("sensor") = "mag", py::arg("dip") = py::none(), py::arg("max_iterations") = 0,
        py::arg("tolerance") = 0.0, py::arg("forgetting_factor") = 1.0,
        py::arg("fix_radius") = false, py::arg("tasks") = 0u, py::arg("name") = "<array>",
        py::arg("columns") = std::array<std::string, 3>{"x", "y", "z"}, py::arg("first_row") = 1,
        py::arg("units") = py::none(), py::arg("frame") = py::none(),
        "Fits a calibration to an (N, 3) array of raw samples (any float dtype or order; input\n"
        "units) through magcal's pipeline, as 'magcal fit' does: fit, gate, quality, verdict.\n"
        "Returns a FitResult; raises Refused (with .kind and .reason) when the samples cannot\n"
        "support it, ValueError for a bad array (naming the row) or bad options. tasks: the\n"
        "chunks each ml pass is split into (0 = one per hardware thread, the CLI's count).\n"
        "dip: degrees, for the predicted heading error (default 60). units, frame: recorded in\n"
        "the calibration (\"units\", \"frame\") as 'magcal fit' records a log's: pass read()'s.\n"
        "The GIL is released.");
  m.def("read", &read_file, py::arg("path"), py::kw_only(), py::arg("columns") = "",
        py::arg("axes") = "", py::arg("accel_columns") = "", py::arg("skip_bad_rows") = false,
        py::arg("topic") = "", py::arg("instance") = py::none(),
        py::arg("autopilot_corrected") = false,
        "Reads a sample file as 'magcal fit' does, any format it reads (delimited text, PX4\n"
        "ULog, ArduPilot DataFlash, Raw:/Uni: captures, detected by content): dict with mag\n"
        "(N, 3), accel (N, 3) or None, lines (1-based; a log's sample number), columns and\n"
        "accel_columns (the header names found), format (csv, ulog, dataflash, serial), units\n"
        "and frame (None when the file does not say: gauss, mG, uT; sensor, ardupilot-body),\n"
        "source (a log's series, e.g. MAG[0]; None for text), warnings (a log reader's).\n"
        "topic, instance, autopilot_corrected: a log's series, as 'magcal fit' --topic,\n"
        "--instance and --autopilot-corrected choose it.\n"
        "Raises InputError naming file and line or byte offset.");
  m.def("heading", &heading, py::arg("mag"), py::arg("accel"), py::arg("calibration"),
        py::arg("declination") = py::none(), py::arg("frame") = "ned", py::kw_only(),
        py::arg("mag_axes") = "", py::arg("accel_axes") = "", py::arg("tilt") = "standard",
        "Compass heading per row, as 'magcal heading' computes it. mag: raw (N, 3); accel:\n"
        "specific force (N, 3) in any units (or None: level heading); frame ned or enu.\n"
        "Returns dict of arrays: heading_deg (magnetic, clockwise from north, [0, 360)),\n"
        "pitch_deg, roll_deg (NaN without accel), dip_deg, reliable, true_heading_deg\n"
        "(heading + declination, east positive, degrees; None without declination).");
  m.def("field", &field, py::arg("lat"), py::arg("lon"), py::arg("alt_km"), py::arg("date"),
        py::arg("model") = "wmm2025",
        "The Earth's main field at a place (geodetic degrees, km above WGS-84) and date\n"
        "(YYYY-MM-DD, decimal year or datetime.date): dict of x_nt, y_nt, z_nt (north, east,\n"
        "down, nT), h_nt, f_nt, declination_deg, inclination_deg, grid_variation_deg.");
  m.def("simulate", &simulate, py::kw_only(), py::arg("samples") = 1000, py::arg("seed") = 1,
        py::arg("motion") = "tumble", py::arg("cap_deg") = 45.0, py::arg("field_strength") = 50.0,
        py::arg("dip") = 60.0, py::arg("noise_percent") = 1.0, py::arg("accel_noise") = 0.02,
        py::arg("hard_iron") = py::none(), py::arg("offset_ratio") = 3.0,
        py::arg("soft_iron") = py::none(), py::arg("soft_iron_ratio") = 1.5,
        py::arg("outliers_percent") = 0.0, py::arg("outlier_burst") = 20,
        py::arg("outlier_scale") = 5.0,
        "A synthetic recording with a known truth, as 'magcal simulate' makes it: dict with\n"
        "mag (N, 3, units of F), accel (N, 3, m/s^2, NED body frame), heading_deg, pitch_deg,\n"
        "roll_deg (truth attitude), outlier (bool) and truth (a Calibration).");
}
