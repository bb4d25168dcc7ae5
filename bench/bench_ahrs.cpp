// Google Benchmark: one update of the orientation filter (core::OrientationFilter<float>:
// gyroscope, accelerometer and magnetometer) against the per-sample tilt-compensated compass
// (core::tilt_compensated_heading<float>) on the same samples, in the same process.
// Run: build/bench/bench_ahrs (figures in docs/ahrs.md).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cmath>
#include <random>
#include <vector>

#include "magcal/core/heading.hpp"
#include "magcal/core/orientation_filter.hpp"

namespace {

struct Sample {
  Eigen::Vector3f gyro, accel, mag;
};

// 10 s at 100 Hz of a device turning about all axes, with noise (ENU world, dip 65 degrees).
const std::vector<Sample>& samples() {
  static std::vector<Sample> all;
  if (all.empty()) {
    std::mt19937 rng(3);
    std::normal_distribution<float> nd(0.0f, 1.0f);
    Eigen::Quaternionf q = Eigen::Quaternionf::Identity();
    const Eigen::Vector3f up(0, 0, 9.81f), field(0, 21.1f, -45.3f);
    for (int i = 0; i < 1000; ++i) {
      const float t = 0.01f * static_cast<float>(i);
      const Eigen::Vector3f w(0.6f * std::sin(0.7f * t), 0.5f * std::sin(0.45f * t + 1),
                              0.8f * std::sin(0.3f * t + 2));
      if (w.norm() > 0)
        q = q * Eigen::Quaternionf(Eigen::AngleAxisf(w.norm() * 0.01f, w.normalized()));
      q.normalize();
      const auto noise = [&](float s) -> Eigen::Vector3f {
        return Eigen::Vector3f(nd(rng), nd(rng), nd(rng)) * s;
      };
      all.push_back({w + noise(0.002f), q.conjugate() * up + noise(0.05f),
                     q.conjugate() * field + noise(0.5f)});
    }
  }
  return all;
}

void BM_OrientationFilterUpdate(benchmark::State& st) {
  const auto& s = samples();
  magcal::core::OrientationFilter<float> f;
  std::size_t i = 0;
  for (auto _ : st) {
    const Sample& x = s[i];
    f.update_gyro(x.gyro, 0.01f);
    f.update_accel(x.accel, 0.01f);
    f.update_mag(x.mag, 0.01f);
    benchmark::DoNotOptimize(f.orientation());
    i = i + 1 == s.size() ? 0 : i + 1;
  }
  st.SetItemsProcessed(st.iterations());
}

void BM_GyroUpdateOnly(benchmark::State& st) {
  const auto& s = samples();
  magcal::core::OrientationFilter<float> f;
  std::size_t i = 0;
  for (auto _ : st) {
    f.update_gyro(s[i].gyro, 0.01f);
    benchmark::DoNotOptimize(f.orientation_6d());
    i = i + 1 == s.size() ? 0 : i + 1;
  }
  st.SetItemsProcessed(st.iterations());
}

// Baseline: the accelerometer + magnetometer compass of `magcal heading --filter none`.
void BM_TiltCompensatedCompass(benchmark::State& st) {
  const auto& s = samples();
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(magcal::core::tilt_compensated_heading<float>(s[i].mag, s[i].accel));
    i = i + 1 == s.size() ? 0 : i + 1;
  }
  st.SetItemsProcessed(st.iterations());
}

}  // namespace

BENCHMARK(BM_TiltCompensatedCompass);
BENCHMARK(BM_OrientationFilterUpdate);
BENCHMARK(BM_GyroUpdateOnly);
BENCHMARK_MAIN();
