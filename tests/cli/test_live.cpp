// magcal live against real parts: a pseudo-terminal pair as the device (openpty, the slave reached
// through a symbolic link in the test folder, as /dev/serial/by-id/... reaches a USB port), the
// recording written into the master at its real rate, an unplug (the master closed: the reader
// gets EIO) and a new pair behind the same link, garbage bytes, and the terminal interface run in
// a real tmux (its own socket in the test folder), with the test playing the device that receives
// MotionCal's calibration packet and echoes Cal1:/Cal2: lines.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <poll.h>
#include <pty.h>
#include <signal.h>
#include <sys/wait.h>
#include <termios.h>
#include <unistd.h>

#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <string>
#include <thread>
#include <vector>

#include "../support/cli_runner.hpp"
#include "../support/synthetic.hpp"

namespace {

namespace fs = std::filesystem;
using magcal::test::kExe;
using magcal::test::read_json;
using magcal::test::slurp;
using magcal::test::write_file;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// A pseudo-terminal pair: the test holds the master (the device's side) and the slave open
/// (so that bytes written before magcal opens it wait in its queue), the slave raw.
struct Pty {
  int master = -1, slave = -1;
  std::string name;
  Pty() {
    if (::openpty(&master, &slave, nullptr, nullptr, nullptr) != 0)
      throw std::runtime_error(std::string("openpty: ") + std::strerror(errno));
    // Not inherited by magcal: the master must close when the test closes it (the unplug).
    ::fcntl(master, F_SETFD, FD_CLOEXEC);
    ::fcntl(slave, F_SETFD, FD_CLOEXEC);
    termios t{};
    ::tcgetattr(slave, &t);
    ::cfmakeraw(&t);
    ::tcsetattr(slave, TCSANOW, &t);
    name = ::ttyname(slave);
  }
  ~Pty() { close(); }
  void close() {
    if (master >= 0) ::close(master);
    if (slave >= 0) ::close(slave);
    master = slave = -1;
  }
  void write_all(const std::string& s) const {
    std::size_t done = 0;
    while (done < s.size()) {
      const ssize_t n = ::write(master, s.data() + done, s.size() - done);
      if (n < 0 && errno == EINTR) continue;
      ASSERT_GT(n, 0) << std::strerror(errno);
      done += static_cast<std::size_t>(n);
    }
  }
};

/// Points `link` at `target`, replacing it in one rename (as udev does with a by-id link).
void link_port(const fs::path& link, const std::string& target) {
  const fs::path tmp = link.string() + ".new";
  fs::remove(tmp);
  fs::create_symlink(target, tmp);
  fs::rename(tmp, link);
}

/// The recording: a device tumbled slowly so that the field sweeps a spiral from +Z to -Z (a
/// Fibonacci sphere walked in order), 0.3 uT of noise, under a known calibration; the
/// magnetometer in MotionCal's counts (0.1 uT), as a Raw: line each followed by the Uni: line
/// Adafruit's example prints and, now and then, other text.
struct Recording {
  magcal::core::Calibration<double> truth;
  std::vector<std::array<long, 3>> counts;
  static constexpr double kRateHz = 100;

  explicit Recording(int n) {
    truth.model = magcal::core::ModelKind::kFull;
    truth.field_strength = 48.0;
    truth.hard_iron = Eigen::Vector3d(12.0, -30.0, 20.5);
    Eigen::Matrix3d w;
    w << 1.06, 0.03, -0.02, 0.03, 0.95, 0.01, -0.02, 0.01, 1.0;
    truth.soft_iron = w / std::cbrt(w.determinant());
    std::mt19937_64 rng(17);
    std::normal_distribution<double> noise(0.0, 0.3);
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    for (int i = 0; i < n; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / n, r = std::sqrt(1 - z * z);
      const Eigen::Vector3d d(r * std::cos(golden * i), r * std::sin(golden * i), z);
      const Eigen::Vector3d m = magcal::test::raw_sample(truth, d);
      counts.push_back({std::lround((m.x() + noise(rng)) * 10),
                        std::lround((m.y() + noise(rng)) * 10),
                        std::lround((m.z() + noise(rng)) * 10)});
    }
  }
  /// What the device prints for sample i.
  std::string lines(std::size_t i) const {
    const auto& c = counts[i];
    std::string s = "Raw:12,-40,8190,3,-2,1," + std::to_string(c[0]) + "," + std::to_string(c[1]) +
                    "," + std::to_string(c[2]) + "\r\n";
    char uni[160];
    std::snprintf(uni, sizeof uni, "Uni:0.01,-0.05,9.80,0.0031,-0.0022,0.0011,%.2f,%.2f,%.2f\r\n",
                  c[0] * 0.1, c[1] * 0.1, c[2] * 0.1);
    s += uni;
    if (i % 97 == 0) s += "Magnitude: 9.80\r\n";
    return s;
  }
  /// The rows as magcal fit reads them: 0.1 uT per count, printed exactly.
  std::string csv() const {
    std::string s = "mx,my,mz\n";
    char row[128];
    for (const auto& c : counts) {
      std::snprintf(row, sizeof row, "%.17g,%.17g,%.17g\n", c[0] * 0.1, c[1] * 0.1, c[2] * 0.1);
      s += row;
    }
    return s;
  }
};

/// magcal live as a child process, standard output and error into files.
class LiveProcess {
 public:
  LiveProcess(const fs::path& dir, const std::vector<std::string>& args)
      : out_(dir / "live.stdout"), err_(dir / "live.stderr") {
    pid_ = ::fork();
    if (pid_ == 0) {
      const int o = ::open(out_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int e = ::open(err_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      const int in = ::open(out_.c_str(), O_RDONLY);  // not a terminal: no interface
      ::dup2(in, 0);
      ::dup2(o, 1);
      ::dup2(e, 2);
      std::vector<char*> argv{const_cast<char*>(kExe.c_str()), const_cast<char*>("live")};
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      ::execv(kExe.c_str(), argv.data());
      ::_exit(127);
    }
  }
  ~LiveProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  std::string err() const { return slurp(err_); }
  std::string out() const { return slurp(out_); }
  /// Waits until standard error satisfies `pred` (false after `timeout_s`).
  bool wait_err(const std::function<bool(const std::string&)>& pred, double timeout_s) const {
    const auto t0 = Clock::now();
    while (seconds_since(t0) < timeout_s) {
      if (pred(err())) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return false;
  }
  /// The sample count of the last progress line.
  std::size_t samples() const {
    const std::string e = err();
    static const std::regex re("magcal live: (\\d+) samples, ");
    std::size_t n = 0;
    for (auto it = std::sregex_iterator(e.begin(), e.end(), re); it != std::sregex_iterator(); ++it)
      n = std::stoul((*it)[1]);
    return n;
  }
  /// Sends `signo` and returns the exit code.
  int stop(int signo) {
    ::kill(pid_, signo);
    int status = 0;
    ::waitpid(pid_, &status, 0);
    pid_ = -1;
    return magcal::test::exit_status(status);
  }

 private:
  fs::path out_, err_;
  pid_t pid_ = -1;
};

/// |a - b| <= 1e-9 relative, on the scale of the larger of the two (or of `floor` for entries
/// near zero: W's off-diagonal entries).
void expect_close(const nlohmann::json& a, const nlohmann::json& b, double floor,
                  const std::string& what) {
  const double x = a.get<double>(), y = b.get<double>();
  EXPECT_LE(std::fabs(x - y), 1e-9 * std::max({std::fabs(x), std::fabs(y), floor}))
      << what << ": " << x << " against " << y;
}

void expect_same_calibration(const nlohmann::json& live, const nlohmann::json& fit) {
  const double f = fit["field_strength"].get<double>();
  expect_close(live["field_strength"], fit["field_strength"], f, "F");
  for (int i = 0; i < 3; ++i) {
    expect_close(live["hard_iron"][i], fit["hard_iron"][i], f, "b");
    for (int j = 0; j < 3; ++j)
      expect_close(live["soft_iron"][i][j], fit["soft_iron"][i][j], 1, "W");
  }
  EXPECT_EQ(live["model"], fit["model"]);
  EXPECT_EQ(live["quality"]["samples"], fit["quality"]["samples"]);
}

class Live : public magcal::test::CliTest {};

// The recording at its real rate (100 Hz, 10 s), unplugged half way and plugged in again behind
// the same link: nothing lost, and the calibration saved equals magcal fit on the rows sent.
TEST_F(Live, RealRateWithUnplugEqualsFitOnTheRowsSent) {
  const Recording rec(1000);
  const fs::path port = dir_ / "ttyACM-by-id";
  auto pty = std::make_unique<Pty>();
  link_port(port, pty->name);
  LiveProcess live(dir_, {port.string(), "--no-tui", "-o", (dir_ / "live.json").string(),
                          "--autosave", (dir_ / "autosave.json").string()});
  const auto send = [&](std::size_t from, std::size_t to) {
    const auto t0 = Clock::now();
    for (std::size_t i = from; i < to; ++i) {
      pty->write_all(rec.lines(i));
      std::this_thread::sleep_until(t0 + std::chrono::microseconds(static_cast<long>(
                                             (i - from + 1) * 1e6 / Recording::kRateHz)));
    }
  };
  const std::size_t half = rec.counts.size() / 2;
  send(0, half);
  ASSERT_TRUE(live.wait_err([&](const std::string&) { return live.samples() >= half; }, 5))
      << live.err();
  EXPECT_EQ(live.samples(), half);
  // Unplug: the master closed, the reader gets EIO.
  pty->close();
  ASSERT_TRUE(live.wait_err(
      [](const std::string& e) { return e.find("went away") != std::string::npos; }, 3))
      << live.err();
  EXPECT_NE(live.err().find(std::to_string(half) + " samples kept"), std::string::npos)
      << live.err();
  // A new pair (a new name) behind the same link.
  pty = std::make_unique<Pty>();
  link_port(port, pty->name);
  ASSERT_TRUE(
      live.wait_err([](const std::string& e) { return e.find("is back") != std::string::npos; }, 3))
      << live.err();
  send(half, rec.counts.size());
  ASSERT_TRUE(
      live.wait_err([&](const std::string&) { return live.samples() >= rec.counts.size(); }, 5))
      << live.err();
  EXPECT_EQ(live.stop(SIGTERM), 0) << live.err();
  EXPECT_NE(live.err().find("written to"), std::string::npos) << live.err();

  write_file(dir_ / "rows.csv", rec.csv());
  const auto fit = run("fit '" + (dir_ / "rows.csv").string() + "' --accept-poor -o '" +
                       (dir_ / "fit.json").string() + "'");
  ASSERT_EQ(fit.code, 0) << fit.err;
  const auto live_json = read_json(dir_ / "live.json");
  expect_same_calibration(live_json, read_json(dir_ / "fit.json"));
  EXPECT_EQ(live_json["units"], "uT");
  // magcal fit on the capture of what was sent (the serial-capture reader, the same line parser).
  std::string capture;
  for (std::size_t i = 0; i < rec.counts.size(); ++i) capture += rec.lines(i);
  write_file(dir_ / "capture.txt", capture);
  const auto fit_capture = run("fit '" + (dir_ / "capture.txt").string() + "' --accept-poor -o '" +
                               (dir_ / "fit_capture.json").string() + "'");
  ASSERT_EQ(fit_capture.code, 0) << fit_capture.err;
  expect_same_calibration(live_json, read_json(dir_ / "fit_capture.json"));
  // The JSON printed at the end is the file written.
  EXPECT_EQ(nlohmann::json::parse(live.out()), live_json);
  // The fit recovers the truth (0.3 uT noise, 1000 samples).
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(live_json["hard_iron"][i].get<double>(), rec.truth.hard_iron[i], 0.1);
  // The autosave holds a calibration of the samples seen by then.
  EXPECT_TRUE(read_json(dir_ / "autosave.json").contains("hard_iron"));
}

// Bytes at a wrong baud rate (a pty has no baud rate: garbage bytes stand in for it) and cut-off
// lines: a hint within a second, no crash, no hang; the end says that nothing was received.
TEST_F(Live, GarbageGivesAHintWithinASecond) {
  const fs::path port = dir_ / "port";
  Pty pty;
  link_port(port, pty.name);
  LiveProcess live(dir_, {port.string(), "--no-tui", "-o", (dir_ / "live.json").string(),
                          "--autosave", (dir_ / "autosave.json").string()});
  ASSERT_TRUE(live.wait_err(
      [](const std::string& e) { return e.find("0 samples") != std::string::npos; }, 5))
      << live.err();
  std::mt19937 rng(3);
  std::uniform_int_distribution<int> byte(0, 255);
  const auto t0 = Clock::now();
  double hint_after = -1;
  while (seconds_since(t0) < 2.0) {
    std::string chunk;
    for (int i = 0; i < 20; ++i) chunk += static_cast<char>(byte(rng));
    chunk += "Raw:12,-4";  // a cut-off line
    chunk += "\n";
    pty.write_all(chunk);
    if (hint_after < 0 && live.err().find("hint: nothing readable") != std::string::npos)
      hint_after = seconds_since(t0);
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  ASSERT_GE(hint_after, 0) << live.err();
  EXPECT_LT(hint_after, 1.0) << live.err();
  EXPECT_NE(live.err().find("wrong baud rate (now --baud 115200)"), std::string::npos)
      << live.err();
  EXPECT_EQ(live.stop(SIGINT), 3) << live.err();
  EXPECT_NE(live.err().find("no samples received"), std::string::npos) << live.err();
  EXPECT_FALSE(fs::exists(dir_ / "live.json"));
}

// --replay: a CSV with a time column plays at its own times (300 rows, 0.75 s at 400 Hz); --rate
// overrides them; the calibration saved equals magcal fit on the file.
TEST_F(Live, ReplayAtItsOwnTimesOrAGivenRate) {
  const Recording rec(300);
  std::string csv = "time_s,mx,my,mz\n";
  char row[160];
  for (std::size_t i = 0; i < rec.counts.size(); ++i) {
    const auto& c = rec.counts[i];
    std::snprintf(row, sizeof row, "%.4f,%.17g,%.17g,%.17g\n", i / 400.0, c[0] * 0.1, c[1] * 0.1,
                  c[2] * 0.1);
    csv += row;
  }
  const std::string file = write_file(dir_ / "timed.csv", csv).string();
  const std::string outs = " --autosave '" + path("auto.json") + "' -q";
  auto t0 = Clock::now();
  const auto own = run("live --replay '" + file + "' -o '" + path("own.json") + "'" + outs);
  const double own_s = seconds_since(t0);
  ASSERT_EQ(own.code, 0) << own.err;
  EXPECT_GE(own_s, 0.7);
  t0 = Clock::now();
  const auto fast =
      run("live --replay '" + file + "' --rate 100000 -o '" + path("fast.json") + "'" + outs);
  ASSERT_EQ(fast.code, 0) << fast.err;
  EXPECT_LT(seconds_since(t0), own_s);
  ASSERT_EQ(run("fit -q '" + file + "' -o '" + path("fit.json") + "'").code, 0);
  expect_same_calibration(read_json(path("own.json")), read_json(path("fit.json")));
  expect_same_calibration(read_json(path("fast.json")), read_json(path("fit.json")));
}

/// A tmux server of the test's own (socket in the test folder, no configuration file), killed
/// when the object goes.
class Tmux {
 public:
  explicit Tmux(const fs::path& dir) : sock_((dir / "tmux.sock").string()) {}
  ~Tmux() { (void)run("kill-server"); }
  int run(const std::string& args) const {
    return magcal::test::exit_status(
        std::system(("tmux -S '" + sock_ + "' -f /dev/null " + args + " >/dev/null 2>&1").c_str()));
  }
  std::string pane(const fs::path& dir) const {
    const fs::path f = dir / "pane.txt";
    (void)std::system(
        ("tmux -S '" + sock_ + "' capture-pane -p > '" + f.string() + "' 2>/dev/null").c_str());
    return slurp(f);
  }
  /// Waits until the pane contains `text`; the pane as last seen.
  std::string wait_for(const fs::path& dir, const std::string& text, double timeout_s) const {
    const auto t0 = Clock::now();
    std::string p;
    while (seconds_since(t0) < timeout_s) {
      p = pane(dir);
      if (p.find(text) != std::string::npos) return p;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return p;
  }

 private:
  std::string sock_;
};

/// A receiver of MotionCal's calibration packet, written from its published layout (MotionCal
/// rawdata.c send_calibration; Adafruit_Sensor_Calibration): 117, 84; 16 little-endian floats
/// (accelerometer offsets 3, gyroscope offsets 3, V 3, B, W00, W11, W22, W01, W02, W12); CRC-16
/// (reflected 0xA001, initial 0xFFFF), low byte first, so that the CRC over all 68 bytes is 0.
struct Received {
  bool signature_ok = false;
  std::uint16_t crc_of_all = 0xFFFF;
  std::array<float, 16> f{};
};
Received decode_packet(const std::vector<unsigned char>& p) {
  Received r;
  r.signature_ok = p.size() == 68 && p[0] == 117 && p[1] == 84;
  std::uint16_t crc = 0xFFFF;
  for (const unsigned char byte : p) {
    crc ^= byte;
    for (int k = 0; k < 8; ++k)
      crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001) : crc >> 1;
  }
  r.crc_of_all = crc;
  for (std::size_t i = 0; i < 16 && p.size() >= 2 + 4 * (i + 1); ++i) {
    const std::uint32_t u = p[2 + 4 * i] | (p[3 + 4 * i] << 8) | (p[4 + 4 * i] << 16) |
                            (static_cast<std::uint32_t>(p[5 + 4 * i]) << 24);
    std::memcpy(&r.f[i], &u, 4);
  }
  return r;
}

/// Reads `n` bytes from the master within `timeout_s`.
std::vector<unsigned char> read_bytes(int fd, std::size_t n, double timeout_s) {
  std::vector<unsigned char> out;
  const auto t0 = Clock::now();
  while (out.size() < n && seconds_since(t0) < timeout_s) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    unsigned char buf[256];
    const ssize_t k = ::read(fd, buf, std::min(sizeof buf, n - out.size()));
    if (k > 0) out.insert(out.end(), buf, buf + k);
  }
  return out;
}

// The interface in a real terminal (tmux): the map, the verdict and the hint appear; s writes the
// file; w writes the packet, which decodes, and the board's Cal1:/Cal2: echo confirms it; q exits
// 0.
TEST_F(Live, TerminalInterfaceUnderTmux) {
  const Recording rec(1000);
  const fs::path port = dir_ / "port", cal = dir_ / "cal.json", code = dir_ / "exit_code";
  Pty pty;
  link_port(port, pty.name);
  Tmux tmux(dir_);
  const std::string cmd = "'" + kExe + "' live '" + port.string() + "' -o '" + cal.string() +
                          "' --autosave '" + (dir_ / "auto.json").string() + "'; echo \\$? > '" +
                          code.string() + "'";
  ASSERT_EQ(tmux.run("new-session -d -x 132 -y 40 \"" + cmd + "\""), 0);
  // The recording at 1 kHz (1 s).
  const auto t0 = Clock::now();
  for (std::size_t i = 0; i < rec.counts.size(); ++i) {
    pty.write_all(rec.lines(i));
    std::this_thread::sleep_until(t0 + std::chrono::microseconds(1000 * (i + 1)));
  }
  std::string pane = tmux.wait_for(dir_, "1000 samples", 10);
  pane = tmux.wait_for(dir_, "verdict ", 10);
  EXPECT_NE(pane.find("+Z hemisphere"), std::string::npos) << pane;
  EXPECT_NE(pane.find("-Z hemisphere"), std::string::npos) << pane;
  EXPECT_NE(pane.find("##########"), std::string::npos) << pane;
  EXPECT_NE(pane.find("verdict good"), std::string::npos) << pane;
  EXPECT_NE(pane.find("next: "), std::string::npos) << pane;
  EXPECT_NE(pane.find("motioncal-raw (uT)"), std::string::npos) << pane;

  ASSERT_EQ(tmux.run("send-keys s"), 0);
  pane = tmux.wait_for(dir_, "written to", 10);
  ASSERT_TRUE(fs::exists(cal)) << pane;
  const auto saved = read_json(cal);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(saved["hard_iron"][i].get<double>(), rec.truth.hard_iron[i], 0.1);

  // w: the test is the board. It reads the packet, decodes it, and prints Cal1:/Cal2: back as
  // Adafruit's calibration example does (3 and 4 decimals).
  ASSERT_EQ(tmux.run("send-keys w"), 0);
  const std::vector<unsigned char> packet = read_bytes(pty.master, 68, 10);
  ASSERT_EQ(packet.size(), 68u) << tmux.pane(dir_);
  const Received r = decode_packet(packet);
  EXPECT_TRUE(r.signature_ok);
  EXPECT_EQ(r.crc_of_all, 0);
  for (int i = 0; i < 6; ++i) EXPECT_EQ(r.f[static_cast<std::size_t>(i)], 0.0f);
  const auto b = saved["hard_iron"], w = saved["soft_iron"];
  for (int i = 0; i < 3; ++i) EXPECT_EQ(r.f[static_cast<std::size_t>(6 + i)], b[i].get<float>());
  EXPECT_EQ(r.f[9], saved["field_strength"].get<float>());
  EXPECT_EQ(r.f[10], w[0][0].get<float>());
  EXPECT_EQ(r.f[11], w[1][1].get<float>());
  EXPECT_EQ(r.f[12], w[2][2].get<float>());
  EXPECT_EQ(r.f[13], w[0][1].get<float>());
  EXPECT_EQ(r.f[14], w[0][2].get<float>());
  EXPECT_EQ(r.f[15], w[1][2].get<float>());
  char cal1[256], cal2[256];
  std::snprintf(cal1, sizeof cal1,
                "Cal1:0.000,0.000,0.000,0.000,0.000,0.000,%.3f,%.3f,%.3f,%.3f\r\n", r.f[6], r.f[7],
                r.f[8], r.f[9]);
  std::snprintf(cal2, sizeof cal2, "Cal2:%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f,%.4f\r\n", r.f[10],
                r.f[13], r.f[14], r.f[13], r.f[11], r.f[15], r.f[14], r.f[15], r.f[12]);
  pty.write_all(std::string(cal1) + cal2);
  pane = tmux.wait_for(dir_, "calibration confirmed", 10);
  EXPECT_NE(pane.find("device: calibration confirmed by its Cal1:/Cal2: echo"), std::string::npos)
      << pane;
  if (const char* keep = std::getenv("MAGCAL_LIVE_SCREEN")) write_file(keep, pane);

  ASSERT_EQ(tmux.run("send-keys q"), 0);
  const auto t1 = Clock::now();
  while (!fs::exists(code) && seconds_since(t1) < 10)
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  std::this_thread::sleep_for(std::chrono::milliseconds(100));
  EXPECT_EQ(slurp(code), "0\n");
}

}  // namespace
