// The C API (include/magcal/magcal.h) over magcal::core: the calibrator lives in the caller's
// storage (placement new, no heap), every call is noexcept and checks its pointers.
#include "magcal/magcal.h"

#include <cmath>
#include <new>

#include "magcal/core/calibrator.hpp"
#include "magcal/core/geomag.hpp"
#include "magcal/core/heading.hpp"

namespace {

using magcal::core::Calibrator;
using magcal::core::CalibratorSettings;
using Vec = magcal::core::Vector3<float>;

static_assert(sizeof(Calibrator) <= MAGCAL_CALIBRATOR_BYTES,
              "MAGCAL_CALIBRATOR_BYTES in magcal.h is smaller than core::Calibrator");
static_assert(MAGCAL_CALIBRATOR_BYTES - sizeof(Calibrator) < 256,
              "MAGCAL_CALIBRATOR_BYTES in magcal.h wastes RAM: lower it to sizeof(Calibrator)");
static_assert(alignof(Calibrator) <= alignof(magcal_calibrator),
              "magcal_calibrator is not aligned enough for core::Calibrator");
static_assert(MAGCAL_STATE_BYTES == Calibrator::kStateBytes,
              "MAGCAL_STATE_BYTES in magcal.h differs from Calibrator::kStateBytes");
static_assert(static_cast<int>(magcal::core::ModelKind::kOffset) == MAGCAL_MODEL_OFFSET &&
                  static_cast<int>(magcal::core::ModelKind::kDiagonal) == MAGCAL_MODEL_DIAGONAL &&
                  static_cast<int>(magcal::core::ModelKind::kFull) == MAGCAL_MODEL_FULL,
              "magcal_model and core::ModelKind differ");
static_assert(static_cast<int>(magcal::core::StepResult::kRefused) == MAGCAL_STEP_REFUSED &&
                  static_cast<int>(magcal::core::SampleResult::kRejected) ==
                      MAGCAL_SAMPLE_REJECTED &&
                  static_cast<int>(magcal::core::CalibratorRefusal::kIllConditioned) ==
                      MAGCAL_REFUSAL_ILL_CONDITIONED,
              "the C enums and the core's differ");

Calibrator* get(magcal_calibrator* c) {
  return std::launder(reinterpret_cast<Calibrator*>(c->bytes));
}
const Calibrator* get(const magcal_calibrator* c) {
  return std::launder(reinterpret_cast<const Calibrator*>(c->bytes));
}

CalibratorSettings to_core(const magcal_settings& s) {
  CalibratorSettings c;
  c.field_strength = s.field_strength;
  c.disturbance_tolerance = s.disturbance_tolerance;
  c.disturbance_smoothing = s.disturbance_smoothing;
  c.relearn_after = s.relearn_after;
  c.samples_per_slice = s.samples_per_slice;
  c.fit_interval = s.fit_interval;
  c.min_samples = s.min_samples;
  c.max_iterations = s.max_iterations;
  c.refresh_ms = s.refresh_ms;
  c.sample_period_ms = s.sample_period_ms;
  c.max_hard_iron_sigma_of_field = s.max_hard_iron_sigma_of_field;
  c.auto_outlier_fraction = s.auto_outlier_fraction;
  c.accept_margin = s.accept_margin;
  c.geometry_factor = s.geometry_factor;
  return c;
}

void to_c(const magcal::core::Calibration<float>& c, magcal_calibration* out) {
  for (int i = 0; i < 3; ++i) {
    out->hard_iron[i] = c.hard_iron(i);
    for (int j = 0; j < 3; ++j) out->soft_iron[3 * i + j] = c.soft_iron(i, j);
  }
  out->field_strength = c.field_strength;
  out->model = static_cast<int>(c.model);
}

}  // namespace

extern "C" {

void magcal_default_settings(magcal_settings* settings) {
  if (!settings) return;
  const CalibratorSettings d;
  settings->field_strength = d.field_strength;
  settings->disturbance_tolerance = d.disturbance_tolerance;
  settings->disturbance_smoothing = d.disturbance_smoothing;
  settings->relearn_after = d.relearn_after;
  settings->samples_per_slice = d.samples_per_slice;
  settings->fit_interval = d.fit_interval;
  settings->min_samples = d.min_samples;
  settings->max_iterations = d.max_iterations;
  settings->refresh_ms = d.refresh_ms;
  settings->sample_period_ms = d.sample_period_ms;
  settings->max_hard_iron_sigma_of_field = d.max_hard_iron_sigma_of_field;
  settings->auto_outlier_fraction = d.auto_outlier_fraction;
  settings->accept_margin = d.accept_margin;
  settings->geometry_factor = d.geometry_factor;
}

magcal_status magcal_init(magcal_calibrator* storage, const magcal_settings* settings) {
  if (!storage) return MAGCAL_ERR_ARGUMENT;
  magcal_settings s;
  magcal_default_settings(&s);
  if (settings) s = *settings;
  if (!(s.field_strength >= 0) || !(s.disturbance_tolerance > 0) ||
      !(s.disturbance_smoothing > 0 && s.disturbance_smoothing <= 1) || s.samples_per_slice == 0 ||
      !(s.accept_margin >= 0 && s.accept_margin < 1) || !(s.geometry_factor > 0) ||
      !(s.max_hard_iron_sigma_of_field > 0))
    return MAGCAL_ERR_ARGUMENT;
  ::new (static_cast<void*>(storage->bytes)) Calibrator(to_core(s));
  return MAGCAL_OK;
}

int magcal_add_sample(magcal_calibrator* cal, const float m_raw[3], uint32_t time_ms,
                      int has_time) {
  if (!cal || !m_raw) return MAGCAL_ERR_ARGUMENT;
  const Vec m(m_raw[0], m_raw[1], m_raw[2]);
  return static_cast<int>(has_time ? get(cal)->add_sample(m, time_ms) : get(cal)->add_sample(m));
}

int magcal_step(magcal_calibrator* cal) {
  if (!cal) return MAGCAL_ERR_ARGUMENT;
  return static_cast<int>(get(cal)->step());
}

magcal_status magcal_request_fit(magcal_calibrator* cal) {
  if (!cal) return MAGCAL_ERR_ARGUMENT;
  get(cal)->request_fit();
  return MAGCAL_OK;
}

magcal_status magcal_get_calibration(const magcal_calibrator* cal, magcal_calibration* out) {
  if (!cal || !out) return MAGCAL_ERR_ARGUMENT;
  const Calibrator* c = get(cal);
  if (!c->has_calibration()) return MAGCAL_ERR_NO_CALIBRATION;
  to_c(c->calibration(), out);
  return MAGCAL_OK;
}

magcal_status magcal_get_quality(const magcal_calibrator* cal, magcal_quality* out) {
  if (!cal || !out) return MAGCAL_ERR_ARGUMENT;
  const Calibrator* c = get(cal);
  const auto& q = c->quality();
  out->valid = q.valid ? 1 : 0;
  out->model = static_cast<int>(q.model);
  out->residual_sigma = q.residual_sigma;
  for (int i = 0; i < 3; ++i) out->hard_iron_sigma[i] = q.hard_iron_sigma(i);
  out->fit_samples = q.fit_samples;
  out->fit_cells = q.fit_cells;
  out->buffered = c->buffered();
  out->covered_cells = c->covered_cells();
  out->disturbed = c->disturbed() ? 1 : 0;
  out->field_error = c->field_error();
  out->busy = c->busy() ? 1 : 0;
  out->fits = q.fits;
  out->accepted = q.accepted;
  out->last_result = static_cast<int>(q.last_result);
  out->last_refusal = static_cast<int>(q.last_refusal);
  return MAGCAL_OK;
}

void magcal_apply(const magcal_calibration* calibration, const float m_raw[3], float m_cal[3]) {
  if (!calibration || !m_raw || !m_cal) return;
  const float d[3] = {m_raw[0] - calibration->hard_iron[0], m_raw[1] - calibration->hard_iron[1],
                      m_raw[2] - calibration->hard_iron[2]};
  float out[3];
  for (int i = 0; i < 3; ++i)
    out[i] = calibration->soft_iron[3 * i] * d[0] + calibration->soft_iron[3 * i + 1] * d[1] +
             calibration->soft_iron[3 * i + 2] * d[2];
  for (int i = 0; i < 3; ++i) m_cal[i] = out[i];
}

float magcal_heading_deg(const float m_cal[3], const float accel[3], int* reliable) {
  if (!m_cal) {
    if (reliable) *reliable = 0;
    return 0.0f;
  }
  const Vec m(m_cal[0], m_cal[1], m_cal[2]);
  const magcal::core::Heading h =
      accel ? magcal::core::tilt_compensated_heading<float>(m, Vec(accel[0], accel[1], accel[2]))
            : magcal::core::level_heading<float>(m);
  if (reliable)
    *reliable =
        h.reliable && std::fabs(h.attitude.pitch_deg) <= magcal::core::kMaxReliablePitchDeg ? 1 : 0;
  return static_cast<float>(h.heading_deg);
}

magcal_status magcal_field(double latitude_deg, double longitude_deg, double height_km,
                           double decimal_year, magcal_field_result* out) {
  if (!out) return MAGCAL_ERR_ARGUMENT;
  using magcal::core::GeomagModel;
  const auto wmm = magcal::core::model_validity(GeomagModel::kWmm2025);
  const GeomagModel model = decimal_year >= wmm.first_year && decimal_year <= wmm.last_year
                                ? GeomagModel::kWmm2025
                                : GeomagModel::kIgrf14;
  magcal::core::FieldResult r;
  const auto status = magcal::core::evaluate_field(
      model, magcal::core::GeodeticPoint{latitude_deg, longitude_deg, height_km}, decimal_year, &r);
  if (status != magcal::core::GeomagStatus::kOk &&
      status != magcal::core::GeomagStatus::kOutsideValidity)
    return MAGCAL_ERR_MODEL;
  out->north_nt = r.value.x_nt;
  out->east_nt = r.value.y_nt;
  out->down_nt = r.value.z_nt;
  out->horizontal_nt = r.value.h_nt;
  out->total_nt = r.value.f_nt;
  out->declination_deg = r.value.declination_deg;
  out->inclination_deg = r.value.inclination_deg;
  out->outside_validity = status == magcal::core::GeomagStatus::kOutsideValidity ? 1 : 0;
  return MAGCAL_OK;
}

size_t magcal_save(const magcal_calibrator* cal, void* out, size_t capacity) {
  if (!cal || !out) return 0;
  return get(cal)->save(static_cast<std::uint8_t*>(out), capacity);
}

magcal_status magcal_restore(magcal_calibrator* cal, const void* data, size_t size) {
  if (!cal || !data) return MAGCAL_ERR_ARGUMENT;
  using R = Calibrator::RestoreStatus;
  switch (get(cal)->restore(static_cast<const std::uint8_t*>(data), size)) {
    case R::kOk:
      return MAGCAL_OK;
    case R::kTooShort:
      return MAGCAL_ERR_STATE_SHORT;
    case R::kBadMagic:
      return MAGCAL_ERR_STATE_MAGIC;
    case R::kBadVersion:
      return MAGCAL_ERR_STATE_VERSION;
    case R::kBadSize:
      return MAGCAL_ERR_STATE_SIZE;
    case R::kBadCrc:
      return MAGCAL_ERR_STATE_CRC;
    case R::kBadValue:
      return MAGCAL_ERR_STATE_VALUE;
  }
  return MAGCAL_ERR_STATE_VALUE;
}

}  // extern "C"
