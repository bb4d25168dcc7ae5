// Google Benchmark: the log readers against the CSV reader on the same samples, in the same run.
// Run: build/bench/bench_readers (figures in docs/performance.md, "Readers").
//
// The same N synthetic samples (magnetometer, accelerometer, gyroscope, time) are written once as
// a CSV file, as a PX4 ULog (sensor_mag plus sensor_combined, one message of each per sample,
// as PX4's logger writes them) and as an ArduPilot DataFlash log (MAG and IMU, one message of each
// per sample, in ArduPilot 4.x's layouts, with the COMPASS_* parameters the reader undoes); each
// benchmark reads its file whole and reports bytes/s of the file and samples/s. Another log format
// is one more writer and one BENCHMARK_CAPTURE line (kReaders below).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "magcal/io/dataflash_reader.hpp"
#include "magcal/io/read_input.hpp"
#include "magcal/io/sample_reader.hpp"
#include "magcal/io/ulog_reader.hpp"

namespace {

namespace fs = std::filesystem;

constexpr std::size_t kSamples = 200'000;

struct Sample {
  double t_s;
  Eigen::Vector3d mag, accel, gyro;
};

const std::vector<Sample>& samples() {
  static const std::vector<Sample> all = [] {
    std::vector<Sample> s(kSamples);
    for (std::size_t i = 0; i < kSamples; ++i) {
      const double t = 0.01 * static_cast<double>(i), a = 0.37 * t, b = 0.11 * t;
      s[i] = {t,
              Eigen::Vector3d(0.21 + 0.4 * std::cos(a) * std::cos(b), 0.4 * std::sin(a),
                              -0.1 + 0.4 * std::cos(a) * std::sin(b)),
              Eigen::Vector3d(0.3 * std::sin(b), -0.2 * std::cos(a), -9.81),
              Eigen::Vector3d(0.01 * std::sin(t), 0.02, -0.03 * std::cos(t))};
    }
    return s;
  }();
  return all;
}

fs::path folder() {
  static const fs::path dir = [] {
    fs::path d = fs::temp_directory_path() / ("magcal_bench_readers_" + std::to_string(::getpid()));
    fs::create_directories(d);
    return d;
  }();
  return dir;
}

void put(std::string* s, const void* p, std::size_t n) {  // little-endian hosts only (x86, arm)
  s->append(static_cast<const char*>(p), n);
}
template <typename T>
void put(std::string* s, T v) {
  put(s, &v, sizeof v);
}
void message(std::string* out, char type, const std::string& body) {
  put(out, static_cast<std::uint16_t>(body.size()));
  *out += type;
  *out += body;
}

std::string write_csv() {
  const fs::path p = folder() / "samples.csv";
  std::FILE* f = std::fopen(p.c_str(), "w");
  std::fprintf(f, "time_s,mx,my,mz,ax,ay,az,gx,gy,gz\n");
  for (const Sample& s : samples())
    std::fprintf(f, "%.6f,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g,%.7g\n", s.t_s, s.mag.x(),
                 s.mag.y(), s.mag.z(), s.accel.x(), s.accel.y(), s.accel.z(), s.gyro.x(),
                 s.gyro.y(), s.gyro.z());
  std::fclose(f);
  return p.string();
}

std::string write_ulog() {
  std::string b("ULog\x01\x12\x35\x01", 8);
  put(&b, std::uint64_t{0});
  message(&b, 'F',
          "sensor_mag:uint64_t timestamp;uint64_t timestamp_sample;uint32_t device_id;float x;"
          "float y;float z;float temperature;uint8_t error_count;bool is_external;uint8_t[2] "
          "_padding0;");
  message(&b, 'F',
          "sensor_combined:uint64_t timestamp;float[3] gyro_rad;uint32_t gyro_integral_dt;int32_t "
          "accelerometer_timestamp_relative;float[3] accelerometer_m_s2;uint32_t "
          "accelerometer_integral_dt;uint8_t accelerometer_clipping;uint8_t[3] _padding0;");
  std::string a;
  put(&a, std::uint8_t{0});
  put(&a, std::uint16_t{0});
  message(&b, 'A', a + "sensor_mag");
  a.clear();
  put(&a, std::uint8_t{0});
  put(&a, std::uint16_t{1});
  message(&b, 'A', a + "sensor_combined");
  for (const Sample& s : samples()) {
    const auto t = static_cast<std::uint64_t>(std::llround(s.t_s * 1e6)) + 1000;
    std::string d;
    put(&d, std::uint16_t{0});
    put(&d, t + 20);
    put(&d, t);
    put(&d, std::uint32_t{0x12345});
    for (int k = 0; k < 3; ++k) put(&d, static_cast<float>(s.mag[k]));
    put(&d, 25.0f);
    put(&d, std::uint8_t{0});
    put(&d, std::uint8_t{1});
    message(&b, 'D', d);
    d.clear();
    put(&d, std::uint16_t{1});
    put(&d, t);
    for (int k = 0; k < 3; ++k) put(&d, static_cast<float>(s.gyro[k]));
    put(&d, std::uint32_t{4000});
    put(&d, std::int32_t{-10});
    for (int k = 0; k < 3; ++k) put(&d, static_cast<float>(s.accel[k]));
    put(&d, std::uint32_t{4000});
    put(&d, std::uint8_t{0});
    message(&b, 'D', d);
  }
  const fs::path p = folder() / "samples.ulg";
  std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
  return p.string();
}

void dataflash_fmt(std::string* b, std::uint8_t type, const char* name, const char* format,
                   const char* columns, std::uint8_t length) {
  auto padded = [](const char* t, std::size_t n) {
    std::string s(t);
    s.resize(n, '\0');
    return s;
  };
  *b += "\xA3\x95\x80";
  put(b, type);
  put(b, length);
  *b += padded(name, 4) + padded(format, 16) + padded(columns, 64);
}

std::string write_dataflash() {
  std::string b;
  dataflash_fmt(&b, 128, "FMT", "BBnNZ", "Type,Length,Name,Format,Columns", 89);
  dataflash_fmt(&b, 64, "PARM", "QNf", "TimeUS,Name,Value", 31);
  dataflash_fmt(&b, 65, "MAG", "QBhhhhhhhhhBI",
                "TimeUS,I,MagX,MagY,MagZ,OfsX,OfsY,OfsZ,MOX,MOY,MOZ,Health,S", 35);
  dataflash_fmt(&b, 66, "IMU", "QBffffffIIfBBHH",
                "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ,EG,EA,T,GH,AH,GHz,AHz", 54);
  const std::pair<const char*, float> params[] = {
      {"COMPASS_OFS_X", -40.f}, {"COMPASS_OFS_Y", 25.f},   {"COMPASS_OFS_Z", 12.f},
      {"COMPASS_DIA_X", 1.02f}, {"COMPASS_DIA_Y", 0.98f},  {"COMPASS_DIA_Z", 1.01f},
      {"COMPASS_ODI_X", 0.01f}, {"COMPASS_ODI_Y", -0.02f}, {"COMPASS_ODI_Z", 0.005f},
      {"COMPASS_SCALE", 1.05f}};
  for (const auto& [name, value] : params) {
    b += "\xA3\x95\x40";
    put(&b, std::uint64_t{1000});
    std::string n(name);
    n.resize(16, '\0');
    b += n;
    put(&b, value);
  }
  for (const Sample& s : samples()) {
    const auto t = static_cast<std::uint64_t>(std::llround(s.t_s * 1e6)) + 1000;
    b += "\xA3\x95\x41";
    put(&b, t);
    put(&b, std::uint8_t{0});
    for (int k = 0; k < 3; ++k) put(&b, static_cast<std::int16_t>(s.mag[k] * 1000));  // mG
    for (const std::int16_t v : {-40, 25, 12, 0, 0, 0}) put(&b, v);
    put(&b, std::uint8_t{1});
    put(&b, static_cast<std::uint32_t>(t));
    b += "\xA3\x95\x42";
    put(&b, t);
    put(&b, std::uint8_t{0});
    for (int k = 0; k < 3; ++k) put(&b, static_cast<float>(s.gyro[k]));
    for (int k = 0; k < 3; ++k) put(&b, static_cast<float>(s.accel[k]));
    put(&b, std::uint32_t{0});
    put(&b, std::uint32_t{0});
    put(&b, 25.0f);
    put(&b, std::uint8_t{1});
    put(&b, std::uint8_t{1});
    put(&b, std::uint16_t{1000});
    put(&b, std::uint16_t{1000});
  }
  const fs::path p = folder() / "samples.BIN";
  std::ofstream(p, std::ios::binary).write(b.data(), static_cast<std::streamsize>(b.size()));
  return p.string();
}

const std::string& csv_file() {
  static const std::string p = write_csv();
  return p;
}
const std::string& ulog_file() {
  static const std::string p = write_ulog();
  return p;
}
const std::string& dataflash_file() {
  static const std::string p = write_dataflash();
  return p;
}

void count(benchmark::State& st, const std::string& path, std::size_t n) {
  if (n != kSamples) st.SkipWithError(("read " + std::to_string(n) + " samples").c_str());
  st.SetBytesProcessed(static_cast<std::int64_t>(st.iterations() * fs::file_size(path)));
  st.SetItemsProcessed(static_cast<std::int64_t>(st.iterations() * kSamples));
  st.counters["file_MB"] = static_cast<double>(fs::file_size(path)) / 1e6;
}

// The CSV reader, row by row (one thread), and read_all (split over the cores).
void BM_CsvNext(benchmark::State& st) {
  std::size_t n = 0;
  for (auto _ : st) {
    magcal::io::SampleReader r(csv_file(), {});
    magcal::io::Row row;
    n = 0;
    while (r.next(row)) ++n;
  }
  count(st, csv_file(), n);
}
void BM_CsvReadAll(benchmark::State& st) {
  std::size_t n = 0;
  for (auto _ : st) {
    magcal::io::SampleReader r(csv_file(), {});
    std::vector<Eigen::Vector3d> mag, accel;
    r.read_all(&mag, &accel);
    n = mag.size();
  }
  count(st, csv_file(), n);
}

// A log reader: (file, reader) pairs; a new format adds its writer and one line in kReaders.
using WriteFn = const std::string& (*)();
using ReadFn = std::size_t (*)(const std::string&);
std::size_t read_ulog_samples(const std::string& p) {
  return magcal::io::read_ulog(p).mag.values.size();
}
std::size_t read_dataflash_samples(const std::string& p) {
  return magcal::io::read_dataflash(p).samples.mag.values.size();
}

void BM_Log(benchmark::State& st, WriteFn file, ReadFn read) {
  std::size_t n = 0;
  for (auto _ : st) n = read(file());
  count(st, file(), n);
}

// The same log through the dispatch (magcal/io/read_input.hpp), as `magcal fit` reads it: the
// rows of the virtual table, accelerometer and gyroscope interpolated, each row's CSV text made.
void BM_LogThroughInputReader(benchmark::State& st, WriteFn file) {
  std::size_t n = 0;
  for (auto _ : st) {
    magcal::io::InputReader r(file(), {});
    magcal::io::Row row;
    n = 0;
    while (r.next(row)) ++n;
  }
  count(st, file(), n);
}

BENCHMARK(BM_CsvNext)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_CsvReadAll)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK_CAPTURE(BM_Log, ulog, &ulog_file, &read_ulog_samples)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LogThroughInputReader, ulog, &ulog_file)->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_Log, dataflash, &dataflash_file, &read_dataflash_samples)
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_LogThroughInputReader, dataflash, &dataflash_file)
    ->Unit(benchmark::kMillisecond);

}  // namespace

int main(int argc, char** argv) {
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  std::error_code ec;
  fs::remove_all(folder(), ec);
  return 0;
}
