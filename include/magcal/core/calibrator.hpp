// magcal/core/calibrator.hpp - the on-device calibrator: a direction-binned buffer that keeps
// learning, a fit that advances in bounded slices, and an acceptance rule.
//
// Firmware tier, float, fixed memory: no heap, no exceptions, no I/O, no clocks (the caller passes
// time stamps or the sample period). One Calibrator is 3,976 bytes (sizeof) on x86_64 and on the
// Cortex-M4F, 2,800 of them the buffer (docs/embedded.md).
//
// The model is the library's (calibration.hpp): m_cal = W (m_raw - b), b subtracted, W symmetric
// positive definite, |m_cal| = F on the fitted ellipsoid.
//
// Buffer. The sphere of directions is cut into the 100 equal-area cells of coverage.hpp; each
// cell keeps kSlotsPerCell raw float samples with a 15-bit time stamp. A sample's direction is that
// of m_raw - b, with b the current calibration's offset (before the first calibration, and while
// relearning: the middle of the per-axis minimum and maximum seen). A new sample goes into an
// empty slot of its cell; when the cell is full it replaces the older slot when that one is older
// than refresh_ms, and otherwise the slot nearer to it (so that the cell's samples stay apart and
// stale ones are renewed). The buffer therefore stays spread over the directions the device has
// visited and fresh where it is visited again.
//
// Fit. Every fit_interval stored samples a fit starts; step() advances it by one slice: at most
// samples_per_slice residual evaluations (a pass over the buffer is several slices), or one 9 x 9
// factorisation with its solves, or the bookkeeping at the end of a pass. A 100 Hz loop that calls
// step() once per sample therefore never stalls. While a fit runs the buffer is frozen (samples
// are checked against the current calibration and counted, but not stored). The fit:
//   1. one pass: the samples' mean, RMS radius and scatter (normalisation and geometry);
//   2. the offset model (W = s I) by Levenberg-Marquardt on the geometric residual (ml_fit.hpp's
//      cost and parametrisation, in float), from b = the buffer's mean; then the diagonal model
//      from the offset solution, the full model from the diagonal one;
//   3. the robust loss as the desktop's `auto`: after each least-squares solution, when more than
//      auto_outlier_fraction of the samples lie beyond 5 robust sigma, a Cauchy refinement at
//      t = 2.3849 sigma (sigma = 1.4826 median |r|, by two histogram passes);
//   4. the geometry gate (geometry.hpp, classify_geometry, with the noise of the best-fitting
//      model): identical, collinear or planar buffers are refused (no calibration from them);
//   5. the model with the lowest BIC = N ln(2 cost / N) + k ln N (model_selection.hpp), among
//      those whose predicted hard-iron 1-sigma is within max_hard_iron_sigma_of_field of F.
//
// Acceptance. The candidate replaces the current calibration when there is none, when its robust
// cost on the buffer is lower than the current calibration's on the same buffer (same loss) by
// more than accept_margin (the current one no longer fits what the sensor reads), or when its
// predicted hard-iron sigma is lower than the current one's by more than accept_margin (it is
// better determined: more samples, wider coverage). Otherwise the current one is kept (kKept).
//
// Disturbance. disturbed() is true while the smoothed relative field error
// e = EMA of | |m_cal| / F_expected - 1 | exceeds disturbance_tolerance (F_expected =
// settings.field_strength, or the current calibration's F). While disturbed, samples in the cells
// the current calibration was fitted on are not stored (a passing magnet must not pull the
// buffer); samples in other cells are (there the calibration is an extrapolation, and they extend
// the coverage). When relearn_after consecutive samples in those cells were disturbed, the
// current calibration is taken to no longer fit the sensor (a magnet fixed to the board, a
// re-mount): the buffer starts afresh (its old samples are dropped by the next step(); the current
// calibration is kept and used until a new one is accepted) and samples are stored again.
//
// State. save() writes the current calibration, its quality and its counters as a versioned
// little-endian blob of kStateBytes bytes ending with a CRC-32; restore() refuses a blob with a
// wrong magic, version, size or CRC, or with values that are not a calibration (not finite, W not
// symmetric positive definite), and then changes nothing. The sample buffer is not saved (it
// refills in seconds of motion, and a flash page or an EEPROM is small).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>

#include "magcal/core/calibration.hpp"
#include "magcal/core/geometry.hpp"
#include "magcal/core/types.hpp"

namespace magcal::core {

struct CalibratorSettings {
  /// Expected |m_cal| (input units) for the disturbance flag; 0 = the current calibration's F.
  float field_strength = 0.0f;
  /// disturbed() when the smoothed | |m_cal| / F - 1 | exceeds this (0.1 = 10 %).
  float disturbance_tolerance = 0.10f;
  /// Weight of each sample in the smoothed field error (exponential moving average, (0, 1]).
  float disturbance_smoothing = 0.05f;
  /// Samples with disturbed() before the buffer is started afresh (a new calibration is learnt).
  std::uint32_t relearn_after = 300;
  /// Residual evaluations per step() (the work of one slice grows linearly with it).
  std::uint16_t samples_per_slice = 16;
  /// Samples stored between the end of one fit and the start of the next.
  std::uint16_t fit_interval = 100;
  /// No fit with fewer buffered samples than this.
  std::uint16_t min_samples = 40;
  /// Levenberg-Marquardt iterations per model (each is one pass over the buffer).
  std::uint16_t max_iterations = 20;
  /// A full cell's older slot is replaced when older than this; else the nearer one.
  std::uint32_t refresh_ms = 2000;
  /// Time between samples when add_sample is given no time stamp (100 Hz: 10).
  std::uint32_t sample_period_ms = 10;
  /// A model is eligible only while its predicted hard-iron 1-sigma is below this share of F.
  float max_hard_iron_sigma_of_field = 0.02f;
  /// Robust loss: Cauchy when more than this share of the samples lie beyond 5 sigma.
  float auto_outlier_fraction = 0.005f;
  /// A candidate must lower the robust cost on the buffer by more than this share to replace the
  /// current calibration.
  float accept_margin = 0.05f;
  /// Geometry gate: a spread below this many noise sigmas counts as none (geometry.hpp).
  float geometry_factor = 3.0f;
};

/// What add_sample() did with a sample.
enum class SampleResult {
  kStored,     ///< in the buffer
  kFrozen,     ///< checked, not stored: a fit is running
  kDisturbed,  ///< checked, not stored: disturbed() is true
  kRejected,   ///< not finite, or zero: ignored entirely
};

/// What step() did.
enum class StepResult {
  kIdle,      ///< no fit running; nothing done
  kWorking,   ///< one slice done; the fit goes on
  kAccepted,  ///< the fit ended and its calibration replaced the current one
  kKept,      ///< the fit ended; the current calibration was kept (the candidate was not better)
  kRefused,   ///< the fit ended without a usable candidate (last_refusal says why)
};

/// Why the last fit gave no candidate.
enum class CalibratorRefusal {
  kNone,            ///< the last fit gave a candidate (or no fit has ended)
  kTooFewSamples,   ///< fewer than min_samples buffered
  kGeometry,        ///< the buffer is identical, collinear or planar (last_geometry)
  kFitFailed,       ///< Levenberg-Marquardt found no usable solution (last_status)
  kIllConditioned,  ///< no model's predicted hard-iron sigma is within the limit
};

constexpr const char* to_string(CalibratorRefusal r) {
  switch (r) {
    case CalibratorRefusal::kNone:
      return "none";
    case CalibratorRefusal::kTooFewSamples:
      return "too_few_samples";
    case CalibratorRefusal::kGeometry:
      return "geometry";
    case CalibratorRefusal::kFitFailed:
      return "fit_failed";
    case CalibratorRefusal::kIllConditioned:
      return "ill_conditioned";
  }
  return "unknown";
}

/// The current calibration's figures and the outcome of the last fit.
struct CalibratorQuality {
  bool valid = false;  ///< a calibration has been accepted (or restored)
  ModelKind model = ModelKind::kOffset;
  /// The residual standard deviation of the accepted fit (robust scale), input units.
  float residual_sigma = 0.0f;
  /// Predicted 1-sigma of b of the accepted fit, input units.
  Vector3<float> hard_iron_sigma = Vector3<float>::Zero();
  int fit_samples = 0;  ///< samples the accepted fit used
  int fit_cells = 0;    ///< cells they covered
  // The last fit, whatever its outcome.
  StepResult last_result = StepResult::kIdle;
  CalibratorRefusal last_refusal = CalibratorRefusal::kNone;
  FitStatus last_status = FitStatus::kTooFewSamples;
  GeometryKind last_geometry = GeometryKind::kIdentical;
  std::uint32_t fits = 0;      ///< fits ended
  std::uint32_t accepted = 0;  ///< calibrations accepted
};

/// One buffered sample (read by export_buffer, for tests and logging).
struct BufferedSample {
  Vector3<float> m_raw = Vector3<float>::Zero();
  int cell = -1;
};

class Calibrator {
 public:
  static constexpr int kCells = 100;
  static constexpr int kSlotsPerCell = 2;
  static constexpr int kSlots = kCells * kSlotsPerCell;
  /// Size of the blob save() writes and restore() reads.
  static constexpr std::size_t kStateBytes = 112;
  static constexpr std::uint16_t kStateVersion = 1;

  explicit Calibrator(const CalibratorSettings& settings = {}) { reset(settings); }

  /// Forgets everything (buffer, calibration, counters) and takes new settings.
  void reset(const CalibratorSettings& settings);

  /// One raw sample (input units), stamped with time_ms (any origin, wraps at 2^32 ms).
  SampleResult add_sample(const Vector3<float>& m_raw, std::uint32_t time_ms);
  /// One raw sample, stamped sample_period_ms after the previous one.
  SampleResult add_sample(const Vector3<float>& m_raw);

  /// One bounded slice of the running fit (none running: kIdle, nothing done).
  StepResult step();
  /// True while a fit is in progress (step() has work to do).
  bool busy() const;
  /// Starts a fit now (when none is running), without waiting for fit_interval samples.
  void request_fit();

  /// The current calibration; has_calibration() false: the identity (b = 0, W = I, F = 1).
  const Calibration<float>& calibration() const { return current_; }
  bool has_calibration() const { return quality_.valid; }
  const CalibratorQuality& quality() const { return quality_; }

  /// The current calibration applied to a raw sample.
  Vector3<float> apply(const Vector3<float>& m_raw) const { return current_.apply(m_raw); }

  /// True while the smoothed |m_cal| is outside the expected field (see the top).
  bool disturbed() const { return disturbed_; }
  /// The smoothed relative field error the flag is raised on.
  float field_error() const { return field_error_; }

  /// Samples in the buffer and the cells they cover.
  int buffered() const;
  int covered_cells() const;
  /// Copies up to `capacity` buffered samples to out; returns how many were copied.
  int export_buffer(BufferedSample* out, int capacity) const;

  /// Writes kStateBytes bytes to out (capacity >= kStateBytes); returns the bytes written, 0 when
  /// capacity is too small.
  std::size_t save(std::uint8_t* out, std::size_t capacity) const;
  /// Why restore() refused a blob.
  enum class RestoreStatus { kOk, kTooShort, kBadMagic, kBadVersion, kBadSize, kBadCrc, kBadValue };
  /// Restores a calibration saved by save(); on any failure nothing changes.
  RestoreStatus restore(const std::uint8_t* data, std::size_t size);

 private:
  // The running fit's state: the pass over the buffer and the model being fitted.
  struct Fit {
    enum class Phase : std::uint8_t { kIdle, kGather, kPass, kSolve, kStep, kHistogram, kCompare };
    Phase phase = Phase::kIdle;
    std::uint8_t model = 0;   // 0 offset, 1 diagonal, 2 full
    std::uint8_t robust = 0;  // 1 while the Cauchy refinement runs
    std::uint8_t histogram_level = 0;
    std::uint8_t chosen = 0;
    bool trial_is_start = false;  // the pass evaluates a start point (nothing to compare with)
    std::uint16_t cursor = 0;     // next slot of the pass
    std::uint16_t iteration = 0;
    std::uint16_t count = 0;  // samples in the buffer at the start
    float lambda = 1e-3f;
    // Normalisation (x_n = (x - center) / scale), scatter and spreads, from the gather pass.
    Vector3<float> reference = Vector3<float>::Zero();
    Vector3<float> center = Vector3<float>::Zero();
    float scale = 1.0f;
    std::array<float, 9> gather{};  // sum d, sum d d^T (6) about the reference
    std::array<float, 3> spread{};
    // theta = [b (3), w (up to 6)], normalised units: the current point and the trial.
    std::array<float, 9> theta{};
    std::array<float, 9> trial{};
    // Sums at theta (cur) and at the trial (acc): J^T J lower triangle, J^T r, cost.
    std::array<float, 45> cur_jtj{};
    std::array<float, 9> cur_jtr{};
    float cur_cost = 0.0f;
    std::array<float, 45> acc_jtj{};
    std::array<float, 9> acc_jtr{};
    float acc_cost = 0.0f;
    float acc_far = 0.0f;  // samples beyond far_threshold (the robust decision)
    // The robust loss's scale (normalised units) and the histogram of |r| for its median.
    float sigma = 0.0f;
    float far_threshold = 0.0f;
    float hist_lo = 0.0f, hist_hi = 0.0f, hist_below = 0.0f;
    std::array<std::uint16_t, 32> hist{};
    float compare_t = 0.0f;  // the candidate's loss threshold, input units (0: least squares)
    // Per model: its result (input units) and figures.
    std::array<Calibration<float>, 3> result{};
    std::array<float, 3> cost{};    // sum rho, normalised units
    std::array<float, 3> noise{};   // residual sigma, input units
    std::array<float, 3> loss_t{};  // Cauchy threshold, input units; 0: least squares
    std::array<Vector3<float>, 3> b_sigma{};
    std::array<bool, 3> ok{};
    GeometryKind geometry = GeometryKind::kIdentical;
    FitStatus status = FitStatus::kTooFewSamples;
  };

  int cell_of(const Vector3<float>& m_raw) const;
  void store(const Vector3<float>& m_raw, int cell);
  void update_disturbance(const Vector3<float>& m_raw, int cell);
  bool trusted(int cell) const;
  void start_fit();
  void begin_pass(Fit::Phase phase);
  bool run_pass_slice();
  void end_gather();
  void start_model();
  void end_pass();
  void solve_step();
  void damped_step();
  void finish_model(FitStatus status);
  void end_histogram();
  void record_model(FitStatus status);
  void next_model();
  void choose();
  void accept();
  void end_fit(CalibratorRefusal refusal, StepResult result = StepResult::kRefused);

  CalibratorSettings settings_{};
  // The buffer: kSlotsPerCell slots per cell, a slot in use when its stamp's top bit is set.
  std::array<Vector3<float>, kSlots> samples_{};
  std::array<std::uint16_t, kSlots> stamp_{};  // 15 bits of time in units of 64 ms, top bit: used
  Calibration<float> current_{};
  CalibratorQuality quality_{};
  Fit fit_{};
  Vector3<float> min_ = Vector3<float>::Zero();  // per-axis extremes (binning before a calibration)
  Vector3<float> max_ = Vector3<float>::Zero();
  std::uint32_t time_ms_ = 0;
  std::uint32_t seen_ = 0;              // finite samples since the extremes were reset
  std::uint32_t stored_since_fit_ = 0;  // samples stored since the last fit ended
  std::uint32_t disturbed_run_ = 0;     // consecutive samples with the flag up
  float field_error_ = 0.0f;
  float candidate_cost_ = 0.0f;
  bool disturbed_ = false;
  bool relearning_ = false;     // the buffer was started afresh; stores while disturbed
  bool clear_pending_ = false;  // step() drops the buffer
  bool fit_requested_ = false;
  std::array<std::uint8_t, (kCells + 7) / 8> trusted_{};  // cells the current calibration fitted
};

}  // namespace magcal::core
