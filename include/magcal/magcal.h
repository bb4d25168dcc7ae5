/* magcal/magcal.h - the C API of magcal's firmware tier (C99; C++ may include it too).
 *
 * No C++ types, no heap, no exceptions: the caller provides the calibrator's storage, a
 * magcal_calibrator (MAGCAL_CALIBRATOR_BYTES bytes, aligned for any scalar type), as a static,
 * global or stack object. The implementation (src/capi/magcal_c.cpp, in magcal::core) checks at
 * compile time that the C++ calibrator fits in it.
 *
 * The model: m_cal = W (m_raw - b). b (hard iron, input units) is SUBTRACTED; W (soft iron) is
 * symmetric positive definite, stored row-major; |m_cal| = field_strength on the fitted ellipsoid.
 * Units are the sensor's own (counts, uT, ...): the calibrator assumes none.
 *
 * Frames: heading takes the calibrated field and the accelerometer's specific force in the NED
 * body frame (x forward, y right, z down; a level, still device reads (0, 0, -g)); see
 * docs/conventions.md.
 *
 * A typical loop (100 Hz):
 *     static magcal_calibrator cal;
 *     magcal_settings s; magcal_default_settings(&s); magcal_init(&cal, &s);
 *     for (;;) {
 *       magcal_add_sample(&cal, m_raw, now_ms, 1);
 *       magcal_step(&cal);                        (one bounded slice of the fit)
 *       if (magcal_get_calibration(&cal, &c)) magcal_apply(&c, m_raw, m_cal);
 *     }
 * See docs/embedded.md ("The C API").
 */
#ifndef MAGCAL_MAGCAL_H
#define MAGCAL_MAGCAL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** Bytes of a calibrator's storage (an upper bound of the C++ object's size, checked). */
#define MAGCAL_CALIBRATOR_BYTES 4096
/** Bytes of a saved state (magcal_save, magcal_restore). */
#define MAGCAL_STATE_BYTES 112

/** The calibrator's storage. Treat as opaque; the union only aligns it. */
typedef union magcal_calibrator {
  unsigned char bytes[MAGCAL_CALIBRATOR_BYTES];
  double align_double;
  uint64_t align_u64;
  void* align_pointer;
} magcal_calibrator;

/** Status codes of the calls that can fail. */
typedef enum magcal_status {
  MAGCAL_OK = 0,
  MAGCAL_ERR_ARGUMENT = -1,       /**< a null pointer or a value out of range */
  MAGCAL_ERR_NO_CALIBRATION = -2, /**< nothing accepted yet */
  MAGCAL_ERR_STATE_SHORT = -3,    /**< restore: fewer than MAGCAL_STATE_BYTES bytes */
  MAGCAL_ERR_STATE_MAGIC = -4,    /**< restore: not a magcal state */
  MAGCAL_ERR_STATE_VERSION = -5,  /**< restore: a state of another version */
  MAGCAL_ERR_STATE_SIZE = -6,     /**< restore: the blob's size field is wrong */
  MAGCAL_ERR_STATE_CRC = -7,      /**< restore: the CRC-32 does not match (corrupted) */
  MAGCAL_ERR_STATE_VALUE = -8, /**< restore: a value in it is not usable (not finite, W not SPD) */
  MAGCAL_ERR_MODEL = -9        /**< field: the place or date is outside what the model accepts */
} magcal_status;

/** Settings of the calibrator; magcal_default_settings fills the defaults (units on each). */
typedef struct magcal_settings {
  float field_strength;        /**< expected |m_cal|, input units; 0 = the fitted F */
  float disturbance_tolerance; /**< flag when the smoothed | |m_cal|/F - 1 | exceeds it (0.10) */
  float disturbance_smoothing; /**< weight of each sample in that average, (0, 1] (0.05) */
  uint32_t relearn_after;      /**< samples flagged before the buffer starts afresh (300) */
  uint16_t samples_per_slice;  /**< residual evaluations per magcal_step (16) */
  uint16_t fit_interval;       /**< samples stored between fits (100) */
  uint16_t min_samples;        /**< no fit from fewer buffered samples (40) */
  uint16_t max_iterations;     /**< Levenberg-Marquardt passes per model (20) */
  uint32_t refresh_ms;         /**< a full cell's older sample is renewed after this (2000) */
  uint32_t sample_period_ms;   /**< time between samples without a time stamp (10) */
  float max_hard_iron_sigma_of_field; /**< a model needs its b 1-sigma below this share of F */
  float auto_outlier_fraction; /**< robust loss when more samples lie beyond 5 sigma (0.005) */
  float accept_margin;         /**< a candidate must lower the buffer's cost by this share */
  float geometry_factor;       /**< geometry gate: spreads below this many sigmas are none */
} magcal_settings;

/** Model kinds, as magcal::core::ModelKind. */
typedef enum magcal_model {
  MAGCAL_MODEL_OFFSET = 0,   /**< W = s I */
  MAGCAL_MODEL_DIAGONAL = 1, /**< W diagonal */
  MAGCAL_MODEL_FULL = 2      /**< W symmetric */
} magcal_model;

/** A calibration: m_cal = W (m_raw - b). */
typedef struct magcal_calibration {
  float hard_iron[3];   /**< b, input units, subtracted */
  float soft_iron[9];   /**< W, row-major (soft_iron[3 * i + j] is row i, column j) */
  float field_strength; /**< F = expected |m_cal| (input units with det W = 1) */
  int model;            /**< a magcal_model */
} magcal_calibration;

/** The current calibration's figures and the state of the calibrator. */
typedef struct magcal_quality {
  int valid;                /**< 1 when a calibration has been accepted or restored */
  int model;                /**< its magcal_model */
  float residual_sigma;     /**< its residual standard deviation (robust), input units */
  float hard_iron_sigma[3]; /**< its predicted 1-sigma of b, input units */
  int fit_samples;          /**< samples its fit used */
  int fit_cells;            /**< cells of the 100 they covered */
  int buffered;             /**< samples in the buffer now */
  int covered_cells;        /**< cells the buffer covers now */
  int disturbed;            /**< 1 while |m_cal| is outside the expected field */
  float field_error;        /**< the smoothed | |m_cal|/F - 1 | */
  int busy;                 /**< 1 while a fit is running */
  uint32_t fits;            /**< fits ended */
  uint32_t accepted;        /**< calibrations accepted */
  int last_result;          /**< a magcal_step_result: how the last fit ended */
  int last_refusal;         /**< a magcal_refusal: why the last fit gave no candidate */
} magcal_quality;

/** What magcal_add_sample did. */
typedef enum magcal_sample_result {
  MAGCAL_SAMPLE_STORED = 0,    /**< in the buffer */
  MAGCAL_SAMPLE_FROZEN = 1,    /**< checked, not stored: a fit is running */
  MAGCAL_SAMPLE_DISTURBED = 2, /**< checked, not stored: the disturbance flag is up */
  MAGCAL_SAMPLE_REJECTED = 3   /**< not finite or zero: ignored */
} magcal_sample_result;

/** What magcal_step did. */
typedef enum magcal_step_result {
  MAGCAL_STEP_IDLE = 0,     /**< no fit running */
  MAGCAL_STEP_WORKING = 1,  /**< one slice done, the fit goes on */
  MAGCAL_STEP_ACCEPTED = 2, /**< the fit ended; its calibration is now the current one */
  MAGCAL_STEP_KEPT = 3,     /**< the fit ended; the current calibration was better and stays */
  MAGCAL_STEP_REFUSED = 4   /**< the fit ended without a usable calibration */
} magcal_step_result;

/** Why the last fit gave no calibration. */
typedef enum magcal_refusal {
  MAGCAL_REFUSAL_NONE = 0,
  MAGCAL_REFUSAL_TOO_FEW_SAMPLES = 1,
  MAGCAL_REFUSAL_GEOMETRY = 2, /**< identical, collinear or planar samples */
  MAGCAL_REFUSAL_FIT_FAILED = 3,
  MAGCAL_REFUSAL_ILL_CONDITIONED = 4
} magcal_refusal;

/** The field of the geomagnetic model at a place and date. */
typedef struct magcal_field_result {
  double north_nt, east_nt, down_nt; /**< X, Y, Z, nT */
  double horizontal_nt, total_nt;    /**< H, F, nT */
  double declination_deg;            /**< D, east of true north */
  double inclination_deg;            /**< I, dip, positive down */
  int outside_validity;              /**< 1 when the date is outside the model's validity */
} magcal_field_result;

/** Fills *settings with the defaults. */
void magcal_default_settings(magcal_settings* settings);

/** Initialises the calibrator in *storage (settings null: the defaults). */
magcal_status magcal_init(magcal_calibrator* storage, const magcal_settings* settings);

/** One raw sample (input units). has_time 0: stamped sample_period_ms after the previous one;
 * else at time_ms (any origin, wraps at 2^32 ms). Returns a magcal_sample_result, or
 * MAGCAL_ERR_ARGUMENT for a null pointer. Bounded work (no fit runs here). */
int magcal_add_sample(magcal_calibrator* cal, const float m_raw[3], uint32_t time_ms, int has_time);

/** One bounded slice of the running fit. Returns a magcal_step_result (or MAGCAL_ERR_ARGUMENT). */
int magcal_step(magcal_calibrator* cal);

/** Starts a fit now when none is running. */
magcal_status magcal_request_fit(magcal_calibrator* cal);

/** The current calibration; MAGCAL_ERR_NO_CALIBRATION when none has been accepted. */
magcal_status magcal_get_calibration(const magcal_calibrator* cal, magcal_calibration* out);

/** The current calibration's figures and the calibrator's state. */
magcal_status magcal_get_quality(const magcal_calibrator* cal, magcal_quality* out);

/** m_cal = W (m_raw - b). m_cal may alias m_raw. */
void magcal_apply(const magcal_calibration* calibration, const float m_raw[3], float m_cal[3]);

/** Tilt-compensated magnetic heading, degrees clockwise from magnetic north in [0, 360), from
 * the calibrated field and the accelerometer's specific force (NED body frame; accel null: the
 * device is taken as level). *reliable (may be null) is 0 beyond 80 degrees of pitch or with no
 * horizontal field. Add the declination for true heading. */
float magcal_heading_deg(const float m_cal[3], const float accel[3], int* reliable);

/** The World Magnetic Model 2025 (IGRF-14 outside 2025-2030) at a geodetic place (degrees, km
 * above the WGS-84 ellipsoid) and decimal year (2025.5 = July 2025). */
magcal_status magcal_field(double latitude_deg, double longitude_deg, double height_km,
                           double decimal_year, magcal_field_result* out);

/** Writes the state (MAGCAL_STATE_BYTES bytes: a versioned blob with a CRC-32) to out. Returns
 * the bytes written, 0 when capacity is too small or an argument is null. */
size_t magcal_save(const magcal_calibrator* cal, void* out, size_t capacity);

/** Restores a state written by magcal_save (the calibration and its quality; the buffer refills
 * from new samples). On any error the calibrator is unchanged. */
magcal_status magcal_restore(magcal_calibrator* cal, const void* data, size_t size);

#ifdef __cplusplus
}
#endif

#endif /* MAGCAL_MAGCAL_H */
