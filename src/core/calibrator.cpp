#include "magcal/core/calibrator.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "linear_solve.hpp"
#include "magcal/core/coverage.hpp"
#include "magcal/core/robust_scale.hpp"

// Why a Levenberg-Marquardt of its own and not core::fit_ml / fit_ml_auto: those run a whole fit
// in one call (unbounded work for a 100 Hz loop) and accumulate in double, which a
// single-precision FPU (Cortex-M4F) executes in software, tens of times slower. This one minimises
// the same cost (the geometric residual of ml_fit.hpp, the same parametrisation theta = [b, w] of
// ml_parametrization.hpp) in float, one slice of at most samples_per_slice residuals per step(),
// with its sums kept in the Calibrator (fixed memory, no heap). The selection rule (BIC) and the
// robust rule (`auto`: Cauchy at 2.3849 sigma when more than auto_outlier_fraction lie beyond 5
// sigma) are the desktop's.

namespace magcal::core {
namespace {

constexpr std::uint16_t kUsed = 0x8000;
constexpr std::uint16_t kTimeMask = 0x7FFF;
constexpr int kTimeShift = 6;  // stamps in units of 64 ms
constexpr float kCauchyTuning = 2.3849f;
constexpr float kFarSigmas = 5.0f;
constexpr float kLambdaMax = 1e10f;
constexpr float kStandardErrorTolerance = 0.02f;  // as MlFitOptions::standard_error_tolerance
constexpr float kCostTolerance = 1e-6f;           // float: ml_fit's 1e-12 is below rounding
constexpr float kStepTolerance = 1e-6f;

constexpr int shape_count(int model) {
  return model == 0 ? 1 : model == 1 ? 3 : 6;
}
constexpr ModelKind kind_of(int model) {
  return model == 0 ? ModelKind::kOffset : model == 1 ? ModelKind::kDiagonal : ModelKind::kFull;
}

// W_u from the shape parameters (ml_parametrization.hpp's shape_matrix, in float).
Matrix3<float> shape_matrix(const float* w, int k) {
  Matrix3<float> m = Matrix3<float>::Zero();
  if (k == 1) {
    m.diagonal().setConstant(w[0]);
    return m;
  }
  m(0, 0) = w[0];
  m(1, 1) = w[1];
  m(2, 2) = w[2];
  if (k == 6) {
    m(1, 2) = m(2, 1) = w[3];
    m(0, 2) = m(2, 0) = w[4];
    m(0, 1) = m(1, 0) = w[5];
  }
  return m;
}

// sym_j(a, c) = a^T E_j c (ml_parametrization.hpp).
inline float sym(const Vector3<float>& a, const Vector3<float>& c, int k, int j) {
  if (k == 1) return a.dot(c);
  switch (j) {
    case 0:
    case 1:
    case 2:
      return a(j) * c(j);
    case 3:
      return a(1) * c(2) + a(2) * c(1);
    case 4:
      return a(0) * c(2) + a(2) * c(0);
    default:
      return a(0) * c(1) + a(1) * c(0);
  }
}

constexpr int tri(int i, int j) {
  return i * (i + 1) / 2 + j;
}  // lower triangle, j <= i

// The normal equations of an n-parameter model (n = 4, 6, 9) as one 9 x 9 system: the unused
// rows and columns are the identity times the mean of the used diagonal, so that they decouple
// and pass solve_spd's pivot-ratio test. One solver instantiation instead of three keeps the
// flash small.
Eigen::Matrix<float, 9, 9> unpack(const std::array<float, 45>& p, int n) {
  Eigen::Matrix<float, 9, 9> m = Eigen::Matrix<float, 9, 9>::Zero();
  float mean = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j <= i; ++j) m(i, j) = m(j, i) = p[static_cast<std::size_t>(tri(i, j))];
    mean += m(i, i);
  }
  mean = mean > 0 ? mean / static_cast<float>(n) : 1.0f;
  for (int i = n; i < 9; ++i) m(i, i) = mean;
  return m;
}

Eigen::Matrix<float, 9, 1> gradient(const std::array<float, 9>& jtr, int n) {
  Eigen::Matrix<float, 9, 1> g = Eigen::Matrix<float, 9, 1>::Zero();
  for (int i = 0; i < n; ++i) g(i) = -jtr[static_cast<std::size_t>(i)];
  return g;
}

// The damped step (J^T J + lambda diag(J^T J)) delta = -J^T r; false when singular.
bool damped_step_for(int n, const std::array<float, 45>& jtj, const std::array<float, 9>& jtr,
                     float lambda, std::array<float, 9>* delta) {
  Eigen::Matrix<float, 9, 9> a = unpack(jtj, n);
  a.diagonal().head(n) *= 1.0f + lambda;
  Eigen::Matrix<float, 9, 1> x;
  if (!detail::solve_spd<float, 9>(a, gradient(jtr, n), &x)) return false;
  for (int i = 0; i < 9; ++i) (*delta)[static_cast<std::size_t>(i)] = i < n ? x(i) : 0.0f;
  return true;
}

// The Newton decrement g^T (J^T J)^-1 g / 2 (ml_fit.cpp, decrement_converged); -1 when singular.
float decrement_for(int n, const std::array<float, 45>& jtj, const std::array<float, 9>& jtr) {
  const Eigen::Matrix<float, 9, 1> g = gradient(jtr, n);
  Eigen::Matrix<float, 9, 1> x;
  if (!detail::solve_spd<float, 9>(unpack(jtj, n), g, &x)) return -1.0f;
  return 0.5f * g.dot(x);
}

// The diagonal of (J^T J)^-1 over b, for the uncertainty; zero where decrement_for would find the
// system singular. One factorisation and three solves (before, two factorisations): the decrement's
// solve is not repeated, its finiteness is that of the gradient (a finite gradient through a
// factorisation that passed spd_usable's condition test gives a finite solution).
Vector3<float> b_inverse_diagonal(int n, const std::array<float, 45>& jtj,
                                  const std::array<float, 9>& jtr) {
  Vector3<float> d = Vector3<float>::Zero();
  const Eigen::LDLT<Eigen::Matrix<float, 9, 9>> ldlt(unpack(jtj, n));
  if (!detail::spd_usable<float, 9>(ldlt) || !gradient(jtr, n).allFinite()) return d;
  for (int i = 0; i < 3; ++i) {
    Eigen::Matrix<float, 9, 1> e = Eigen::Matrix<float, 9, 1>::Zero();
    e(i) = 1.0f;
    d(i) = ldlt.solve(e)(i);
  }
  return d;
}

// Cauchy rho(r) = t^2 / 2 log(1 + (r / t)^2) and its IRLS weight 1 / (1 + (r / t)^2); t = 0:
// least squares.
inline float rho(float r, float t, float* weight) {
  if (!(t > 0)) {
    *weight = 1.0f;
    return 0.5f * r * r;
  }
  const float q = (r / t) * (r / t);
  *weight = 1.0f / (1.0f + q);
  return 0.5f * t * t * std::log1p(q);
}

// CRC-32 (IEEE 802.3, reflected, polynomial 0xEDB88320), bit by bit: no table in flash.
std::uint32_t crc32(const std::uint8_t* data, std::size_t size) {
  std::uint32_t crc = 0xFFFFFFFFu;
  for (std::size_t i = 0; i < size; ++i) {
    crc ^= data[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xEDB88320u & (0u - (crc & 1u)));
  }
  return ~crc;
}

void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint32_t get_u32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
void put_f32(std::uint8_t* p, float f) {
  std::uint32_t v;
  std::memcpy(&v, &f, 4);
  put_u32(p, v);
}
float get_f32(const std::uint8_t* p) {
  const std::uint32_t v = get_u32(p);
  float f;
  std::memcpy(&f, &v, 4);
  return f;
}

// The blob's layout (little-endian): magic, version (u16), size (u16), model (u8), flags (u8),
// 2 reserved, b (3 f32), W (9 f32, row-major), F, residual sigma, b sigma (3), fit samples (u32),
// fit cells (u32), accepted (u32), 16 reserved, CRC-32 of everything before it.
constexpr std::uint8_t kMagic[4] = {'M', 'G', 'C', 'L'};
constexpr std::size_t kCrcOffset = Calibrator::kStateBytes - 4;

}  // namespace

void Calibrator::reset(const CalibratorSettings& settings) {
  settings_ = settings;
  settings_.samples_per_slice = std::max<std::uint16_t>(settings_.samples_per_slice, 1);
  settings_.max_iterations = std::max<std::uint16_t>(settings_.max_iterations, 1);
  settings_.min_samples = std::max<std::uint16_t>(settings_.min_samples, 10);
  if (!(settings_.disturbance_smoothing > 0 && settings_.disturbance_smoothing <= 1))
    settings_.disturbance_smoothing = 0.05f;
  stamp_.fill(0);
  current_ = Calibration<float>{};
  quality_ = CalibratorQuality{};
  fit_ = Fit{};
  min_ = max_ = Vector3<float>::Zero();
  time_ms_ = 0;
  seen_ = 0;
  stored_since_fit_ = 0;
  disturbed_run_ = 0;
  field_error_ = 0;
  candidate_cost_ = 0;
  disturbed_ = false;
  relearning_ = false;
  clear_pending_ = false;
  fit_requested_ = false;
  trusted_.fill(0);
}

int Calibrator::cell_of(const Vector3<float>& m_raw) const {
  // Before a calibration, and while relearning (the offset may have moved far), the middle of
  // the extremes seen; else the current offset.
  const Vector3<float> centre =
      quality_.valid && !relearning_ ? current_.hard_iron : Vector3<float>(0.5f * (min_ + max_));
  const Vector3<float> d = m_raw - centre;
  return CoverageMap::cell_of_in<float>(d.x(), d.y(), d.z());
}

bool Calibrator::trusted(int cell) const {
  return cell >= 0 && (trusted_[static_cast<std::size_t>(cell >> 3)] >> (cell & 7)) & 1u;
}

void Calibrator::update_disturbance(const Vector3<float>& m_raw, int cell) {
  const float expected =
      settings_.field_strength > 0 ? settings_.field_strength : current_.field_strength;
  if (!quality_.valid || !(expected > 0)) return;
  const float e = std::fabs(current_.apply(m_raw).norm() / expected - 1.0f);
  field_error_ += settings_.disturbance_smoothing * (e - field_error_);
  disturbed_ = field_error_ > settings_.disturbance_tolerance;
  if (!disturbed_) {
    disturbed_run_ = 0;
    relearning_ = false;
    return;
  }
  // Only directions the current calibration was fitted on can show that it no longer fits:
  // elsewhere it is an extrapolation, and those samples extend the buffer instead.
  if (!trusted(cell)) return;
  ++disturbed_run_;
  if (!relearning_ && disturbed_run_ >= settings_.relearn_after) {
    // The current calibration no longer fits what the sensor reads: learn afresh (step() drops
    // the buffer and any running fit; the current calibration stays until a new one is accepted).
    relearning_ = true;
    clear_pending_ = true;
    seen_ = 0;  // the extremes start afresh with the next sample
  }
}

void Calibrator::store(const Vector3<float>& m_raw, int cell) {
  const std::uint16_t now = static_cast<std::uint16_t>((time_ms_ >> kTimeShift) & kTimeMask);
  const std::size_t first = static_cast<std::size_t>(cell) * kSlotsPerCell;
  std::size_t slot = first;
  // An empty slot first; else the older when it is older than refresh_ms; else the nearer.
  int oldest = -1, nearest = -1;
  std::uint16_t oldest_age = 0;
  float nearest_d2 = std::numeric_limits<float>::infinity();
  bool empty = false;
  for (int k = 0; k < kSlotsPerCell; ++k) {
    const std::size_t s = first + static_cast<std::size_t>(k);
    if (!(stamp_[s] & kUsed)) {
      slot = s;
      empty = true;
      break;
    }
    const std::uint16_t age = static_cast<std::uint16_t>((now - stamp_[s]) & kTimeMask);
    if (oldest < 0 || age > oldest_age) {
      oldest = k;
      oldest_age = age;
    }
    const float d2 = (samples_[s] - m_raw).squaredNorm();
    if (d2 < nearest_d2) {
      nearest_d2 = d2;
      nearest = k;
    }
  }
  if (!empty) {
    const std::uint32_t refresh = settings_.refresh_ms >> kTimeShift;
    slot = first + static_cast<std::size_t>(oldest_age > refresh ? oldest : nearest);
  }
  samples_[slot] = m_raw;
  stamp_[slot] = static_cast<std::uint16_t>(kUsed | now);
}

SampleResult Calibrator::add_sample(const Vector3<float>& m_raw, std::uint32_t time_ms) {
  if (!m_raw.allFinite() || m_raw.isZero(0.0f)) return SampleResult::kRejected;
  time_ms_ = time_ms;
  if (seen_ == 0) {
    min_ = max_ = m_raw;
  } else {
    min_ = min_.cwiseMin(m_raw);
    max_ = max_.cwiseMax(m_raw);
  }
  ++seen_;
  const int cell = cell_of(m_raw);
  if (cell < 0) return SampleResult::kRejected;
  update_disturbance(m_raw, cell);
  // Disturbed samples are kept out of the buffer where the calibration is trusted (a passing
  // magnet must not pull it), unless the buffer is being relearnt.
  if (clear_pending_ || (disturbed_ && !relearning_ && trusted(cell)))
    return SampleResult::kDisturbed;
  if (fit_.phase != Fit::Phase::kIdle) return SampleResult::kFrozen;
  store(m_raw, cell);
  ++stored_since_fit_;
  return SampleResult::kStored;
}

SampleResult Calibrator::add_sample(const Vector3<float>& m_raw) {
  return add_sample(m_raw, time_ms_ + settings_.sample_period_ms);
}

bool Calibrator::busy() const {
  return fit_.phase != Fit::Phase::kIdle;
}

void Calibrator::request_fit() {
  if (fit_.phase == Fit::Phase::kIdle) fit_requested_ = true;
}

int Calibrator::buffered() const {
  int n = 0;
  for (const auto s : stamp_) n += (s & kUsed) ? 1 : 0;
  return n;
}

int Calibrator::covered_cells() const {
  int n = 0;
  for (int c = 0; c < kCells; ++c) {
    bool any = false;
    for (int k = 0; k < kSlotsPerCell; ++k)
      any = any || (stamp_[static_cast<std::size_t>(c * kSlotsPerCell + k)] & kUsed);
    n += any ? 1 : 0;
  }
  return n;
}

int Calibrator::export_buffer(BufferedSample* out, int capacity) const {
  int n = 0;
  for (int s = 0; s < kSlots && n < capacity; ++s) {
    if (!(stamp_[static_cast<std::size_t>(s)] & kUsed)) continue;
    out[n].m_raw = samples_[static_cast<std::size_t>(s)];
    out[n].cell = s / kSlotsPerCell;
    ++n;
  }
  return n;
}

// ---- the fit, one slice at a time -------------------------------------------------------------

void Calibrator::start_fit() {
  fit_ = Fit{};
  fit_requested_ = false;
  stored_since_fit_ = 0;
  fit_.phase = Fit::Phase::kGather;
  fit_.cursor = 0;
  fit_.count = 0;
  fit_.gather.fill(0);
  // The reference the scatter is taken about: the first buffered sample (float sums of
  // differences keep their digits where sums of raw counts in the thousands would not).
  for (int s = 0; s < kSlots; ++s)
    if (stamp_[static_cast<std::size_t>(s)] & kUsed) {
      fit_.reference = samples_[static_cast<std::size_t>(s)];
      break;
    }
}

// The pass of the current phase over up to samples_per_slice buffered samples (and at most all
// kSlots slots); true when it reached the end of the buffer.
bool Calibrator::run_pass_slice() {
  Fit& f = fit_;
  const int k = shape_count(f.model), n = 3 + k;
  const Vector3<float> b(f.trial[0], f.trial[1], f.trial[2]);
  const Matrix3<float> w = shape_matrix(&f.trial[3], k);
  const float inv_scale = 1.0f / f.scale;
  const float t = f.robust ? kCauchyTuning * f.sigma : 0.0f;
  int done = 0;
  while (f.cursor < kSlots && done < settings_.samples_per_slice) {
    const std::size_t s = f.cursor++;
    if (!(stamp_[s] & kUsed)) continue;
    ++done;
    const Vector3<float>& x = samples_[s];
    if (f.phase == Fit::Phase::kGather) {
      const Vector3<float> d = x - f.reference;
      f.gather[0] += d.x();
      f.gather[1] += d.y();
      f.gather[2] += d.z();
      f.gather[3] += d.x() * d.x();
      f.gather[4] += d.y() * d.y();
      f.gather[5] += d.z() * d.z();
      f.gather[6] += d.y() * d.z();
      f.gather[7] += d.x() * d.z();
      f.gather[8] += d.x() * d.y();
      ++f.count;
      continue;
    }
    if (f.phase == Fit::Phase::kCompare) {
      // The current calibration's cost on the buffer, with the candidate's loss (input units).
      float weight;
      f.acc_cost += rho(geometric_residual<float>(current_, x), f.compare_t, &weight);
      continue;
    }
    // r = (|y| - 1) / g and its gradient (ml_fit.cpp, accumulate), normalised units.
    const Vector3<float> v = (x - f.center) * inv_scale - b;
    const Vector3<float> y = w * v;
    const float ny = y.norm();
    if (!(ny > 0)) continue;
    const float inv_ny = 1.0f / ny;
    const Vector3<float> u = y * inv_ny;
    const Vector3<float> z = w * u;
    const float g = z.norm();
    const float inv_g = 1.0f / g;
    const float r = (ny - 1.0f) * inv_g;
    if (f.phase == Fit::Phase::kHistogram) {
      const float a = std::fabs(r);
      if (a < f.hist_lo) {
        f.hist_below += 1.0f;
      } else if (a < f.hist_hi) {
        const int bin =
            std::min(static_cast<int>((a - f.hist_lo) / (f.hist_hi - f.hist_lo) * f.hist.size()),
                     static_cast<int>(f.hist.size()) - 1);
        ++f.hist[static_cast<std::size_t>(bin)];
      }
      if (a > f.far_threshold) f.acc_far += 1.0f;
      continue;
    }
    const Vector3<float> wz = w * z;
    const Vector3<float> p = wz - u * u.dot(wz);
    const Vector3<float> wp = w * p;
    const float r_g = r * inv_g;
    float jac[9];
    for (int i = 0; i < 3; ++i) jac[i] = ((r_g * inv_ny) * wp(i) - z(i)) * inv_g;
    for (int j = 0; j < k; ++j)
      jac[3 + j] = (sym(u, v, k, j) - r_g * (sym(z, u, k, j) + inv_ny * sym(p, v, k, j))) * inv_g;
    float weight;
    f.acc_cost += rho(r, t, &weight);
    const float sw = std::sqrt(weight);
    for (int i = 0; i < n; ++i) jac[i] *= sw;
    const float rw = sw * r;
    for (int i = 0; i < n; ++i) {
      f.acc_jtr[static_cast<std::size_t>(i)] += jac[i] * rw;
      for (int j = 0; j <= i; ++j)
        f.acc_jtj[static_cast<std::size_t>(tri(i, j))] += jac[i] * jac[j];
    }
  }
  return f.cursor >= kSlots;
}

void Calibrator::begin_pass(Fit::Phase phase) {
  fit_.phase = phase;
  fit_.cursor = 0;
  fit_.acc_jtj.fill(0);
  fit_.acc_jtr.fill(0);
  fit_.acc_cost = 0;
  fit_.acc_far = 0;
}

// After the gather pass: normalisation, geometry, the offset model's start.
void Calibrator::end_gather() {
  Fit& f = fit_;
  const float n = f.count;
  if (f.count < settings_.min_samples) {
    end_fit(CalibratorRefusal::kTooFewSamples);
    return;
  }
  const Vector3<float> mean_d(f.gather[0] / n, f.gather[1] / n, f.gather[2] / n);
  Matrix3<float> cov;
  cov(0, 0) = f.gather[3] / n - mean_d.x() * mean_d.x();
  cov(1, 1) = f.gather[4] / n - mean_d.y() * mean_d.y();
  cov(2, 2) = f.gather[5] / n - mean_d.z() * mean_d.z();
  cov(1, 2) = cov(2, 1) = f.gather[6] / n - mean_d.y() * mean_d.z();
  cov(0, 2) = cov(2, 0) = f.gather[7] / n - mean_d.x() * mean_d.z();
  cov(0, 1) = cov(1, 0) = f.gather[8] / n - mean_d.x() * mean_d.y();
  f.center = f.reference + mean_d;
  const float trace = cov.trace();
  if (!(trace > 0) || !std::isfinite(trace)) {
    f.geometry = GeometryKind::kIdentical;
    end_fit(CalibratorRefusal::kGeometry);
    return;
  }
  f.scale = std::sqrt(trace);
  Eigen::SelfAdjointEigenSolver<Matrix3<float>> eig;
  eig.computeDirect(cov);
  for (int i = 0; i < 3; ++i)
    f.spread[static_cast<std::size_t>(i)] = std::sqrt(std::max(eig.eigenvalues()(2 - i), 0.0f));
  // The offset model from the sphere about the mean: b_n = 0, |v_n| ~ 1 (the RMS radius is 1).
  f.model = 0;
  f.trial.fill(0);
  f.trial[3] = 1.0f;
  start_model();
}

void Calibrator::start_model() {
  Fit& f = fit_;
  f.iteration = 0;
  f.lambda = 1e-3f;
  f.trial_is_start = true;
  begin_pass(Fit::Phase::kPass);
}

// After a pass at the trial point: take it or not, then the next step or the end of the model.
void Calibrator::end_pass() {
  Fit& f = fit_;
  if (f.trial_is_start) {
    f.trial_is_start = false;
    f.theta = f.trial;
    f.cur_jtj = f.acc_jtj;
    f.cur_jtr = f.acc_jtr;
    f.cur_cost = f.acc_cost;
    if (!std::isfinite(f.cur_cost)) {
      finish_model(FitStatus::kNonFinite);
      return;
    }
    f.phase = Fit::Phase::kSolve;
    return;
  }
  ++f.iteration;
  std::array<float, 9> delta{};
  for (int i = 0; i < 9; ++i)
    delta[static_cast<std::size_t>(i)] =
        f.trial[static_cast<std::size_t>(i)] - f.theta[static_cast<std::size_t>(i)];
  float dn = 0, tn = 0;
  for (int i = 0; i < 9; ++i) {
    dn += delta[static_cast<std::size_t>(i)] * delta[static_cast<std::size_t>(i)];
    tn += f.theta[static_cast<std::size_t>(i)] * f.theta[static_cast<std::size_t>(i)];
  }
  const bool small_step = std::sqrt(dn) <= kStepTolerance * (std::sqrt(tn) + kStepTolerance);
  if (std::isfinite(f.acc_cost) && f.acc_cost < f.cur_cost) {
    const float decrease = (f.cur_cost - f.acc_cost) / f.cur_cost;
    f.theta = f.trial;
    f.cur_jtj = f.acc_jtj;
    f.cur_jtr = f.acc_jtr;
    f.cur_cost = f.acc_cost;
    f.lambda = std::max(f.lambda * 0.1f, 1e-7f);
    if (small_step || decrease < kCostTolerance) {
      finish_model(FitStatus::kConverged);
      return;
    }
  } else {
    f.lambda *= 10.0f;
    if (small_step || f.lambda > kLambdaMax) {  // no direction lowers the cost: a minimum
      finish_model(FitStatus::kConverged);
      return;
    }
  }
  if (f.iteration >= settings_.max_iterations) {
    finish_model(FitStatus::kMaxIterations);
    return;
  }
  // After an accepted step the stopping rule is tested at the new point; after a rejected one
  // the point is unchanged and only lambda grew: straight to the next damped step.
  f.phase = f.theta == f.trial ? Fit::Phase::kSolve : Fit::Phase::kStep;
}

// One solve: the stopping rule on the Newton decrement, else the damped step and its trial pass.
void Calibrator::solve_step() {
  Fit& f = fit_;
  const int n = 3 + shape_count(f.model);
  const float dec = decrement_for(n, f.cur_jtj, f.cur_jtr);
  if (dec < 0) {
    finish_model(f.iteration == 0 ? FitStatus::kDegenerate : FitStatus::kConverged);
    return;
  }
  const float dof = static_cast<float>(f.count) - static_cast<float>(n);
  const float var = f.robust ? f.sigma * f.sigma : dof > 0 ? 2.0f * f.cur_cost / dof : 0.0f;
  if (f.cur_cost <= 1e-20f * f.count || dec <= kCostTolerance * f.cur_cost ||
      2.0f * dec <= kStandardErrorTolerance * kStandardErrorTolerance * var) {
    finish_model(FitStatus::kConverged);
    return;
  }
  f.phase = Fit::Phase::kStep;  // the damped step in the next slice (one factorisation each)
}

// The damped step and the pass at its trial point.
void Calibrator::damped_step() {
  Fit& f = fit_;
  const int n = 3 + shape_count(f.model);
  std::array<float, 9> delta{};
  if (!damped_step_for(n, f.cur_jtj, f.cur_jtr, f.lambda, &delta)) {
    // A singular damped system raises lambda and is tried again in the next slice.
    f.lambda *= 10.0f;
    if (f.lambda > kLambdaMax) finish_model(FitStatus::kDegenerate);
    return;
  }
  f.trial = f.theta;
  for (int i = 0; i < n; ++i)
    f.trial[static_cast<std::size_t>(i)] += delta[static_cast<std::size_t>(i)];
  if (!(shape_matrix(&f.trial[3], shape_count(f.model)).determinant() > 0)) {
    // Outside the positive-definite cone: a rejected step (ml_fit.cpp does the same).
    f.lambda *= 10.0f;
    ++f.iteration;
    if (f.lambda > kLambdaMax || f.iteration >= settings_.max_iterations)
      finish_model(FitStatus::kConverged);
    return;
  }
  begin_pass(Fit::Phase::kPass);
}

// A model's least-squares (or robust) run ended with status.
void Calibrator::finish_model(FitStatus status) {
  Fit& f = fit_;
  const int m = f.model;
  const std::size_t mi = static_cast<std::size_t>(m);
  if (!usable(status)) {
    f.ok[mi] = false;
    f.status = status;
    next_model();
    return;
  }
  if (!f.robust) {
    // The robust decision: the median |r| and the samples beyond 5 robust sigma (histogram pass).
    const float rms = std::sqrt(2.0f * f.cur_cost / std::max<float>(f.count, 1));
    f.hist.fill(0);
    f.hist_below = 0;
    f.hist_lo = 0;
    f.hist_hi = 3.0f * rms;
    f.histogram_level = 0;
    f.far_threshold = std::numeric_limits<float>::infinity();
    f.trial = f.theta;
    if (rms > 0) {
      begin_pass(Fit::Phase::kHistogram);
      return;
    }
    f.sigma = 0;
  }
  record_model(status);
}

// After a histogram pass: zoom in, or decide on the robust loss.
void Calibrator::end_histogram() {
  Fit& f = fit_;
  const float half = 0.5f * f.count;
  float cum = f.hist_below;
  int bin = 0;
  for (; bin < static_cast<int>(f.hist.size()) - 1 &&
         cum + f.hist[static_cast<std::size_t>(bin)] < half;
       ++bin)
    cum += f.hist[static_cast<std::size_t>(bin)];
  const float width = (f.hist_hi - f.hist_lo) / f.hist.size();
  const float in_bin = f.hist[static_cast<std::size_t>(bin)];
  const float median = f.hist_lo + (bin + (in_bin > 0 ? (half - cum) / in_bin : 0.5f)) * width;
  if (f.histogram_level == 0) {
    // A second, finer pass within the median's bin; it also counts the far samples.
    f.histogram_level = 1;
    f.far_threshold = kFarSigmas * 1.4826f * median;
    f.hist_below = cum;
    f.hist_lo = f.hist_lo + bin * width;
    f.hist_hi = f.hist_lo + width;
    f.hist.fill(0);
    f.trial = f.theta;
    begin_pass(Fit::Phase::kHistogram);
    return;
  }
  f.sigma = 1.4826f * median;
  const bool contaminated = f.acc_far > settings_.auto_outlier_fraction * f.count;
  if (contaminated && f.sigma > 0) {
    // Cauchy from the least-squares solution, its scale held (one round).
    f.robust = 1;
    f.trial = f.theta;
    start_model();
    return;
  }
  record_model(FitStatus::kConverged);
}

// Stores the model's result in input units with its figures, then the next model.
void Calibrator::record_model(FitStatus status) {
  Fit& f = fit_;
  const int m = f.model, k = shape_count(m), n = 3 + k;
  const std::size_t mi = static_cast<std::size_t>(m);
  const Matrix3<float> wu = shape_matrix(&f.theta[3], k);
  Eigen::SelfAdjointEigenSolver<Matrix3<float>> eig;
  eig.computeDirect(wu);
  if (!(eig.eigenvalues().minCoeff() > 0)) {
    f.ok[mi] = false;
    f.status = FitStatus::kNotAnEllipsoid;
    next_model();
    return;
  }
  Calibration<float> c;
  c.hard_iron = f.center + f.scale * Vector3<float>(f.theta[0], f.theta[1], f.theta[2]);
  c.soft_iron = wu / f.scale;
  c.field_strength = 1.0f;
  c.model = kind_of(m);
  c = c.with_unit_determinant();
  const Vector3<float> b_inv = b_inverse_diagonal(n, f.cur_jtj, f.cur_jtr);
  const float dof = static_cast<float>(f.count) - static_cast<float>(n);
  const float sigma_n = f.robust ? f.sigma : dof > 0 ? std::sqrt(2.0f * f.cur_cost / dof) : 0.0f;
  f.result[mi] = c;
  f.cost[mi] = f.cur_cost;
  f.noise[mi] = sigma_n * f.scale;
  f.b_sigma[mi] = (sigma_n * f.scale) * b_inv.cwiseMax(0.0f).cwiseSqrt();
  f.loss_t[mi] = f.robust ? kCauchyTuning * f.sigma * f.scale : 0.0f;
  f.ok[mi] = c.soft_iron.allFinite() && c.hard_iron.allFinite() && f.b_sigma[mi].allFinite();
  f.status = status;
  next_model();
}

void Calibrator::next_model() {
  Fit& f = fit_;
  if (f.model == 2) {
    choose();
    return;
  }
  // The next model starts from this one's solution (or, when it failed, from the last usable).
  const int k_prev = shape_count(f.model);
  std::array<float, 9> start = f.theta;
  f.model = static_cast<std::uint8_t>(f.model + 1);
  const int k = shape_count(f.model);
  if (k_prev == 1) {
    start[4] = start[5] = start[3];
  }
  for (int j = (k_prev == 1 ? 3 : k_prev); j < k; ++j) start[static_cast<std::size_t>(3 + j)] = 0;
  f.trial = start;
  f.robust = 0;
  f.sigma = 0;
  start_model();
}

// The geometry gate, then the lowest BIC among the eligible models, then the comparison with
// the current calibration.
void Calibrator::choose() {
  Fit& f = fit_;
  {
    // The noise level is the residual sigma of the best-fitting model (a sphere's residual on an
    // ellipsoid is the shape error, not the noise); without any model, rounding alone decides.
    float noise = std::numeric_limits<float>::infinity();
    for (int m = 0; m < 3; ++m)
      if (f.ok[static_cast<std::size_t>(m)])
        noise = std::min(noise, f.noise[static_cast<std::size_t>(m)]);
    SampleGeometry g;
    g.samples = f.count;
    for (int i = 0; i < 3; ++i) g.spread(i) = f.spread[static_cast<std::size_t>(i)];
    f.geometry = classify_geometry(g, std::isfinite(noise) ? static_cast<double>(noise) : 0.0,
                                   static_cast<double>(settings_.geometry_factor));
    if (f.geometry != GeometryKind::kVolume) {
      end_fit(CalibratorRefusal::kGeometry);
      return;
    }
  }
  const float n = f.count;
  float best = std::numeric_limits<float>::infinity();
  int chosen = -1;
  for (int m = 0; m < 3; ++m) {
    const std::size_t mi = static_cast<std::size_t>(m);
    if (!f.ok[mi]) continue;
    const float field = f.result[mi].field_strength;
    if (!(f.b_sigma[mi].maxCoeff() <= settings_.max_hard_iron_sigma_of_field * field)) continue;
    const float mse = std::max(2.0f * f.cost[mi] / n, 1e-12f);
    const float bic =
        n * std::log(mse) + static_cast<float>(parameter_count(kind_of(m))) * std::log(n);
    if (bic < best) {
      best = bic;
      chosen = m;
    }
  }
  if (chosen < 0) {
    end_fit(f.ok[0] || f.ok[1] || f.ok[2] ? CalibratorRefusal::kIllConditioned
                                          : CalibratorRefusal::kFitFailed);
    return;
  }
  f.chosen = static_cast<std::uint8_t>(chosen);
  const std::size_t ci = static_cast<std::size_t>(chosen);
  candidate_cost_ = f.cost[ci] * f.scale * f.scale;
  if (!quality_.valid) {
    accept();
    return;
  }
  f.compare_t = f.loss_t[ci];
  begin_pass(Fit::Phase::kCompare);
}

void Calibrator::accept() {
  Fit& f = fit_;
  const std::size_t ci = f.chosen;
  current_ = f.result[ci];
  quality_.valid = true;
  quality_.model = current_.model;
  quality_.residual_sigma = f.noise[ci];
  quality_.hard_iron_sigma = f.b_sigma[ci];
  quality_.fit_samples = f.count;
  quality_.fit_cells = covered_cells();
  ++quality_.accepted;
  // The directions the calibration was fitted on (the buffer is frozen while a fit runs).
  trusted_.fill(0);
  for (int s = 0; s < kSlots; ++s)
    if (stamp_[static_cast<std::size_t>(s)] & kUsed) {
      const int cell = s / kSlotsPerCell;
      trusted_[static_cast<std::size_t>(cell >> 3)] |= static_cast<std::uint8_t>(1u << (cell & 7));
    }
  // A new calibration defines the expected field afresh.
  field_error_ = 0;
  disturbed_ = false;
  disturbed_run_ = 0;
  relearning_ = false;
  end_fit(CalibratorRefusal::kNone, StepResult::kAccepted);
}

void Calibrator::end_fit(CalibratorRefusal refusal, StepResult result) {
  quality_.last_refusal = refusal;
  quality_.last_result = refusal != CalibratorRefusal::kNone ? StepResult::kRefused : result;
  quality_.last_status = fit_.status;
  quality_.last_geometry = fit_.geometry;
  ++quality_.fits;
  fit_.phase = Fit::Phase::kIdle;
  stored_since_fit_ = 0;
}

StepResult Calibrator::step() {
  if (clear_pending_) {
    // Relearning: the buffer and any running fit are dropped (bounded: kSlots stores).
    stamp_.fill(0);
    fit_.phase = Fit::Phase::kIdle;
    clear_pending_ = false;
    stored_since_fit_ = 0;
    return StepResult::kWorking;
  }
  Fit& f = fit_;
  switch (f.phase) {
    case Fit::Phase::kIdle: {
      const bool due = fit_requested_ || stored_since_fit_ >= settings_.fit_interval;
      if (!due) return StepResult::kIdle;
      start_fit();
      return StepResult::kWorking;
    }
    case Fit::Phase::kSolve:
      solve_step();
      break;
    case Fit::Phase::kStep:
      damped_step();
      break;
    // A pass's slices scan the buffer; the slice after the last one ends the pass (its
    // solve, histogram or comparison), so that no slice does both.
    case Fit::Phase::kGather:
      if (f.cursor < kSlots)
        run_pass_slice();
      else
        end_gather();
      break;
    case Fit::Phase::kPass:
      if (f.cursor < kSlots)
        run_pass_slice();
      else
        end_pass();
      break;
    case Fit::Phase::kHistogram:
      if (f.cursor < kSlots)
        run_pass_slice();
      else
        end_histogram();
      break;
    case Fit::Phase::kCompare:
      if (f.cursor < kSlots) {
        run_pass_slice();
      } else {
        // Better: it fits what the sensor reads now clearly better than the current one (on the
        // same buffer, with the same loss), or it is clearly better determined (its predicted
        // hard-iron sigma is lower: more samples, wider coverage).
        const float keep = 1.0f - settings_.accept_margin;
        const float current_cost = f.acc_cost;
        const float candidate_sigma = f.b_sigma[f.chosen].norm();
        if (candidate_cost_ < keep * current_cost ||
            candidate_sigma < keep * quality_.hard_iron_sigma.norm())
          accept();
        else
          end_fit(CalibratorRefusal::kNone, StepResult::kKept);
      }
      break;
  }
  return f.phase == Fit::Phase::kIdle ? quality_.last_result : StepResult::kWorking;
}

// ---- state -------------------------------------------------------------------------------------

std::size_t Calibrator::save(std::uint8_t* out, std::size_t capacity) const {
  if (!out || capacity < kStateBytes) return 0;
  std::uint8_t* p = out;
  std::memset(p, 0, kStateBytes);
  std::memcpy(p, kMagic, 4);
  p[4] = static_cast<std::uint8_t>(kStateVersion & 0xFF);
  p[5] = static_cast<std::uint8_t>(kStateVersion >> 8);
  p[6] = static_cast<std::uint8_t>(kStateBytes & 0xFF);
  p[7] = static_cast<std::uint8_t>(kStateBytes >> 8);
  p[8] = static_cast<std::uint8_t>(current_.model);
  p[9] = quality_.valid ? 1 : 0;
  std::size_t o = 12;
  for (int i = 0; i < 3; ++i, o += 4) put_f32(p + o, current_.hard_iron(i));
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j, o += 4) put_f32(p + o, current_.soft_iron(i, j));
  put_f32(p + o, current_.field_strength);
  o += 4;
  put_f32(p + o, quality_.residual_sigma);
  o += 4;
  for (int i = 0; i < 3; ++i, o += 4) put_f32(p + o, quality_.hard_iron_sigma(i));
  put_u32(p + o, static_cast<std::uint32_t>(quality_.fit_samples));
  o += 4;
  put_u32(p + o, static_cast<std::uint32_t>(quality_.fit_cells));
  o += 4;
  put_u32(p + o, quality_.accepted);
  put_u32(p + kCrcOffset, crc32(p, kCrcOffset));
  return kStateBytes;
}

Calibrator::RestoreStatus Calibrator::restore(const std::uint8_t* data, std::size_t size) {
  if (!data || size < kStateBytes) return RestoreStatus::kTooShort;
  if (std::memcmp(data, kMagic, 4) != 0) return RestoreStatus::kBadMagic;
  const unsigned version = data[4] | (data[5] << 8);
  if (version != kStateVersion) return RestoreStatus::kBadVersion;
  const unsigned bytes = data[6] | (data[7] << 8);
  if (bytes != kStateBytes) return RestoreStatus::kBadSize;
  if (get_u32(data + kCrcOffset) != crc32(data, kCrcOffset)) return RestoreStatus::kBadCrc;
  Calibration<float> c;
  CalibratorQuality q = quality_;
  if (data[8] > static_cast<std::uint8_t>(ModelKind::kFull) || data[9] > 1)
    return RestoreStatus::kBadValue;
  c.model = static_cast<ModelKind>(data[8]);
  q.valid = data[9] == 1;
  std::size_t o = 12;
  for (int i = 0; i < 3; ++i, o += 4) c.hard_iron(i) = get_f32(data + o);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j, o += 4) c.soft_iron(i, j) = get_f32(data + o);
  c.field_strength = get_f32(data + o);
  o += 4;
  q.residual_sigma = get_f32(data + o);
  o += 4;
  for (int i = 0; i < 3; ++i, o += 4) q.hard_iron_sigma(i) = get_f32(data + o);
  q.fit_samples = static_cast<int>(get_u32(data + o));
  o += 4;
  q.fit_cells = static_cast<int>(get_u32(data + o));
  o += 4;
  q.accepted = get_u32(data + o);
  if (!c.hard_iron.allFinite() || !c.soft_iron.allFinite() || !(c.field_strength > 0) ||
      !std::isfinite(c.field_strength) || !q.hard_iron_sigma.allFinite() ||
      !std::isfinite(q.residual_sigma))
    return RestoreStatus::kBadValue;
  if (!(c.soft_iron - c.soft_iron.transpose()).isZero(1e-5f * c.soft_iron.norm()))
    return RestoreStatus::kBadValue;
  const Eigen::LLT<Matrix3<float>> llt(c.soft_iron);
  if (llt.info() != Eigen::Success) return RestoreStatus::kBadValue;
  q.model = c.model;
  trusted_.fill(0xFF);  // a restored calibration is taken to hold in every direction
  current_ = c;
  quality_ = q;
  field_error_ = 0;
  disturbed_ = false;
  disturbed_run_ = 0;
  return RestoreStatus::kOk;
}

}  // namespace magcal::core
