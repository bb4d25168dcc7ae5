/* The C API (include/magcal/magcal.h) from a C99 program (-std=c99 -Wall -Wextra -Werror
 * -pedantic): a simulated 100 Hz tumble with a known hard and soft iron, heading on the worked
 * example of docs/conventions.md, the WMM2025 report's first test point, and the state's round
 * trip and refusals. Exit status 0 when every check holds; each failure is printed. The same
 * program runs on the host (CTest) and on the Cortex-M4F under QEMU. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "magcal/magcal.h"

/* The storage is exactly MAGCAL_CALIBRATOR_BYTES (the implementation checks that the calibrator
 * fits in it). */
typedef char
    magcal_storage_size_check[sizeof(magcal_calibrator) == MAGCAL_CALIBRATOR_BYTES ? 1 : -1];

static int failures = 0;

static void check(int ok, const char* what, double got, double want) {
  if (!ok) {
    ++failures;
    printf("FAIL %s: got %.6g, expected %.6g\n", what, got, want);
  }
}

/* xorshift64* and Box-Muller: a deterministic normal deviate without the C library's rand(). */
static unsigned long long rng_state = 0x9E3779B97F4A7C15ull;
static double uniform01(void) {
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return (double)((rng_state * 2685821657736338717ull) >> 11) * (1.0 / 9007199254740992.0);
}
static double normal(void) {
  const double u = uniform01(), v = uniform01();
  return sqrt(-2.0 * log(u > 0 ? u : 1e-300)) * cos(6.283185307179586 * v);
}

/* A uniformly random rotation (a normalised quaternion of four normal deviates) applied as
 * R^T v: the world field seen in the body. */
static void random_body_field(const double world[3], double body[3]) {
  double q[4], n = 0, r[3][3];
  int i, j;
  for (i = 0; i < 4; ++i) {
    q[i] = normal();
    n += q[i] * q[i];
  }
  n = sqrt(n);
  for (i = 0; i < 4; ++i) q[i] /= n;
  r[0][0] = 1 - 2 * (q[2] * q[2] + q[3] * q[3]);
  r[0][1] = 2 * (q[1] * q[2] - q[0] * q[3]);
  r[0][2] = 2 * (q[1] * q[3] + q[0] * q[2]);
  r[1][0] = 2 * (q[1] * q[2] + q[0] * q[3]);
  r[1][1] = 1 - 2 * (q[1] * q[1] + q[3] * q[3]);
  r[1][2] = 2 * (q[2] * q[3] - q[0] * q[1]);
  r[2][0] = 2 * (q[1] * q[3] - q[0] * q[2]);
  r[2][1] = 2 * (q[2] * q[3] + q[0] * q[1]);
  r[2][2] = 1 - 2 * (q[1] * q[1] + q[2] * q[2]);
  for (i = 0; i < 3; ++i) {
    body[i] = 0;
    for (j = 0; j < 3; ++j) body[i] += r[j][i] * world[j];
  }
}

static magcal_calibrator cal; /* static storage, as firmware would hold it */

int main(void) {
  /* Truth: m_raw = b + A f + noise, A symmetric positive definite (the distortion; W = A^-1
   * up to scale), F = 50, noise 0.5 per axis (1 % of F). */
  const double b[3] = {120.0, -45.0, 80.0};
  const double a[3][3] = {{1.10, 0.05, -0.03}, {0.05, 0.92, 0.02}, {-0.03, 0.02, 1.00}};
  const double world[3] = {25.0, 0.0, 43.30127018922193}; /* F = 50, dip 60 degrees */
  magcal_settings s;
  magcal_calibration c;
  magcal_quality q;
  magcal_field_result field;
  unsigned char blob[MAGCAL_STATE_BYTES];
  float m_raw[3], m_cal[3];
  int i, k, reliable = 0, accepted = 0;
  double worst = 0;

  magcal_default_settings(&s);
  check(magcal_init(&cal, &s) == MAGCAL_OK, "magcal_init", 0, 0);
  check(magcal_get_calibration(&cal, &c) == MAGCAL_ERR_NO_CALIBRATION, "no calibration yet", 0, 0);
  check(magcal_init(NULL, &s) == MAGCAL_ERR_ARGUMENT, "magcal_init(NULL)", 0, 0);

  for (i = 0; i < 3000; ++i) { /* 30 s at 100 Hz, one slice of work per sample */
    double f[3];
    random_body_field(world, f);
    for (k = 0; k < 3; ++k)
      m_raw[k] = (float)(b[k] + a[k][0] * f[0] + a[k][1] * f[1] + a[k][2] * f[2] + 0.5 * normal());
    if (magcal_add_sample(&cal, m_raw, 0, 0) < 0) check(0, "magcal_add_sample", 0, 0);
    if (magcal_step(&cal) == MAGCAL_STEP_ACCEPTED) ++accepted;
  }
  while (magcal_step(&cal) == MAGCAL_STEP_WORKING) {
  }
  check(accepted >= 1, "calibrations accepted", accepted, 1);
  check(magcal_get_calibration(&cal, &c) == MAGCAL_OK, "magcal_get_calibration", 0, 0);
  check(magcal_get_quality(&cal, &q) == MAGCAL_OK && q.valid == 1, "quality valid", q.valid, 1);
  for (k = 0; k < 3; ++k) {
    check(fabs(c.hard_iron[k] - b[k]) < 0.5, "hard iron (1 % of F)", c.hard_iron[k], b[k]);
    check(q.hard_iron_sigma[k] > 0 && q.hard_iron_sigma[k] < 0.5, "hard iron sigma",
          q.hard_iron_sigma[k], 0.1);
  }
  check(c.model == MAGCAL_MODEL_FULL, "model (rotated soft iron)", c.model, MAGCAL_MODEL_FULL);
  check(q.covered_cells >= 90, "covered cells", q.covered_cells, 100);
  check(q.disturbed == 0, "not disturbed", q.disturbed, 0);

  /* Applied to noise-free samples the field is round: |m_cal| = F within 1 %. */
  for (i = 0; i < 100; ++i) {
    double f[3], n;
    random_body_field(world, f);
    for (k = 0; k < 3; ++k)
      m_raw[k] = (float)(b[k] + a[k][0] * f[0] + a[k][1] * f[1] + a[k][2] * f[2]);
    magcal_apply(&c, m_raw, m_cal);
    n = sqrt((double)m_cal[0] * m_cal[0] + (double)m_cal[1] * m_cal[1] +
             (double)m_cal[2] * m_cal[2]);
    if (fabs(n / c.field_strength - 1.0) > worst) worst = fabs(n / c.field_strength - 1.0);
  }
  check(worst < 0.01, "| |m_cal| / F - 1 | on noise-free samples", worst, 0.01);

  /* Heading: docs/conventions.md's worked example (east, pitch 10, roll 20) and level cases. */
  {
    const float m_body[3] = {-7.519f, -8.907f, 48.622f};
    const float accel[3] = {1.703f, -3.304f, -9.078f};
    const float level_north[3] = {25.0f, 0.0f, 43.3f};
    const float level_west[3] = {0.0f, 25.0f, 43.3f};
    const float h = magcal_heading_deg(m_body, accel, &reliable);
    check(fabs(h - 90.0) < 0.05 && reliable == 1, "tilt-compensated heading", h, 90.0);
    check(fabs(magcal_heading_deg(level_north, NULL, NULL)) < 1e-4, "level heading north",
          magcal_heading_deg(level_north, NULL, NULL), 0.0);
    check(fabs(magcal_heading_deg(level_west, NULL, NULL) - 270.0) < 1e-3, "level heading west",
          magcal_heading_deg(level_west, NULL, NULL), 270.0);
  }

  /* WMM2025 report, first point: 2025.0, 80 N, 0 E, 0 km: X 6521.6, Y 145.9, Z 54791.5 nT,
   * D 1.28, I 83.21 degrees (printed to 0.1 nT and 0.01 degree). */
  check(magcal_field(80.0, 0.0, 0.0, 2025.0, &field) == MAGCAL_OK, "magcal_field", 0, 0);
  check(fabs(field.north_nt - 6521.6) < 0.06, "X nT", field.north_nt, 6521.6);
  check(fabs(field.east_nt - 145.9) < 0.06, "Y nT", field.east_nt, 145.9);
  check(fabs(field.down_nt - 54791.5) < 0.06, "Z nT", field.down_nt, 54791.5);
  check(fabs(field.declination_deg - 1.28) < 0.006, "D deg", field.declination_deg, 1.28);
  check(fabs(field.inclination_deg - 83.21) < 0.006, "I deg", field.inclination_deg, 83.21);
  check(field.outside_validity == 0, "within validity", field.outside_validity, 0);
  check(magcal_field(91.0, 0.0, 0.0, 2025.0, &field) == MAGCAL_ERR_MODEL, "latitude 91 refused", 0,
        0);

  /* State: round trip, then a flipped bit (CRC) and another version refused. */
  check(magcal_save(&cal, blob, sizeof blob - 1) == 0, "save into a short buffer", 0, 0);
  check(magcal_save(&cal, blob, sizeof blob) == MAGCAL_STATE_BYTES, "magcal_save", 0, 0);
  {
    static magcal_calibrator other;
    magcal_calibration c2;
    unsigned char bad[MAGCAL_STATE_BYTES];
    magcal_init(&other, NULL);
    memcpy(bad, blob, sizeof bad);
    bad[20] ^= 0x01;
    check(magcal_restore(&other, bad, sizeof bad) == MAGCAL_ERR_STATE_CRC, "flipped bit refused", 0,
          0);
    memcpy(bad, blob, sizeof bad);
    bad[4] = (unsigned char)(bad[4] + 1);
    check(magcal_restore(&other, bad, sizeof bad) == MAGCAL_ERR_STATE_VERSION,
          "other version refused", 0, 0);
    check(magcal_restore(&other, blob, sizeof blob - 1) == MAGCAL_ERR_STATE_SHORT,
          "short blob refused", 0, 0);
    check(magcal_get_calibration(&other, &c2) == MAGCAL_ERR_NO_CALIBRATION,
          "refusals change nothing", 0, 0);
    check(magcal_restore(&other, blob, sizeof blob) == MAGCAL_OK, "magcal_restore", 0, 0);
    check(magcal_get_calibration(&other, &c2) == MAGCAL_OK && memcmp(&c, &c2, sizeof c) == 0,
          "restored calibration identical", 0, 0);
  }

  printf("%s: b [%.3f %.3f %.3f] (truth [120 -45 80]), model %d, %d accepted, %d failures\n",
         failures ? "FAILED" : "passed", c.hard_iron[0], c.hard_iron[1], c.hard_iron[2], c.model,
         accepted, failures);
  return failures ? 1 : 0;
}
