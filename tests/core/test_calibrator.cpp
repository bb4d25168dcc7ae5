// The on-device calibrator (core::Calibrator), fed at 100 Hz (50 Hz for the QMC5883L recording)
// with one step() per sample, as a control loop would call it. Truths: the simulator's known
// b and W (io/simulate.hpp), and for the real recording the desktop ml fit on all its samples.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <span>
#include <vector>

#include "magcal/core/calibrator.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/residuals.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/io/simulate.hpp"
#include "magcal/pipeline/calibrate.hpp"

namespace {

using magcal::core::Calibrator;
using magcal::core::CalibratorSettings;
using magcal::core::StepResult;
using Vec = magcal::core::Vector3<float>;
using Samples = std::vector<Eigen::Vector3d>;

Vec to_float(const Eigen::Vector3d& v) {
  return v.cast<float>();
}

// Feeds the samples with one step() per sample; `period_ms` between time stamps from t0.
void feed(Calibrator* c, const Samples& s, std::uint32_t period_ms, std::uint32_t* t) {
  for (const auto& x : s) {
    c->add_sample(to_float(x), *t);
    *t += period_ms;
    c->step();
  }
}

// Runs the running fit (if any) to its end; returns its result.
StepResult finish(Calibrator* c) {
  StepResult r = StepResult::kIdle;
  for (int i = 0; i < 100000 && c->busy(); ++i) r = c->step();
  return r;
}

Samples buffer_of(const Calibrator& c) {
  std::vector<magcal::core::BufferedSample> b(Calibrator::kSlots);
  b.resize(static_cast<std::size_t>(c.export_buffer(b.data(), Calibrator::kSlots)));
  Samples out;
  for (const auto& s : b) out.push_back(s.m_raw.cast<double>());
  return out;
}

Samples mags(const magcal::io::Simulation& sim) {
  Samples out;
  for (const auto& s : sim.samples) out.push_back(s.mag);
  return out;
}

magcal::core::ModelSelection<double> desktop_ml(const Samples& s) {
  return magcal::core::fit_ml_auto<double>(std::span<const Eigen::Vector3d>(s));
}

Eigen::Matrix3d fixed_soft_iron() {
  Eigen::Matrix3d w;
  w << 1.20, 0.08, -0.05, 0.08, 0.90, 0.04, -0.05, 0.04, 1.05;
  return w;
}

magcal::io::SimulationOptions stream_options(magcal::io::Motion motion, std::uint64_t seed) {
  magcal::io::SimulationOptions o;
  o.samples = 6000;  // 60 s at 100 Hz
  o.seed = seed;
  o.motion = motion;
  o.field = 50;
  o.noise_percent = 1;
  o.hard_iron = Eigen::Vector3d(120, -45, 80);
  o.soft_iron = fixed_soft_iron();
  return o;
}

struct StreamErrors {
  double calibrator = 0;  // |b_calibrator - b_true|
  double ml_buffer = 0;   // |b_ml(final buffer) - b_true|
  double ml_stream = 0;   // |b_ml(all 6,000 samples) - b_true|
  int buffered = 0;
};

// feed() and then the running fit to its end; returns the buffer of the last accepted fit.
Samples feed_tracking(Calibrator* c, const Samples& s, std::uint32_t period_ms) {
  Samples buf;
  std::uint32_t t = 0;
  for (const auto& x : s) {
    c->add_sample(to_float(x), t);
    t += period_ms;
    if (c->step() == StepResult::kAccepted) buf = buffer_of(*c);
  }
  while (c->busy())
    if (c->step() == StepResult::kAccepted) buf = buffer_of(*c);
  return buf;
}

// One 60 s stream, one step() per sample, then the running fit to its end. The buffer compared
// is the one the calibrator's final calibration was fitted on: exported when step() returned
// kAccepted for the last time (the buffer is frozen while a fit runs, and nothing was stored
// since).
StreamErrors run_stream(magcal::io::Motion motion, std::uint64_t seed) {
  const auto sim = magcal::io::simulate(stream_options(motion, seed));
  const Samples all = mags(sim);
  Calibrator c;
  const Samples buf = feed_tracking(&c, all, 10);
  EXPECT_TRUE(c.has_calibration());
  const auto ml_buf = desktop_ml(buf);
  const auto ml_all = desktop_ml(all);
  EXPECT_TRUE(ml_buf.ok);
  EXPECT_TRUE(ml_all.ok);
  const Eigen::Vector3d b = sim.truth.hard_iron;
  StreamErrors e;
  e.calibrator = (c.calibration().hard_iron.cast<double>() - b).norm();
  e.ml_buffer = (ml_buf.calibration.hard_iron - b).norm();
  e.ml_stream = (ml_all.calibration.hard_iron - b).norm();
  e.buffered = static_cast<int>(buf.size());
  return e;
}

// RMS over seeds of each error, so that one noise realisation does not decide.
void check_motion(magcal::io::Motion motion, const char* name) {
  double cal = 0, buf = 0, all = 0;
  int buffered = 0;
  constexpr int kSeeds = 4;
  for (int seed = 1; seed <= kSeeds; ++seed) {
    const StreamErrors e = run_stream(motion, static_cast<std::uint64_t>(seed));
    cal += e.calibrator * e.calibrator;
    buf += e.ml_buffer * e.ml_buffer;
    all += e.ml_stream * e.ml_stream;
    buffered += e.buffered;
  }
  cal = std::sqrt(cal / kSeeds);
  buf = std::sqrt(buf / kSeeds);
  all = std::sqrt(all / kSeeds);
  std::printf(
      "%s: RMS |b error| over %d seeds (F = 50, noise 1 %% of F): calibrator %.4f, ml on "
      "the buffer of its final calibration (%d samples on average) %.4f, ml on all 6000 samples "
      "%.4f; "
      "calibrator / ml(buffer) = %.3f, calibrator / ml(stream) = %.2f\n",
      name, kSeeds, cal, buffered / kSeeds, buf, all, cal / buf, cal / all);
  EXPECT_LE(cal, 1.2 * buf) << name;
  // A sanity bound, not the goal: the buffer's few hundred samples against 6,000.
  EXPECT_LT(cal, 0.01 * 50) << name;
}

TEST(Calibrator, TumbleHardIronWithin1p2OfMlOnItsBuffer) {
  check_motion(magcal::io::Motion::kTumble, "tumble");
}

TEST(Calibrator, Figure8HardIronWithin1p2OfMlOnItsBuffer) {
  check_motion(magcal::io::Motion::kFigure8, "figure8");
}

TEST(Calibrator, ChoosesTheFullModelForRotatedSoftIronAndOffsetForNone) {
  auto o = stream_options(magcal::io::Motion::kTumble, 7);
  o.samples = 3000;
  {
    Calibrator c;
    std::uint32_t t = 0;
    feed(&c, mags(magcal::io::simulate(o)), 10, &t);
    finish(&c);
    ASSERT_TRUE(c.has_calibration());
    EXPECT_EQ(c.calibration().model, magcal::core::ModelKind::kFull);
    // W against the truth (det 1 both).
    EXPECT_LT((c.calibration().soft_iron.cast<double>() -
               fixed_soft_iron() / std::cbrt(fixed_soft_iron().determinant()))
                  .norm(),
              0.02);
  }
  o.soft_iron = Eigen::Matrix3d::Identity();
  {
    Calibrator c;
    std::uint32_t t = 0;
    feed(&c, mags(magcal::io::simulate(o)), 10, &t);
    finish(&c);
    ASSERT_TRUE(c.has_calibration());
    EXPECT_EQ(c.calibration().model, magcal::core::ModelKind::kOffset);
  }
}

TEST(Calibrator, PlanarAndStaticDataGiveNoCalibration) {
  auto o = stream_options(magcal::io::Motion::kPlanar, 3);
  o.samples = 2000;
  Calibrator c;
  std::uint32_t t = 0;
  feed(&c, mags(magcal::io::simulate(o)), 10, &t);
  finish(&c);
  EXPECT_FALSE(c.has_calibration());
  EXPECT_GE(c.quality().fits, 1u);
  EXPECT_EQ(c.quality().last_refusal, magcal::core::CalibratorRefusal::kGeometry);
  EXPECT_EQ(c.quality().last_geometry, magcal::core::GeometryKind::kPlanar);

  Calibrator still;
  magcal::io::SimulationRng rng(5);
  for (int i = 0; i < 500; ++i) {
    still.add_sample(Vec(100.0f + static_cast<float>(rng.normal()), -20.0f, 30.0f));
    still.step();
  }
  still.request_fit();
  finish(&still);
  EXPECT_FALSE(still.has_calibration());
  EXPECT_NE(still.quality().last_refusal, magcal::core::CalibratorRefusal::kNone);
}

TEST(Calibrator, BufferStaysWithinItsCellsAndFixedSize) {
  const auto sim = magcal::io::simulate(stream_options(magcal::io::Motion::kTumble, 11));
  Calibrator c;
  std::uint32_t t = 0;
  feed(&c, mags(sim), 10, &t);
  EXPECT_LE(c.buffered(), Calibrator::kSlots);
  EXPECT_GE(c.covered_cells(), 95);  // a tumble reaches nearly every cell
  EXPECT_LE(sizeof(Calibrator), 4096u);
}

// The bundled QMC5883L recording (50 Hz, raw counts; data/qmc5883l-tumble/SOURCE.md).
TEST(Calibrator, Qmc5883lAgreesWithTheDesktopMl) {
  magcal::io::ReaderInfo info;
  const Samples all = magcal::io::read_magnetometer(
      MAGCAL_DATA_DIR "/qmc5883l-tumble/filtered_raw_data.csv", {}, &info);
  ASSERT_EQ(all.size(), 22745u);
  CalibratorSettings s;
  s.sample_period_ms = 20;
  Calibrator c(s);
  const Samples buf = feed_tracking(&c, all, 20);
  ASSERT_TRUE(c.has_calibration());
  const auto ml = desktop_ml(all);
  ASSERT_TRUE(ml.ok);
  const Eigen::Vector3d b = c.calibration().hard_iron.cast<double>();
  const Eigen::Vector3d sigma = c.quality().hard_iron_sigma.cast<double>();
  const Eigen::Vector3d ml_sigma = ml.best().uncertainty.hard_iron_sigma;
  std::printf(
      "QMC5883L: calibrator b [%.2f %.2f %.2f] sigma [%.2f %.2f %.2f] model %s; desktop ml "
      "b [%.2f %.2f %.2f] sigma [%.3f %.3f %.3f]\n",
      b.x(), b.y(), b.z(), sigma.x(), sigma.y(), sigma.z(),
      magcal::core::to_string(c.calibration().model), ml.calibration.hard_iron.x(),
      ml.calibration.hard_iron.y(), ml.calibration.hard_iron.z(), ml_sigma.x(), ml_sigma.y(),
      ml_sigma.z());
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(sigma(i), 0);
    EXPECT_LE(std::fabs(b(i) - ml.calibration.hard_iron(i)), 3 * sigma(i)) << "axis " << i;
  }
  // The calibrator's calibration on every sample of the recording: residual within the verdict's
  // acceptable bound (5 % of F), and the pipeline's verdict on the calibrator's own buffer.
  magcal::core::Calibration<double> cd{
      c.calibration().hard_iron.cast<double>(), c.calibration().soft_iron.cast<double>(),
      static_cast<double>(c.calibration().field_strength), c.calibration().model};
  const auto res = magcal::core::residual_stats<double>(cd, std::span<const Eigen::Vector3d>(all));
  EXPECT_LE(res.std_percent, 5.0);
  magcal::pipeline::CalibrateOptions o;
  o.fit.method = magcal::pipeline::Method::kMl;
  const auto outcome = magcal::pipeline::calibrate(std::span<const Eigen::Vector3d>(buf), o);
  ASSERT_TRUE(outcome.accepted()) << outcome.refusal.message;
  // The calibrator's predicted sigma against the desktop ml's on the same buffer.
  const auto ml_buf = desktop_ml(buf);
  ASSERT_TRUE(ml_buf.ok);
  const Eigen::Vector3d buf_sigma = ml_buf.best().uncertainty.hard_iron_sigma;
  std::printf("QMC5883L: desktop ml on the calibrator's buffer: b sigma [%.2f %.2f %.2f]\n",
              buf_sigma.x(), buf_sigma.y(), buf_sigma.z());
  for (int i = 0; i < 3; ++i) {
    EXPECT_GT(sigma(i), 0.5 * buf_sigma(i)) << "axis " << i;
    EXPECT_LT(sigma(i), 2.0 * buf_sigma(i)) << "axis " << i;
  }
  std::printf(
      "QMC5883L: verdict on the calibrator's buffer (%zu samples): %s; residual std of "
      "its calibration on all samples %.2f %% of F\n",
      buf.size(), magcal::pipeline::to_string(outcome.verdict.rating), res.std_percent);
  EXPECT_NE(outcome.verdict.rating, magcal::pipeline::Verdict::Rating::kPoor);
}

// A magnet fixed to the board mid-stream: its field turns with the sensor, a new hard iron.
TEST(Calibrator, MagnetMidStreamFlagsKeepsThenRelearns) {
  auto o = stream_options(magcal::io::Motion::kTumble, 21);
  o.samples = 3000;
  const auto before = magcal::io::simulate(o);
  const Eigen::Vector3d magnet(30, 10, -15);  // 0.7 F
  o.hard_iron = *o.hard_iron + magnet;
  o.seed = 22;
  o.samples = 6000;
  const auto after = magcal::io::simulate(o);

  Calibrator c;
  std::uint32_t t = 0;
  feed(&c, mags(before), 10, &t);
  finish(&c);
  ASSERT_TRUE(c.has_calibration());
  ASSERT_FALSE(c.disturbed());
  const auto old = c.calibration();
  EXPECT_LT((old.hard_iron.cast<double>() - before.truth.hard_iron).norm(), 0.5);

  // 5 s held still with the magnet: the flag rises, the old calibration stays.
  magcal::io::SimulationRng rng(3);
  const Eigen::Vector3d still = after.samples[0].mag;
  bool flagged = false;
  for (int i = 0; i < 500; ++i) {
    const Eigen::Vector3d x =
        still + 0.5 * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal());
    c.add_sample(to_float(x), t);
    t += 10;
    c.step();
    flagged = flagged || c.disturbed();
    ASSERT_EQ(c.calibration().hard_iron, old.hard_iron) << "sample " << i;
  }
  EXPECT_TRUE(flagged);
  EXPECT_TRUE(c.disturbed());

  // Turned with the magnet fixed to it: while the buffer cannot support a fit the old
  // calibration is kept; then a new one, of the new offset, is accepted and the flag falls.
  int accepted_at = -1;
  for (std::size_t i = 0; i < after.samples.size(); ++i) {
    c.add_sample(to_float(after.samples[i].mag), t);
    t += 10;
    if (c.step() == StepResult::kAccepted && accepted_at < 0) accepted_at = static_cast<int>(i);
    if (accepted_at < 0) ASSERT_EQ(c.calibration().hard_iron, old.hard_iron) << "sample " << i;
  }
  finish(&c);
  ASSERT_GE(accepted_at, 0);
  std::printf("magnet: new calibration accepted %.2f s after the turning began\n",
              accepted_at / 100.0);
  EXPECT_LT((c.calibration().hard_iron.cast<double>() - after.truth.hard_iron).norm(), 0.5);
  EXPECT_FALSE(c.disturbed());
}

TEST(Calibrator, SaveRestoreRoundTripAndCorruptedBlobsRefused) {
  auto o = stream_options(magcal::io::Motion::kTumble, 31);
  o.samples = 2000;
  Calibrator c;
  std::uint32_t t = 0;
  feed(&c, mags(magcal::io::simulate(o)), 10, &t);
  finish(&c);
  ASSERT_TRUE(c.has_calibration());
  std::uint8_t blob[Calibrator::kStateBytes];
  EXPECT_EQ(c.save(blob, sizeof blob - 1), 0u);
  ASSERT_EQ(c.save(blob, sizeof blob), Calibrator::kStateBytes);

  Calibrator d;
  ASSERT_EQ(d.restore(blob, sizeof blob), Calibrator::RestoreStatus::kOk);
  EXPECT_TRUE(d.has_calibration());
  EXPECT_EQ(d.calibration().hard_iron, c.calibration().hard_iron);
  EXPECT_EQ(d.calibration().soft_iron, c.calibration().soft_iron);
  EXPECT_EQ(d.calibration().field_strength, c.calibration().field_strength);
  EXPECT_EQ(d.calibration().model, c.calibration().model);
  EXPECT_EQ(d.quality().hard_iron_sigma, c.quality().hard_iron_sigma);

  using R = Calibrator::RestoreStatus;
  Calibrator e;
  for (std::size_t i = 8; i < Calibrator::kStateBytes; i += 13) {  // any flipped bit: CRC
    std::uint8_t bad[Calibrator::kStateBytes];
    std::copy(blob, blob + sizeof blob, bad);
    bad[i] ^= 0x10;
    EXPECT_EQ(e.restore(bad, sizeof bad), R::kBadCrc) << "byte " << i;
  }
  std::uint8_t bad[Calibrator::kStateBytes];
  std::copy(blob, blob + sizeof blob, bad);
  bad[4] = static_cast<std::uint8_t>(Calibrator::kStateVersion + 1);
  EXPECT_EQ(e.restore(bad, sizeof bad), R::kBadVersion);
  std::copy(blob, blob + sizeof blob, bad);
  bad[0] = 'X';
  EXPECT_EQ(e.restore(bad, sizeof bad), R::kBadMagic);
  EXPECT_EQ(e.restore(blob, sizeof blob - 1), R::kTooShort);
  EXPECT_FALSE(e.has_calibration());  // nothing changed by the refusals
}

}  // namespace
