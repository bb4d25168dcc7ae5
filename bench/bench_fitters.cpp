// Google Benchmark: each fitter for N = 1e3 ... 1e6, one RLS update, one ML pass per sample, and
// the CSV reader. Run: build/bench/bench_fitters (figures in docs/performance.md).
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include "magcal/core/coverage.hpp"
#include "magcal/core/ellipsoid_fit.hpp"
#include "magcal/core/ellipsoid_rls.hpp"
#include "magcal/core/geomag.hpp"
#include "magcal/core/heading.hpp"
#include "magcal/core/minmax.hpp"
#include "magcal/core/ml_fit.hpp"
#include "magcal/core/model_selection.hpp"
#include "magcal/core/sphere_fit.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/pipeline/calibrate.hpp"

namespace {

const std::vector<Eigen::Vector3d>& samples(std::size_t n) {
  static std::vector<Eigen::Vector3d> all;
  if (all.size() < n) {
    std::mt19937_64 rng(1);
    std::normal_distribution<double> nd;
    const Eigen::Vector3d b(412.0, -233.0, 1017.0);
    const Eigen::Matrix3d q =
        Eigen::AngleAxisd(0.4, Eigen::Vector3d(1, 2, 3).normalized()).toRotationMatrix();
    const Eigen::Matrix3d w_inv =
        (q * Eigen::Vector3d(1.0, 1.8, 1.3).asDiagonal() * q.transpose()).inverse();
    all.clear();
    for (std::size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d d = Eigen::Vector3d(nd(rng), nd(rng), nd(rng)).normalized();
      all.push_back(b + w_inv * (1075.0 * d) + 10.75 * Eigen::Vector3d(nd(rng), nd(rng), nd(rng)));
    }
  }
  return all;
}

std::span<const Eigen::Vector3d> first(std::size_t n) {
  return {samples(n).data(), n};
}

void BM_MinMax(benchmark::State& st) {
  const auto s = first(st.range(0));
  for (auto _ : st) {
    magcal::core::MinMaxCalibrator<double> mm;
    for (const auto& x : s) mm.update(x);
    benchmark::DoNotOptimize(mm.result());
  }
  st.SetItemsProcessed(st.iterations() * s.size());
}

void BM_SphereNewton(benchmark::State& st) {
  const auto s = first(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(magcal::core::fit_sphere_newton(s));
  st.SetItemsProcessed(st.iterations() * s.size());
}

void BM_EllipsoidRls(benchmark::State& st) {
  const auto s = first(st.range(0));
  for (auto _ : st) {
    magcal::core::EllipsoidRls<double> rls;
    for (const auto& x : s) rls.update(x);
    benchmark::DoNotOptimize(rls.result());
  }
  st.SetItemsProcessed(st.iterations() * s.size());
}

void BM_Ellipsoid(benchmark::State& st) {
  const auto s = first(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(magcal::core::fit_ellipsoid(s));
  st.SetItemsProcessed(st.iterations() * s.size());
}

void BM_MlFull(benchmark::State& st) {
  const auto s = first(st.range(0));
  int iterations = 0;
  for (auto _ : st) {
    const auto r = magcal::core::fit_ml(s);
    iterations = r.iterations;
    benchmark::DoNotOptimize(r);
  }
  st.counters["lm_iterations"] = iterations;
  st.SetItemsProcessed(st.iterations() * s.size());
}

void BM_MlAuto(benchmark::State& st) {
  const auto s = first(st.range(0));
  for (auto _ : st) benchmark::DoNotOptimize(magcal::core::fit_ml_auto(s));
  st.SetItemsProcessed(st.iterations() * s.size());
}

// One LM iteration = one pass; refine_ml from the answer with max_iterations = 1 times one pass
// plus the start evaluation: 2 passes (the stopping rules that would end it at the start without
// a step are turned off). Reported per sample.
// The whole pipeline as `magcal fit` runs it (ml auto, gate, outliers, verdict): against BM_MlAuto
// on the same samples it prices the checks around the fit.
void BM_Pipeline(benchmark::State& st) {
  const auto x = first(static_cast<std::size_t>(st.range(0)));
  const magcal::pipeline::CalibrateOptions o;
  for (auto _ : st) benchmark::DoNotOptimize(magcal::pipeline::calibrate(x, o));
  st.SetItemsProcessed(st.iterations() * st.range(0));
}

void BM_MlOnePassPerSample(benchmark::State& st) {
  const auto s = first(st.range(0));
  const auto start = magcal::core::fit_ml(s).calibration;
  magcal::core::MlFitOptions<double> o;
  o.max_iterations = 1;
  o.cost_tolerance = 0;
  o.standard_error_tolerance = 0;
  for (auto _ : st) benchmark::DoNotOptimize(magcal::core::refine_ml(s, start, o));
  st.SetItemsProcessed(st.iterations() * s.size() * 2);
}

void BM_RlsUpdate(benchmark::State& st) {
  const auto s = first(1024);
  magcal::core::EllipsoidRls<double> rls;
  std::size_t i = 0;
  for (auto _ : st) {
    rls.update(s[i++ & 1023]);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations());
}

void BM_RlsUpdateFloat(benchmark::State& st) {
  std::vector<Eigen::Vector3f> f;
  for (const auto& x : first(1024)) f.push_back(x.cast<float>());
  magcal::core::EllipsoidRls<float> rls;
  std::size_t i = 0;
  for (auto _ : st) {
    rls.update(f[i++ & 1023]);
    benchmark::ClobberMemory();
  }
  st.SetItemsProcessed(st.iterations());
}

void BM_ReadCsv(benchmark::State& st) {
  const std::size_t n = st.range(0);
  const std::string path = "/tmp/magcal_bench_read.csv";
  std::FILE* f = std::fopen(path.c_str(), "w");
  std::fputs("mx,my,mz\n", f);
  for (const auto& x : first(n)) std::fprintf(f, "%.2f,%.2f,%.2f\n", x.x(), x.y(), x.z());
  const long bytes = std::ftell(f);
  std::fclose(f);
  // read_all on st.range(1) threads (what read_magnetometer and magcal fit call, with one per
  // hardware thread).
  const auto threads = static_cast<unsigned>(st.range(1));
  for (auto _ : st) {
    magcal::io::SampleReader reader(path, {});
    std::vector<Eigen::Vector3d> mag;
    reader.read_all(&mag, nullptr, nullptr, threads);
    benchmark::DoNotOptimize(mag.data());
  }
  st.SetItemsProcessed(st.iterations() * n);
  st.SetBytesProcessed(st.iterations() * bytes);
  std::remove(path.c_str());
}

// The coverage map of calibrated samples: apply the calibration, find the cell, count it.
void BM_CoveragePerSample(benchmark::State& st) {
  const auto s = first(st.range(0));
  const auto cal = magcal::core::fit_ellipsoid(s).calibration;
  for (auto _ : st) {
    magcal::core::CoverageMap map;
    for (const auto& x : s) map.update(cal.apply(x));
    benchmark::DoNotOptimize(map.covered_cells());
  }
  st.SetItemsProcessed(st.iterations() * s.size());
}

// One degree-12 WMM2025 synthesis (value and yearly rates) at a different point each time.
void BM_FieldWmm2025(benchmark::State& st) {
  double lat = -80;
  magcal::core::FieldResult r;
  for (auto _ : st) {
    lat = lat > 80 ? -80 : lat + 0.37;
    benchmark::DoNotOptimize(magcal::core::evaluate_field(magcal::core::GeomagModel::kWmm2025,
                                                          {lat, 8.5, 0.4}, 2026.9, &r));
  }
  st.SetItemsProcessed(st.iterations());
}

// One tilt-compensated heading (calibration applied) per row.
void BM_HeadingPerRow(benchmark::State& st) {
  const auto s = first(1024);
  magcal::core::Calibration<double> cal;
  cal.hard_iron = Eigen::Vector3d(412.0, -233.0, 1017.0);
  const Eigen::Vector3d f(0.3, -0.2, -9.7);
  std::size_t i = 0;
  for (auto _ : st) {
    benchmark::DoNotOptimize(
        magcal::core::tilt_compensated_heading<double>(cal.apply(s[i++ & 1023]), f));
  }
  st.SetItemsProcessed(st.iterations());
}

}  // namespace

BENCHMARK(BM_FieldWmm2025);
BENCHMARK(BM_HeadingPerRow);
BENCHMARK(BM_MinMax)->RangeMultiplier(10)->Range(1000, 1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_SphereNewton)
    ->RangeMultiplier(10)
    ->Range(1000, 1000000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_EllipsoidRls)
    ->RangeMultiplier(10)
    ->Range(1000, 1000000)
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ellipsoid)->RangeMultiplier(10)->Range(1000, 1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlFull)->RangeMultiplier(10)->Range(1000, 1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlAuto)->RangeMultiplier(10)->Range(1000, 1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Pipeline)->RangeMultiplier(10)->Range(1000, 1000000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_MlOnePassPerSample)->Arg(100000)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RlsUpdate);
BENCHMARK(BM_RlsUpdateFloat);
BENCHMARK(BM_ReadCsv)->Args({1000000, 1})->Args({1000000, 2})->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CoveragePerSample)->Arg(1000000)->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
