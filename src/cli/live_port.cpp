#include "live_port.hpp"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <stdexcept>

namespace magcal::cli {

std::optional<unsigned> baud_constant(int baud) {
  switch (baud) {
    case 9600:
      return B9600;
    case 19200:
      return B19200;
    case 38400:
      return B38400;
    case 57600:
      return B57600;
    case 115200:
      return B115200;
    case 230400:
      return B230400;
    case 460800:
      return B460800;
    case 500000:
      return B500000;
    case 921600:
      return B921600;
    case 1000000:
      return B1000000;
    case 2000000:
      return B2000000;
    default:
      return std::nullopt;
  }
}

SerialPort::~SerialPort() {
  close();
}

void SerialPort::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

bool SerialPort::open(std::string* error) {
  close();
  const int fd = ::open(path_.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    const int e = errno;
    *error = fmt::format("{}: cannot open: {}{}", path_, std::strerror(e),
                         e == EACCES ? " (on Linux, add yourself to the dialout group)"
                                     : "; 'magcal live --list' names the serial ports");
    return false;
  }
  termios t{};
  if (::tcgetattr(fd, &t) != 0) {
    *error = fmt::format("{}: not a serial device ({}); give a port such as /dev/ttyACM0", path_,
                         std::strerror(errno));
    ::close(fd);
    return false;
  }
  ::cfmakeraw(&t);
  t.c_cflag |= CLOCAL | CREAD;
  ::cfsetispeed(&t, static_cast<speed_t>(speed_));
  ::cfsetospeed(&t, static_cast<speed_t>(speed_));
  if (::tcsetattr(fd, TCSANOW, &t) != 0) {
    *error = fmt::format("{}: cannot set raw mode: {}", path_, std::strerror(errno));
    ::close(fd);
    return false;
  }
  fd_ = fd;
  return true;
}

LineSource::Read SerialPort::read(std::string* out, double) {
  if (fd_ < 0) return Read::kGone;
  char buf[4096];
  bool any = false;
  for (;;) {
    const ssize_t n = ::read(fd_, buf, sizeof buf);
    if (n > 0) {
      out->append(buf, static_cast<std::size_t>(n));
      any = true;
      if (static_cast<std::size_t>(n) < sizeof buf) break;
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) break;
    // 0 (a hang-up) or EIO (the USB device or the pseudo-terminal's master went away).
    close();
    return any ? Read::kData : Read::kGone;
  }
  return any ? Read::kData : Read::kNothing;
}

bool SerialPort::write(std::string_view bytes, std::string* error) {
  if (fd_ < 0) {
    *error = fmt::format("{}: the device is not connected", path_);
    return false;
  }
  std::size_t done = 0;
  int tries = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && (errno == EINTR || ((errno == EAGAIN || errno == EWOULDBLOCK) && ++tries < 200))) {
      ::usleep(5000);
      continue;
    }
    *error = fmt::format("{}: write failed: {}", path_, std::strerror(errno));
    return false;
  }
  ::tcdrain(fd_);
  return true;
}

LineSource::Read StdinSource::read(std::string* out, double) {
  if (done_) return Read::kEnd;
  char buf[4096];
  const ssize_t n = ::read(0, buf, sizeof buf);
  if (n > 0) {
    out->append(buf, static_cast<std::size_t>(n));
    return Read::kData;
  }
  if (n < 0 && (errno == EAGAIN || errno == EINTR)) return Read::kNothing;
  done_ = true;
  return Read::kEnd;
}

bool NonDeviceSource::write(std::string_view, std::string* error) {
  *error = fmt::format("{} is not a device: there is nothing to write the calibration to", what_);
  return false;
}

namespace {

// The fields of a line split at `sep` (' ': runs of spaces and tabs), trimmed of spaces, tabs,
// quotes and a line end.
std::vector<std::string> split(const std::string& line, char sep) {
  std::vector<std::string> out;
  std::string f;
  const auto flush = [&] {
    const auto b = f.find_first_not_of(" \t\r\n\"");
    const auto e = f.find_last_not_of(" \t\r\n\"");
    out.push_back(b == std::string::npos ? "" : f.substr(b, e - b + 1));
    f.clear();
  };
  for (const char c : line) {
    if (c == sep || (sep == ' ' && c == '\t')) {
      if (sep != ' ' || !f.empty()) flush();
    } else {
      f += c;
    }
  }
  if (!f.empty() || sep != ' ') flush();
  return out;
}

// The times of the lines from a header's time column in seconds (time_s, time, t, timestamp,
// seconds_elapsed), each line without one taking the one before; empty when there is none.
std::vector<double> line_times(const std::vector<std::string>& lines) {
  for (std::size_t h = 0; h < lines.size() && h < 50; ++h) {
    const std::string& line = lines[h];
    const char sep = line.find(',') != std::string::npos    ? ','
                     : line.find(';') != std::string::npos  ? ';'
                     : line.find('\t') != std::string::npos ? '\t'
                                                            : ' ';
    const auto fields = split(line, sep);
    std::optional<std::size_t> col;
    for (std::size_t k = 0; k < fields.size() && !col; ++k) {
      std::string name = fields[k];
      for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
      if (name == "time_s" || name == "time" || name == "t" || name == "timestamp" ||
          name == "seconds_elapsed")
        col = k;
    }
    if (!col) continue;
    std::vector<double> times(lines.size(), NAN);
    double last = NAN;
    for (std::size_t i = h + 1; i < lines.size(); ++i) {
      const auto f = split(lines[i], sep);
      if (*col < f.size()) {
        char* end = nullptr;
        const double v = std::strtod(f[*col].c_str(), &end);
        if (end != f[*col].c_str() && std::isfinite(v)) last = v;
      }
      times[i] = last;
    }
    return times;
  }
  return {};
}

}  // namespace

ReplaySource::ReplaySource(const std::string& path, std::optional<double> rate_hz)
    : NonDeviceSource("a replay"), rate_hz_(rate_hz.value_or(kDefaultRateHz)) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(fmt::format("{}: cannot open: {}", path, std::strerror(errno)));
  std::string line;
  while (std::getline(in, line)) lines_.push_back(line + "\n");
  if (!rate_hz) times_ = line_times(lines_);
}

LineSource::Read ReplaySource::read(std::string* out, double now_s) {
  if (!start_s_) start_s_ = now_s;
  if (next_ >= lines_.size()) return Read::kEnd;
  std::size_t sent = 0;
  if (!times_.empty()) {
    // At the recording's own times: a line is due when its time since the first one has passed.
    while (next_ < lines_.size()) {
      const double t = times_[next_];
      if (std::isfinite(t)) {
        if (!first_time_) first_time_ = t;
        if (t - *first_time_ > now_s - *start_s_) break;
      }
      out->append(lines_[next_++]);
      ++sent;
    }
    return sent > 0 ? Read::kData : Read::kNothing;
  }
  // Sample lines due by now: rate_hz per second. A line is counted as a sample when it holds a
  // digit (the parser decides what it really is).
  const auto due = static_cast<std::size_t>((now_s - *start_s_) * rate_hz_) + 1;
  while (next_ < lines_.size() && released_ < due) {
    out->append(lines_[next_]);
    if (lines_[next_].find_first_of("0123456789") != std::string::npos) ++released_;
    ++next_;
    ++sent;
  }
  return sent > 0 ? Read::kData : Read::kNothing;
}

}  // namespace magcal::cli
