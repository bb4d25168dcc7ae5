// ArduPilot DataFlash (.BIN) reader: FMT-driven message parsing, resynchronisation on the
// message header, and the undoing of ArduPilot's compass correction (docs/formats.md).
#include "magcal/io/dataflash_reader.hpp"

#include <fmt/format.h>

#include <Eigen/LU>
#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <string_view>
#include <utility>

#include "magcal/io/input_error.hpp"

namespace magcal::io {

namespace {

constexpr unsigned char kHead1 = 0xA3;
constexpr unsigned char kHead2 = 0x95;
constexpr int kFmtType = 128;
constexpr int kFmtLength = 89;  // 3 + B B n N Z
// ArduPilot applies COMPASS_SCALE only inside this range (AP_Compass: COMPASS_MIN_SCALE_FACTOR
// = 1/1.5, COMPASS_MAX_SCALE_FACTOR = 1.5); 0 means "not set".
constexpr double kMaxScaleFactor = 1.5;

/// Bytes of one field of type character `t`, 0 for a character the format does not define.
int field_size(char t) {
  switch (t) {
    case 'b':
    case 'B':
    case 'M':
      return 1;
    case 'h':
    case 'H':
    case 'c':
    case 'C':
      return 2;
    case 'i':
    case 'I':
    case 'f':
    case 'n':
    case 'e':
    case 'E':
    case 'L':
      return 4;
    case 'd':
    case 'q':
    case 'Q':
      return 8;
    case 'N':
      return 16;
    case 'Z':
    case 'a':
      return 64;
    default:
      return 0;
  }
}

/// The unsigned little-endian integer of `Bytes` bytes at p (a copy on a little-endian host).
template <int Bytes>
std::uint64_t little_endian(const unsigned char* p) {
  if constexpr (std::endian::native == std::endian::little) {
    std::uint64_t v = 0;
    std::memcpy(&v, p, Bytes);
    return v;
  } else {
    std::uint64_t v = 0;
    for (int i = Bytes - 1; i >= 0; --i) v = (v << 8) | p[i];
    return v;
  }
}

template <typename Signed, typename Unsigned>
double as_signed(std::uint64_t v) {
  return static_cast<double>(static_cast<Signed>(static_cast<Unsigned>(v)));
}

/// The number a numeric field holds, in the unit its type character implies (c, C, e, E are
/// hundredths, L is 1e-7 degrees); NaN for the text and array types.
double field_value(char t, const unsigned char* p) {
  switch (t) {
    case 'b':
      return as_signed<std::int8_t, std::uint8_t>(p[0]);
    case 'B':
    case 'M':
      return p[0];
    case 'h':
      return as_signed<std::int16_t, std::uint16_t>(little_endian<2>(p));
    case 'H':
      return static_cast<double>(little_endian<2>(p));
    case 'c':
      return as_signed<std::int16_t, std::uint16_t>(little_endian<2>(p)) / 100.0;
    case 'C':
      return static_cast<double>(little_endian<2>(p)) / 100.0;
    case 'i':
      return as_signed<std::int32_t, std::uint32_t>(little_endian<4>(p));
    case 'I':
      return static_cast<double>(little_endian<4>(p));
    case 'e':
      return as_signed<std::int32_t, std::uint32_t>(little_endian<4>(p)) / 100.0;
    case 'E':
      return static_cast<double>(little_endian<4>(p)) / 100.0;
    case 'L':
      return as_signed<std::int32_t, std::uint32_t>(little_endian<4>(p)) * 1e-7;
    case 'q':
      return static_cast<double>(static_cast<std::int64_t>(little_endian<8>(p)));
    case 'Q':
      return static_cast<double>(little_endian<8>(p));
    case 'f': {
      const auto bits = static_cast<std::uint32_t>(little_endian<4>(p));
      float f;
      std::memcpy(&f, &bits, sizeof f);
      return f;
    }
    case 'd': {
      const std::uint64_t bits = little_endian<8>(p);
      double d;
      std::memcpy(&d, &bits, sizeof d);
      return d;
    }
    default:
      return std::numeric_limits<double>::quiet_NaN();
  }
}

/// A text field (n, N, Z) up to its first NUL.
std::string field_text(const unsigned char* p, int size) {
  int n = 0;
  while (n < size && p[n] != 0) ++n;
  return std::string(reinterpret_cast<const char*>(p), static_cast<std::size_t>(n));
}

std::string printable(std::string_view s) {
  std::string out;
  for (const char c : s) {
    const auto u = static_cast<unsigned char>(c);
    if (u >= 0x20 && u < 0x7f)
      out += c;
    else
      out += fmt::format("\\x{:02x}", u);
  }
  return out;
}

std::string hex_bytes(const unsigned char* p, std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += fmt::format("{}0x{:02X}", i ? " " : "", p[i]);
  return s;
}

/// What a message type is to this reader.
enum class Kind : std::uint8_t { kOther, kFmt, kMag, kImu, kAcc, kGyr, kAtt, kParm };

/// A format with what the reader needs of it: byte offsets of the fields it reads.
struct Layout {
  DataflashFormat format;
  Kind kind = Kind::kOther;
  int name_instance = 0;  ///< MAG2 -> 1, IMU3 -> 2, ACC1 -> 0 (older logs' per-instance names)
  std::vector<int> offsets;
  int time = -1;  ///< field index of TimeUS (or TimeMS)
  double time_to_us = 1.0;
  int instance = -1;                 ///< field index of I
  std::array<int, 3> a{-1, -1, -1};  ///< MagX/Y/Z, AccX/Y/Z, Roll/Pitch/Yaw, PARM Name/Value
  std::array<int, 3> b{-1, -1, -1};  ///< MAG OfsX/Y/Z, IMU GyrX/Y/Z
  std::array<int, 3> c{-1, -1, -1};  ///< MAG MOX/MOY/MOZ
};

int column(const DataflashFormat& f, std::string_view name) {
  for (std::size_t i = 0; i < f.columns.size(); ++i)
    if (f.columns[i] == name) return static_cast<int>(i);
  return -1;
}

std::array<int, 3> columns3(const DataflashFormat& f, std::string_view x, std::string_view y,
                            std::string_view z) {
  return {column(f, x), column(f, y), column(f, z)};
}

bool all_found(const std::array<int, 3>& c) {
  return c[0] >= 0 && c[1] >= 0 && c[2] >= 0;
}

/// "MAG" -> 0, "MAG2" -> 1, "ACC1" -> 0, "ACC3" -> 2 (older logs name each instance's message);
/// -1 when `name` is not base[digit].
int name_instance(std::string_view name, std::string_view base) {
  if (name.substr(0, base.size()) != base) return -1;
  const std::string_view rest = name.substr(base.size());
  if (rest.empty()) return 0;
  if (rest.size() == 1 && rest[0] >= '1' && rest[0] <= '9') return rest[0] - '1';
  return -1;
}

struct MagSample {
  Eigen::Vector3d logged;  ///< MagX/Y/Z as logged
  Eigen::Vector3d motor;   ///< MOX/MOY/MOZ (0 when the format has none)
  Eigen::Vector3d ofs;     ///< OfsX/Y/Z (NaN when the format has none)
  double time_us;
  std::uint64_t offset;
  std::uint64_t seq;  ///< the message's number in the log, for the parameters in effect
};

struct Triad {
  LogSeries series;
  std::vector<double> time_us;
};

/// Parameter values with the message number at which each was logged.
using ParamHistory = std::map<std::string, std::vector<std::pair<std::uint64_t, double>>>;

/// The value of `name` in effect at message `seq`: the last logged at or before it, else the first
/// logged (parameters are written at the start of a log, sometimes after the first samples).
std::optional<double> value_at(const ParamHistory& h, const std::string& name, std::uint64_t seq) {
  const auto it = h.find(name);
  if (it == h.end() || it->second.empty()) return std::nullopt;
  double v = it->second.front().second;
  for (const auto& [s, value] : it->second) {
    if (s > seq) break;
    v = value;
  }
  return v;
}

std::string fmt_num(double v) {
  return fmt::format("{:.6g}", v);
}

/// Reads a file in chunks; a window of at least 258 bytes can always be made contiguous.
class ByteSource {
 public:
  ByteSource(const std::string& path, const std::string& display, std::size_t buffer_size)
      : display_(display), buf_(std::max<std::size_t>(buffer_size, 512)) {
    if (path == "-") {
      file_ = stdin;
    } else {
      file_ = std::fopen(path.c_str(), "rb");
      if (file_ == nullptr)
        throw InputError(InputErrorKind::kCannotOpen, display_, 0, 0,
                         fmt::format("cannot open the file: {}; check the path and permissions",
                                     std::strerror(errno)));
      owned_ = true;
    }
  }
  ~ByteSource() {
    if (owned_) std::fclose(file_);
  }
  ByteSource(const ByteSource&) = delete;
  ByteSource& operator=(const ByteSource&) = delete;

  /// Makes at least `n` bytes (n <= 512) available from the current position, fewer only at the
  /// end of the file; returns how many are available.
  std::size_t ensure(std::size_t n) {
    if (end_ - begin_ >= n || eof_) return end_ - begin_;
    std::memmove(buf_.data(), buf_.data() + begin_, end_ - begin_);
    base_ += begin_;
    end_ -= begin_;
    begin_ = 0;
    while (end_ < n && !eof_) {
      const std::size_t got = std::fread(buf_.data() + end_, 1, buf_.size() - end_, file_);
      if (got == 0) {
        if (std::ferror(file_))
          throw InputError(InputErrorKind::kReadFailed, display_, 0, 0,
                           fmt::format("cannot read the file: {}", std::strerror(errno)));
        eof_ = true;
      }
      end_ += got;
    }
    return end_ - begin_;
  }
  const unsigned char* data() const { return buf_.data() + begin_; }
  std::uint64_t offset() const { return base_ + begin_; }
  void advance(std::size_t n) { begin_ += n; }
  /// Skips to the next 0xA3 0x95 after the current byte (or to the end); returns bytes skipped.
  std::uint64_t skip_to_header() {
    std::uint64_t skipped = 0;
    advance(1);
    ++skipped;
    for (;;) {
      const std::size_t avail = ensure(2);
      if (avail < 2) {
        advance(avail);
        return skipped + avail;
      }
      const auto* p = data();
      const void* hit = std::memchr(p, kHead1, avail);
      if (hit == nullptr) {
        advance(avail);
        skipped += avail;
        continue;
      }
      const auto at = static_cast<std::size_t>(static_cast<const unsigned char*>(hit) - p);
      if (at + 1 >= avail) {  // 0xA3 as the window's last byte: refill and look again
        advance(at);
        skipped += at;
        if (ensure(2) < 2) {
          const std::size_t rest = end_ - begin_;
          advance(rest);
          return skipped + rest;
        }
        if (data()[1] == kHead2) return skipped;
        advance(1);
        ++skipped;
        continue;
      }
      if (p[at + 1] == kHead2) {
        advance(at);
        return skipped + at;
      }
      advance(at + 1);
      skipped += at + 1;
    }
  }

 private:
  std::string display_;
  std::FILE* file_ = nullptr;
  bool owned_ = false;
  std::vector<unsigned char> buf_;
  std::size_t begin_ = 0, end_ = 0;
  std::uint64_t base_ = 0;
  bool eof_ = false;
};

class Parser {
 public:
  Parser(std::string display, const DataflashOptions& options)
      : display_(std::move(display)), options_(options) {
    DataflashFormat fmt_format;
    fmt_format.type = kFmtType;
    fmt_format.length = kFmtLength;
    fmt_format.name = "FMT";
    fmt_format.format = "BBnNZ";
    fmt_format.columns = {"Type", "Length", "Name", "Format", "Columns"};
    install(fmt_format, 0);
  }

  void run(ByteSource& src) {
    if (src.ensure(2) < 2 || src.data()[0] != kHead1 || src.data()[1] != kHead2) {
      const std::size_t n = std::min<std::size_t>(src.ensure(3), 3);
      throw InputError(
          InputErrorKind::kBadLog, display_, 0, 0,
          fmt::format("byte 0: found {}, expected the DataFlash message header 0xA3 0x95 (an "
                      "ArduPilot .BIN log starts with an FMT message: 0xA3 0x95 0x80); check that "
                      "this is the log",
                      n == 0 ? std::string("an empty file") : hex_bytes(src.data(), n)));
    }
    for (;;) {
      const std::size_t avail = src.ensure(3);
      if (avail == 0) break;
      const unsigned char* p = src.data();
      if (avail < 3 || p[0] != kHead1 || p[1] != kHead2 || !layouts_[p[2]]) {
        if (avail < 3 && p[0] == kHead1 && (avail < 2 || p[1] == kHead2)) {
          truncate(src.offset(), "a message header", avail, 3);
          src.advance(avail);
          break;
        }
        skip(src);
        continue;
      }
      const Layout& layout = *layouts_[p[2]];
      const auto length = static_cast<std::size_t>(layout.format.length);
      const std::size_t have = src.ensure(length + 2);
      p = src.data();
      if (have < length) {
        truncate(src.offset(), fmt::format("a message of type {}", layout.format.name), have,
                 length);
        src.advance(have);
        break;
      }
      if (!followed(p, have, length)) {
        // Just after skipped bytes, a header is trusted only when the next message starts where
        // this one ends: otherwise it was a chance 0xA3 0x95 inside the damage.
        if (resyncing_) {
          skip(src);
          continue;
        }
        // In step with the messages before, the message is taken, unless a header inside it
        // starts a message that the next one confirms: then it was cut short (the logger started
        // a new block after a power loss) and its bytes are skipped.
        const std::size_t wide = src.ensure(512);
        p = src.data();
        if (const std::size_t k = confirmed_header_inside(p, wide, length); k != 0) {
          record_skip(src.offset(), k);
          src.advance(k);
          resyncing_ = false;
          continue;
        }
      }
      resyncing_ = false;
      handle(layout, p, src.offset());
      src.advance(length);
    }
    log_.bytes_read = src.offset();
  }

  DataflashLog finish();

 private:
  /// Whether the `length` bytes at p are followed by a message header, or by the file's end
  /// (`have` bytes are available at p).
  static bool followed(const unsigned char* p, std::size_t have, std::size_t length) {
    return have == length || (have == length + 1 && p[length] == kHead1) ||
           (have >= length + 2 && p[length] == kHead1 && p[length + 1] == kHead2);
  }

  /// The offset k (1 <= k < length) of the first header inside the `length` bytes at p whose
  /// type is defined and whose message is followed by another (or the file's end); 0 if none.
  std::size_t confirmed_header_inside(const unsigned char* p, std::size_t have,
                                      std::size_t length) const {
    for (std::size_t k = 1; k < length && k + 3 <= have; ++k) {
      if (p[k] != kHead1 || p[k + 1] != kHead2 || !layouts_[p[k + 2]]) continue;
      const auto l2 = static_cast<std::size_t>(layouts_[p[k + 2]]->format.length);
      if (k + l2 <= have && followed(p + k, have - k, l2)) return k;
    }
    return 0;
  }

  void record_skip(std::uint64_t at, std::uint64_t n) {
    if (skipped_runs_ == 0) first_skip_ = at;
    if (skipped_runs_ == 0 || at != last_skip_end_) ++skipped_runs_;  // one run of damage
    last_skip_end_ = at + n;
    log_.bytes_skipped += n;
  }

  void skip(ByteSource& src) {
    const std::uint64_t at = src.offset();
    record_skip(at, src.skip_to_header());
    resyncing_ = true;
  }

  void truncate(std::uint64_t at, const std::string& what, std::size_t have, std::size_t need) {
    log_.truncated = true;
    log_.samples.warnings.push_back(fmt::format(
        "{}: byte {}: the log ends inside {} ({} of its {} bytes): read up to the last whole "
        "message (a flight controller that lost power while logging leaves such a file)",
        display_, at, what, have, need));
  }

  [[noreturn]] void bad_fmt(std::uint64_t at, const std::string& what) const {
    throw InputError(InputErrorKind::kBadLog, display_, 0, 0,
                     fmt::format("byte {}: {}; the log is damaged or not an ArduPilot DataFlash "
                                 "log",
                                 at, what));
  }

  void install(const DataflashFormat& f, std::uint64_t at) {
    auto layout = std::make_unique<Layout>();
    layout->format = f;
    int offset = 3;
    for (const char t : f.format) {
      layout->offsets.push_back(offset);
      offset += field_size(t);
    }
    const auto& n = f.name;
    layout->time = column(f, "TimeUS");
    if (layout->time < 0 && (layout->time = column(f, "TimeMS")) >= 0) layout->time_to_us = 1e3;
    layout->instance = column(f, "I");
    int inst;
    if (f.type == kFmtType) {
      layout->kind = Kind::kFmt;
    } else if ((inst = name_instance(n, "MAG")) >= 0) {
      layout->kind = Kind::kMag;
      layout->name_instance = inst;
      layout->a = columns3(f, "MagX", "MagY", "MagZ");
      layout->b = columns3(f, "OfsX", "OfsY", "OfsZ");
      layout->c = columns3(f, "MOX", "MOY", "MOZ");
      if (!all_found(layout->a))
        bad_fmt(at, fmt::format("found the {} format with the columns '{}', expected MagX, MagY "
                                "and MagZ among them",
                                n, fmt::join(f.columns, ",")));
    } else if ((inst = name_instance(n, "IMU")) >= 0) {
      layout->kind = Kind::kImu;
      layout->name_instance = inst;
      layout->a = columns3(f, "AccX", "AccY", "AccZ");
      layout->b = columns3(f, "GyrX", "GyrY", "GyrZ");
      if (!all_found(layout->a) || !all_found(layout->b)) layout->kind = Kind::kOther;
    } else if ((inst = name_instance(n, "ACC")) >= 0) {
      layout->kind = Kind::kAcc;
      layout->name_instance = inst;
      layout->a = columns3(f, "AccX", "AccY", "AccZ");
      if (!all_found(layout->a)) layout->kind = Kind::kOther;
    } else if ((inst = name_instance(n, "GYR")) >= 0) {
      layout->kind = Kind::kGyr;
      layout->name_instance = inst;
      layout->a = columns3(f, "GyrX", "GyrY", "GyrZ");
      if (!all_found(layout->a)) layout->kind = Kind::kOther;
    } else if (n == "ATT") {
      layout->kind = Kind::kAtt;
      layout->a = columns3(f, "Roll", "Pitch", "Yaw");
      if (!all_found(layout->a)) layout->kind = Kind::kOther;
    } else if (n == "PARM") {
      layout->kind = Kind::kParm;
      layout->a = {column(f, "Name"), column(f, "Value"), 0};
      if (layout->a[0] < 0 || layout->a[1] < 0) layout->kind = Kind::kOther;
    }
    layouts_[static_cast<std::size_t>(f.type)] = std::move(layout);
    log_.formats[f.type] = f;
  }

  void read_fmt(const unsigned char* p, std::uint64_t at) {
    DataflashFormat f;
    f.type = p[3];
    f.length = p[4];
    f.name = field_text(p + 5, 4);
    f.format = field_text(p + 9, 16);
    const std::string columns = field_text(p + 25, 64);
    std::size_t start = 0;
    while (!columns.empty()) {
      const std::size_t comma = columns.find(',', start);
      f.columns.push_back(columns.substr(start, comma - start));
      if (comma == std::string::npos) break;
      start = comma + 1;
    }
    int size = 3;
    for (std::size_t i = 0; i < f.format.size(); ++i) {
      const int s = field_size(f.format[i]);
      if (s == 0)
        bad_fmt(at, fmt::format("found the type character '{}' (field {}) in the format '{}' of "
                                "the {} message, expected one of bBhHiIfdnNZcCeELMqQa",
                                printable(std::string(1, f.format[i])), i + 1, printable(f.format),
                                printable(f.name)));
      size += s;
    }
    if (size != f.length)
      bad_fmt(at, fmt::format("found the {} message defined with a length of {} bytes, expected "
                              "{} (3 header bytes and the fields of its format '{}')",
                              printable(f.name), f.length, size, printable(f.format)));
    if (f.columns.size() != f.format.size())
      bad_fmt(at, fmt::format("found {} column names for the {} fields of the {} message ('{}'), "
                              "expected one per field",
                              f.columns.size(), f.format.size(), printable(f.name),
                              printable(columns)));
    if (f.type == kFmtType && f.format != "BBnNZ")
      bad_fmt(at, fmt::format("found FMT defined as '{}', expected 'BBnNZ'", printable(f.format)));
    install(f, at);
  }

  double num(const Layout& l, const unsigned char* p, int field) const {
    const auto i = static_cast<std::size_t>(field);
    return field_value(l.format.format[i], p + l.offsets[i]);
  }
  Eigen::Vector3d num3(const Layout& l, const unsigned char* p, const std::array<int, 3>& f) const {
    return {num(l, p, f[0]), num(l, p, f[1]), num(l, p, f[2])};
  }
  int instance_of(const Layout& l, const unsigned char* p) const {
    if (l.instance < 0) return l.name_instance;
    const double v = num(l, p, l.instance);
    return std::isfinite(v) && v >= 0 && v < 256 ? static_cast<int>(v) : 0;
  }
  /// The message's time in microseconds; a message without a time field (or with a float one
  /// that is not finite) takes the last time the log gave, so that times are always finite.
  double time_us(const Layout& l, const unsigned char* p) {
    if (l.time < 0) return last_time_us_;
    const double t = num(l, p, l.time) * l.time_to_us;
    if (!std::isfinite(t)) return last_time_us_;
    if (!have_origin_) {
      origin_us_ = t;
      have_origin_ = true;
    }
    last_time_us_ = t;
    return t;
  }

  void push(Triad& t, const Eigen::Vector3d& v, double time, std::uint64_t at) {
    if (!finite(v, at)) return;
    t.series.values.push_back(v);
    t.time_us.push_back(time);
    t.series.byte_offsets.push_back(at);
  }

  /// Counts a value that is not a finite number (a float field of a damaged log), to leave out.
  bool finite(const Eigen::Vector3d& v, std::uint64_t at) {
    if (v.allFinite()) return true;
    if (nonfinite_++ == 0) first_nonfinite_ = at;
    return false;
  }

  void handle(const Layout& l, const unsigned char* p, std::uint64_t at) {
    ++counts_[static_cast<std::size_t>(l.format.type)];
    const std::uint64_t seq = seq_++;
    switch (l.kind) {
      case Kind::kOther:
        if (l.time >= 0) (void)time_us(l, p);
        return;
      case Kind::kFmt:
        read_fmt(p, at);
        return;
      case Kind::kMag: {
        MagSample s;
        s.time_us = time_us(l, p);
        s.logged = num3(l, p, l.a);
        s.motor = all_found(l.c) ? num3(l, p, l.c) : Eigen::Vector3d::Zero();
        s.ofs = all_found(l.b)
                    ? num3(l, p, l.b)
                    : Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
        s.offset = at;
        s.seq = seq;
        mags_[instance_of(l, p)].push_back(s);
        return;
      }
      case Kind::kImu: {
        const double t = time_us(l, p);
        const int i = instance_of(l, p);
        push(imu_accel_[i], num3(l, p, l.a), t, at);
        push(imu_gyro_[i], num3(l, p, l.b), t, at);
        return;
      }
      case Kind::kAcc:
        push(acc_[instance_of(l, p)], num3(l, p, l.a), time_us(l, p), at);
        return;
      case Kind::kGyr:
        push(gyr_[instance_of(l, p)], num3(l, p, l.a), time_us(l, p), at);
        return;
      case Kind::kAtt:
        push(att_, num3(l, p, l.a), time_us(l, p), at);
        return;
      case Kind::kParm: {
        const auto ni = static_cast<std::size_t>(l.a[0]);
        const char t = l.format.format[ni];
        const int size = field_size(t);
        if (t != 'n' && t != 'N' && t != 'Z') return;
        std::string name = field_text(p + l.offsets[ni], size);
        const double value = num(l, p, l.a[1]);
        auto& h = params_[std::move(name)];
        if (h.empty() || h.back().second != value) h.emplace_back(seq, value);
        return;
      }
    }
  }

  void finish_triad(Triad& t, LogSeries& out, const std::string& source) const {
    out = std::move(t.series);
    out.source = source;
    out.time_s.clear();
    for (const double us : t.time_us) out.time_s.push_back((us - origin_us_) * 1e-6);
  }

  /// The instance to take from a per-instance map: 0 when present, else the lowest.
  template <typename Map>
  static const typename Map::key_type* pick(const Map& m) {
    if (m.empty()) return nullptr;
    return m.count(0) ? &m.find(0)->first : &m.begin()->first;
  }

  void undo_correction(std::vector<MagSample>& samples, int instance);

  std::string display_;
  DataflashOptions options_;
  std::array<std::unique_ptr<Layout>, 256> layouts_{};
  std::array<std::size_t, 256> counts_{};
  std::uint64_t seq_ = 0;
  std::uint64_t skipped_runs_ = 0, first_skip_ = 0;
  std::uint64_t last_skip_end_ = 0;
  bool resyncing_ = false;  ///< bytes were just skipped
  std::uint64_t nonfinite_ = 0, first_nonfinite_ = 0;
  double origin_us_ = 0, last_time_us_ = 0;
  bool have_origin_ = false;
  std::map<int, std::vector<MagSample>> mags_;
  std::map<int, Triad> imu_accel_, imu_gyro_, acc_, gyr_;
  Triad att_;
  ParamHistory params_;
  DataflashLog log_;
};

/// The parameter-name suffix of compass state `n`: "", "2", "3".
std::string suffix(int n) {
  return n == 0 ? std::string() : std::to_string(n + 1);
}

void Parser::undo_correction(std::vector<MagSample>& samples, int instance) {
  auto& warnings = log_.samples.warnings;
  // MAG instance i is ArduPilot's compass of priority i; its parameters (COMPASS_OFS*, ...)
  // belong to the compass state whose COMPASS_DEV_ID* equals COMPASS_PRIO{i+1}_ID (firmware
  // 4.1 on; older ones have no PRIO parameters and instance i is state i).
  int state = instance;
  const auto prio = value_at(params_, fmt::format("COMPASS_PRIO{}_ID", instance + 1), 0);
  if (prio && *prio != 0) {
    for (int n = 0; n < 3; ++n) {
      const auto id = value_at(params_, "COMPASS_DEV_ID" + suffix(n), 0);
      if (id && *id == *prio) state = n;
    }
  }
  const std::string sfx = suffix(state);
  const std::array<std::string, 10> names = {"COMPASS_OFS" + sfx + "_X", "COMPASS_OFS" + sfx + "_Y",
                                             "COMPASS_OFS" + sfx + "_Z", "COMPASS_DIA" + sfx + "_X",
                                             "COMPASS_DIA" + sfx + "_Y", "COMPASS_DIA" + sfx + "_Z",
                                             "COMPASS_ODI" + sfx + "_X", "COMPASS_ODI" + sfx + "_Y",
                                             "COMPASS_ODI" + sfx + "_Z", "COMPASS_SCALE" + sfx};
  const bool have_offsets =
      params_.count(names[0]) && params_.count(names[1]) && params_.count(names[2]);
  const MagSample& first = samples.front();

  auto correction_at = [&](std::uint64_t seq, const MagSample& s) {
    ArdupilotCompassCorrection c;
    auto get = [&](std::size_t k, double fallback) {
      return value_at(params_, names[k], seq).value_or(fallback);
    };
    if (have_offsets)
      c.offsets = {get(0, 0), get(1, 0), get(2, 0)};
    else
      c.offsets = s.ofs;
    c.diagonals = {get(3, 0), get(4, 0), get(5, 0)};
    if (c.diagonals.isZero()) c.diagonals.setOnes();  // ArduPilot's own reading of DIA = 0
    c.offdiagonals = {get(6, 0), get(7, 0), get(8, 0)};
    const double scale = get(9, 0);
    c.scale = scale >= 1.0 / kMaxScaleFactor && scale <= kMaxScaleFactor ? scale : 1.0;
    return c;
  };

  if (!have_offsets && !first.ofs.allFinite()) {
    warnings.push_back(fmt::format(
        "{}: MAG[{}] is the field after ArduPilot's calibration, and the log has neither the "
        "{} parameters nor MAG offsets to undo it with: the values are kept as logged (already "
        "corrected)",
        display_, instance, names[0]));
    log_.samples.mag_already_corrected = true;
    return;
  }

  // The points where one of the parameters changed during the log.
  std::vector<std::uint64_t> changes;
  for (const auto& n : names) {
    const auto it = params_.find(n);
    if (it == params_.end()) continue;
    for (std::size_t k = 1; k < it->second.size(); ++k) changes.push_back(it->second[k].first);
  }
  std::sort(changes.begin(), changes.end());
  changes.erase(std::unique(changes.begin(), changes.end()), changes.end());
  std::vector<ArdupilotCompassCorrection> epochs;
  epochs.push_back(correction_at(0, first));
  for (const std::uint64_t seq : changes) epochs.push_back(correction_at(seq, first));

  const ArdupilotCompassCorrection& c0 = epochs.front();
  log_.correction = c0;
  for (const auto& c : epochs) {
    const double det = c.matrix().determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-9 || !c.offsets.allFinite())
      throw InputError(
          InputErrorKind::kBadLog, display_, 0, 0,
          fmt::format("byte {}: found compass parameters that cannot be undone ({}, {} and {}: "
                      "offsets ({}, {}, {}), soft-iron determinant {}), expected finite offsets "
                      "and an invertible matrix; read the values as corrected instead",
                      first.offset, names[0], names[3], names[6], fmt_num(c.offsets.x()),
                      fmt_num(c.offsets.y()), fmt_num(c.offsets.z()), fmt_num(det)));
  }

  // (M s)^-1 once per set of parameters (the matrix is checked invertible above), not a solve
  // per sample.
  std::vector<Eigen::Matrix3d> inverses;
  for (const auto& c : epochs) inverses.push_back((c.matrix() * c.scale).inverse());
  std::size_t e = 0;
  for (auto& s : samples) {
    while (e < changes.size() && changes[e] <= s.seq) ++e;
    // Without COMPASS_OFS parameters, each sample's logged offsets.
    const Eigen::Vector3d& o = have_offsets ? epochs[e].offsets : s.ofs;
    s.logged = inverses[e] * (s.logged - s.motor) - o;
  }

  // Which parameters and values: the user needs to know that these were taken out (and that an
  // export replaces them).
  const auto v3 = [&](std::size_t k) {
    return fmt::format("({}, {}, {})", fmt_num(value_at(params_, names[k], 0).value_or(0)),
                       fmt_num(value_at(params_, names[k + 1], 0).value_or(0)),
                       fmt_num(value_at(params_, names[k + 2], 0).value_or(0)));
  };
  std::string offsets_text =
      have_offsets
          ? fmt::format("COMPASS_OFS{}_X/Y/Z = {}", sfx, v3(0))
          : fmt::format(
                "the offsets MAG.OfsX/Y/Z logs, ({}, {}, {}) (no COMPASS_OFS{} "
                "parameters in the log)",
                fmt_num(c0.offsets.x()), fmt_num(c0.offsets.y()), fmt_num(c0.offsets.z()), sfx);
  const auto scale = value_at(params_, names[9], 0);
  const auto motct = value_at(params_, "COMPASS_MOTCT", 0);
  std::string motor_text;
  double max_motor = 0;
  for (const auto& s : samples) max_motor = std::max(max_motor, s.motor.cwiseAbs().maxCoeff());
  motor_text = fmt::format(
      "the motor compensation MAG.MOX/MOY/MOZ as logged (COMPASS_MOTCT = {}, COMPASS_MOT{}_X/Y/Z "
      "= ({}, {}, {}); largest |MO| {} mG)",
      motct ? fmt_num(*motct) : std::string("absent"), sfx,
      fmt_num(value_at(params_, "COMPASS_MOT" + sfx + "_X", 0).value_or(0)),
      fmt_num(value_at(params_, "COMPASS_MOT" + sfx + "_Y", 0).value_or(0)),
      fmt_num(value_at(params_, "COMPASS_MOT" + sfx + "_Z", 0).value_or(0)), fmt_num(max_motor));
  const std::string ext_name = state == 0 ? "COMPASS_EXTERNAL" : "COMPASS_EXTERN" + sfx;
  const auto ext = value_at(params_, ext_name, 0);
  const auto orient = value_at(params_, "COMPASS_ORIENT" + sfx, 0);
  const auto ahrs = value_at(params_, "AHRS_ORIENTATION", 0);
  std::string frame_text;
  if (ext && *ext == 0)
    frame_text = fmt::format("{} = 0, an internal compass: after AHRS_ORIENTATION = {}", ext_name,
                             ahrs ? fmt_num(*ahrs) : std::string("absent"));
  else
    frame_text = fmt::format("after COMPASS_ORIENT{} = {}", sfx,
                             orient ? fmt_num(*orient) : std::string("absent"));
  warnings.push_back(fmt::format(
      "{}: MAG[{}] is logged after ArduPilot's calibration; it is undone with the log's own "
      "values: {}, COMPASS_DIA{}_X/Y/Z = {}, COMPASS_ODI{}_X/Y/Z = {}, COMPASS_SCALE{} = {}{}, and "
      "{}. The fit is of the uncorrected field in ArduPilot's body frame ({}), in mG, where the "
      "COMPASS_* parameters apply: parameters exported from it replace these",
      display_, instance, offsets_text, sfx, v3(3), sfx, v3(6), sfx,
      scale ? fmt_num(*scale) : std::string("absent"),
      c0.scale == 1.0 && scale && *scale != 1.0 ? " (not applied: outside [0.667, 1.5])" : "",
      motor_text, frame_text));
  if (!changes.empty())
    warnings.push_back(fmt::format(
        "{}: the compass parameters of MAG[{}] changed {} times during the log; each sample is "
        "undone with the values in effect when it was logged",
        display_, instance, changes.size()));
  // The offsets MAG logs are the ones ArduPilot used (whole mG): a disagreement means the
  // parameters read are not this compass's.
  if (have_offsets && first.ofs.allFinite() && (first.ofs - c0.offsets).cwiseAbs().maxCoeff() > 1.5)
    warnings.push_back(fmt::format(
        "{}: byte {}: MAG[{}] logs the offsets ({}, {}, {}), but {} are {}: the parameters may "
        "belong to another compass, and the undone values may be wrong",
        display_, first.offset, instance, fmt_num(first.ofs.x()), fmt_num(first.ofs.y()),
        fmt_num(first.ofs.z()), "COMPASS_OFS" + sfx + "_X/Y/Z", v3(0)));
}

DataflashLog Parser::finish() {
  for (std::size_t t = 0; t < counts_.size(); ++t)
    if (counts_[t] != 0 && layouts_[t]) log_.message_counts[layouts_[t]->format.name] += counts_[t];
  for (const auto& [name, history] : params_) log_.parameters[name] = history.back().second;
  for (const auto& [i, v] : mags_) log_.mag_instances[i] = v.size();
  auto& out = log_.samples;
  out.format = InputFormat::kDataflash;
  if (log_.bytes_skipped != 0)
    out.warnings.push_back(fmt::format(
        "{}: skipped {} bytes in {} places (the first at byte {}) that were not a DataFlash "
        "message, up to the next 0xA3 0x95 header: damaged log data, as a log written while the "
        "power failed has",
        display_, log_.bytes_skipped, skipped_runs_, first_skip_));

  if (mags_.empty()) {
    std::string held;
    for (const auto& [name, count] : log_.message_counts)
      held += fmt::format("{}{} {}", held.empty() ? "" : ", ", name, count);
    throw InputError(InputErrorKind::kNoData, display_, 0, 0,
                     fmt::format("found no MAG message in {} bytes ({}), expected the compass "
                                 "messages; log the compass (LOG_BITMASK) and record again",
                                 log_.bytes_read, held.empty() ? "no messages" : held));
  }
  int instance = options_.instance;
  if (instance < 0) {
    instance = *pick(mags_);
  } else if (!mags_.count(instance)) {
    std::string held;
    for (const auto& [i, v] : mags_)
      held += fmt::format("{}{} ({} messages)", held.empty() ? "" : ", ", i, v.size());
    throw InputError(
        InputErrorKind::kAmbiguousSeries, display_, 0, 0,
        fmt::format("found no MAG instance {}, expected one the log holds: {}", instance, held));
  }
  log_.instance = instance;
  if (options_.instance < 0 && mags_.size() > 1) {
    std::string others;
    for (const auto& [i, v] : mags_)
      if (i != instance)
        others += fmt::format("{}{} ({} messages)", others.empty() ? "" : ", ", i, v.size());
    out.warnings.push_back(fmt::format(
        "{}: MAG instance {} read (ArduPilot's first compass); the log also holds instance {}: "
        "choose the instance to read another",
        display_, instance, others));
  }
  auto& samples = mags_[instance];
  out.mag_units = "mG";
  out.mag_frame = "ardupilot-body";
  if (options_.autopilot_corrected) {
    out.mag_already_corrected = true;
    out.warnings.push_back(fmt::format(
        "{}: MAG[{}] is read as logged, with ArduPilot's calibration (COMPASS_OFS*, DIA*, ODI*, "
        "SCALE*, motor compensation) applied: a fit of it is a correction on top of those",
        display_, instance));
  } else {
    undo_correction(samples, instance);
  }
  out.mag.source = fmt::format("MAG[{}]", instance);
  out.mag.values.reserve(samples.size());
  out.mag.time_s.reserve(samples.size());
  out.mag.byte_offsets.reserve(samples.size());
  for (const auto& s : samples) {
    if (!finite(s.logged, s.offset)) continue;
    out.mag.values.push_back(s.logged);
    out.mag.time_s.push_back((s.time_us - origin_us_) * 1e-6);
    out.mag.byte_offsets.push_back(s.offset);
  }
  if (out.mag.values.empty())
    throw InputError(InputErrorKind::kNoData, display_, 0, 0,
                     fmt::format("byte {}: found {} MAG[{}] messages, none with finite values, "
                                 "expected numbers; the log is damaged",
                                 samples.front().offset, samples.size(), instance));
  // The accelerometer and gyroscope: IMU when the log has it, else ACC and GYR.
  if (const int* i = pick(imu_accel_)) {
    finish_triad(imu_accel_[*i], out.accel, fmt::format("IMU[{}]", *i));
    finish_triad(imu_gyro_[*i], out.gyro, fmt::format("IMU[{}]", *i));
  } else {
    if (const int* a = pick(acc_)) finish_triad(acc_[*a], out.accel, fmt::format("ACC[{}]", *a));
    if (const int* g = pick(gyr_)) finish_triad(gyr_[*g], out.gyro, fmt::format("GYR[{}]", *g));
  }
  if (!att_.series.values.empty()) finish_triad(att_, out.attitude, "ATT");
  if (nonfinite_ != 0)
    out.warnings.push_back(fmt::format(
        "{}: left out {} samples whose values are not finite numbers (the first at byte {}): "
        "damaged log data",
        display_, nonfinite_, first_nonfinite_));
  return std::move(log_);
}

}  // namespace

Eigen::Matrix3d ArdupilotCompassCorrection::matrix() const {
  Eigen::Matrix3d m;
  m << diagonals.x(), offdiagonals.x(), offdiagonals.y(),  //
      offdiagonals.x(), diagonals.y(), offdiagonals.z(),   //
      offdiagonals.y(), offdiagonals.z(), diagonals.z();
  return m;
}

Eigen::Vector3d ArdupilotCompassCorrection::undo(const Eigen::Vector3d& corrected_mg,
                                                 const Eigen::Vector3d& motor_offset_mg) const {
  return matrix().lu().solve(corrected_mg - motor_offset_mg) / scale - offsets;
}

DataflashLog read_dataflash(const std::string& path, const DataflashOptions& options) {
  const std::string display = path == "-" ? std::string("<stdin>") : path;
  ByteSource src(path, display, options.buffer_size);
  Parser parser(display, options);
  parser.run(src);
  return parser.finish();
}

}  // namespace magcal::io
