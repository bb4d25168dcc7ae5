// magcal live: where the lines come from. A serial device opened in raw mode with POSIX termios
// (USB CDC-ACM, FTDI and pseudo-terminals alike), reopened when it comes back after an unplug;
// standard input; or a recording played at a given rate.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace magcal::cli {

/// The termios speed constant of a baud rate; nullopt for a rate termios has no constant for.
std::optional<unsigned> baud_constant(int baud);

/// A byte source the live loop polls.
class LineSource {
 public:
  virtual ~LineSource() = default;
  /// The descriptor to poll for input; -1 while there is none (a device away, a replay).
  virtual int fd() const = 0;
  enum class Read { kData, kNothing, kGone, kEnd };
  /// Appends what is available now to `out`, without blocking. kGone: the device went away
  /// (EIO, hang-up); kEnd: the input is over (end of standard input or of a replay).
  virtual Read read(std::string* out, double now_s) = 0;
  /// Tries to open (again); true when open. `error` says why not.
  virtual bool open(std::string* error) = 0;
  /// Writes every byte; false with `error` when it cannot.
  virtual bool write(std::string_view bytes, std::string* error) = 0;
  /// Whether open() is worth retrying after kGone (a serial device; not standard input).
  virtual bool reconnects() const = 0;
  virtual bool writable() const = 0;
};

/// A serial device (or a path to one: a /dev/serial/by-id link), raw, 8N1, at `baud`.
class SerialPort : public LineSource {
 public:
  SerialPort(std::string path, unsigned speed) : path_(std::move(path)), speed_(speed) {}
  ~SerialPort() override;
  int fd() const override { return fd_; }
  Read read(std::string* out, double now_s) override;
  bool open(std::string* error) override;
  bool write(std::string_view bytes, std::string* error) override;
  bool reconnects() const override { return true; }
  bool writable() const override { return fd_ >= 0; }

 private:
  void close();
  std::string path_;
  unsigned speed_;
  int fd_ = -1;
};

/// A source that is not a device: nothing to reopen and nothing to write the calibration to.
class NonDeviceSource : public LineSource {
 public:
  bool open(std::string*) override { return true; }
  bool write(std::string_view, std::string* error) override;
  bool reconnects() const override { return false; }
  bool writable() const override { return false; }

 protected:
  /// `what`: the source in the message of write(), "standard input", "a replay".
  explicit NonDeviceSource(const char* what) : what_(what) {}

 private:
  const char* what_;
};

/// Standard input (a pipe or a file); its end ends the session.
class StdinSource : public NonDeviceSource {
 public:
  StdinSource() : NonDeviceSource("standard input") {}
  int fd() const override { return done_ ? -1 : 0; }
  Read read(std::string* out, double now_s) override;

 private:
  bool done_ = false;
};

/// A recording's lines, released at their own times (a header's time column in seconds: time_s,
/// time, t, timestamp, seconds_elapsed) or, with `rate_hz` or without such a column, at
/// `rate_hz` (default kDefaultRateHz) sample lines per second (other lines go with the next
/// sample line), from the time the first read() is made.
class ReplaySource : public NonDeviceSource {
 public:
  static constexpr double kDefaultRateHz = 100;  ///< the rate MotionCal's sketches print at
  /// Throws std::runtime_error when the file cannot be read.
  ReplaySource(const std::string& path, std::optional<double> rate_hz);
  int fd() const override { return -1; }
  Read read(std::string* out, double now_s) override;

 private:
  std::vector<std::string> lines_;
  std::size_t next_ = 0;
  std::size_t released_ = 0;  ///< sample lines released so far
  double rate_hz_;
  std::vector<double> times_;  ///< each line's time (s), empty without a time column
  std::optional<double> start_s_, first_time_;
};

}  // namespace magcal::cli
