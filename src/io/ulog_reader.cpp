#include "magcal/io/ulog_reader.hpp"

#include <fmt/format.h>
#include <sys/stat.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <map>
#include <memory>
#include <optional>
#include <string_view>
#include <tuple>
#include <utility>
#include <vector>

#include "magcal/io/input_error.hpp"

namespace magcal::io {
namespace {

constexpr unsigned char kMagic[7] = {'U', 'L', 'o', 'g', 0x01, 0x12, 0x35};
constexpr unsigned char kSyncMagic[8] = {0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12};
constexpr std::size_t kHeaderSize = 16;
constexpr std::size_t kMessageHeader = 3;  // uint16 size, uint8 type
constexpr std::int32_t kRelativeInvalid = 0x7FFFFFFF;

std::uint16_t le16(const unsigned char* p) {
  return static_cast<std::uint16_t>(p[0] | (p[1] << 8));
}
std::uint32_t le32(const unsigned char* p) {
  return static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
         (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
}
std::uint64_t le64(const unsigned char* p) {
  return static_cast<std::uint64_t>(le32(p)) | (static_cast<std::uint64_t>(le32(p + 4)) << 32);
}
float lef32(const unsigned char* p) {
  const std::uint32_t u = le32(p);
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}
double lef64(const unsigned char* p) {
  const std::uint64_t u = le64(p);
  double d;
  std::memcpy(&d, &u, sizeof d);
  return d;
}

/// A message type as messages show it: 'D' (0x44), or 0x07 when not printable.
std::string type_name(unsigned char t) {
  if (t >= 0x20 && t < 0x7F) return fmt::format("'{}' (0x{:02X})", static_cast<char>(t), t);
  return fmt::format("0x{:02X}", t);
}

// ---------------------------------------------------------------------------------------------
// Bytes in: a file read through a buffer, or a span in memory; the offset of every byte is known.

class Bytes {
 public:
  /// In memory: no copy.
  explicit Bytes(std::span<const unsigned char> data) : data_(data.data()), len_(data.size()) {}
  /// From a file (stdin when `file` is stdin; closed at the end otherwise). The buffer is 1 MiB,
  /// or the size of a smaller regular file (and grows if it grows).
  Bytes(std::FILE* file, std::string name) : file_(file), name_(std::move(name)) {
    std::size_t size = std::size_t{1} << 20;
    struct stat st {};
    if (::fstat(::fileno(file), &st) == 0 && S_ISREG(st.st_mode) && st.st_size >= 0)
      size = std::clamp<std::size_t>(static_cast<std::size_t>(st.st_size) + 1, 4096, size);
    storage_.resize(size);
    data_ = storage_.data();
  }
  ~Bytes() {
    if (file_ != nullptr && file_ != stdin) std::fclose(file_);
  }
  Bytes(const Bytes&) = delete;
  Bytes& operator=(const Bytes&) = delete;

  /// Makes at least `n` bytes available at ptr(); false when the input ends first (available()
  /// then says how many there are).
  bool ensure(std::size_t n) {
    if (len_ - pos_ >= n) return true;
    if (file_ == nullptr || eof_) return false;
    // Messages are at most 65538 bytes: the 1 MiB buffer always holds one after compacting.
    std::memmove(storage_.data(), storage_.data() + pos_, len_ - pos_);
    if (storage_.size() < n) {  // a small file's buffer, and the file grew
      storage_.resize(std::max(n, storage_.size() * 2));
      data_ = storage_.data();
    }
    base_ += pos_;
    len_ -= pos_;
    pos_ = 0;
    while (len_ < n && !eof_) {
      const std::size_t got = std::fread(storage_.data() + len_, 1, storage_.size() - len_, file_);
      len_ += got;
      if (got == 0) {
        if (std::ferror(file_))
          throw InputError(InputErrorKind::kReadFailed, name_, 0, 0,
                           fmt::format("byte {}: read failed: {}", offset() + (len_ - pos_),
                                       std::strerror(errno)));
        eof_ = true;
      }
    }
    return len_ - pos_ >= n;
  }
  std::size_t available() const { return len_ - pos_; }
  const unsigned char* ptr() const { return data_ + pos_; }
  void skip(std::size_t n) { pos_ += n; }
  /// The file offset of ptr().
  std::uint64_t offset() const { return base_ + pos_; }

  /// Whether every byte from here to the end is zero (consumes them).
  bool rest_is_zero() {
    for (;;) {
      if (!ensure(1)) return true;
      const std::size_t n = available();
      for (std::size_t i = 0; i < n; ++i)
        if (ptr()[i] != 0) return false;
      skip(n);
    }
  }
  /// Skips to file offset `target` (not before offset()); false when the input ends first.
  bool seek_forward(std::uint64_t target) {
    while (offset() < target) {
      if (!ensure(1)) return false;
      skip(static_cast<std::size_t>(std::min<std::uint64_t>(available(), target - offset())));
    }
    return true;
  }

 private:
  std::FILE* file_ = nullptr;
  std::string name_;
  std::vector<unsigned char> storage_;
  const unsigned char* data_ = nullptr;
  std::size_t pos_ = 0, len_ = 0;
  std::uint64_t base_ = 0;
  bool eof_ = false;
};

// ---------------------------------------------------------------------------------------------
// Formats (F messages): "name:type field;type[n] field;..." with the types of C, or another
// format's name (a nested type).

struct Field {
  std::string type;  ///< "float", "uint64_t", or a nested format's name
  std::size_t count = 1;
  bool array = false;
  std::string name;
};

struct Format {
  std::string name;
  std::vector<Field> fields;
  std::uint64_t defined_at = 0;
};

std::size_t basic_size(std::string_view t) {
  if (t == "int8_t" || t == "uint8_t" || t == "bool" || t == "char") return 1;
  if (t == "int16_t" || t == "uint16_t") return 2;
  if (t == "int32_t" || t == "uint32_t" || t == "float") return 4;
  if (t == "int64_t" || t == "uint64_t" || t == "double") return 8;
  return 0;
}

/// Where a top-level field lies in a topic's data.
struct FieldAt {
  std::size_t offset = 0;
  const Field* field = nullptr;
};

class Reader {
 public:
  Reader(Bytes* in, std::string name, LogSelection selection)
      : in_(*in), name_(std::move(name)), sel_(std::move(selection)) {}

  LogSamples read();

 private:
  // One series being collected: a sensor triad of one topic instance.
  struct Build {
    std::string topic;
    unsigned instance = 0;
    LogSeries series;
    std::optional<std::uint64_t> last_time_us;
    std::size_t non_finite = 0;
  };
  // How to take a triad and its time out of a topic's data.
  struct Extract {
    Build* build = nullptr;
    std::size_t time_at = 0;              // uint64 timestamp or timestamp_sample
    std::optional<std::size_t> relative;  // int32 *_timestamp_relative (sensor_combined)
    std::size_t at[3] = {0, 0, 0};
    bool is_double = false;
    std::size_t needed = 0;  // bytes of data the fields need
  };
  struct Subscription {
    std::string topic;
    unsigned multi_id = 0;
    std::vector<Extract> extracts;
  };

  [[noreturn]] void fail(std::uint64_t at, const std::string& what) const {
    throw InputError(InputErrorKind::kBadLog, name_, 0, 0, fmt::format("byte {}: {}", at, what));
  }

  void read_header();
  bool read_message();  // false at the end
  void on_flag_bits(const unsigned char* p, std::size_t n, std::uint64_t at);
  void on_format(const unsigned char* p, std::size_t n, std::uint64_t at);
  void on_key_value(const unsigned char* p, std::size_t n, std::uint64_t at, std::size_t skip,
                    bool parameter, const char* what);
  void on_add(const unsigned char* p, std::size_t n, std::uint64_t at);
  void on_data(const unsigned char* p, std::size_t n, std::uint64_t at);

  std::size_t size_of(const std::string& type, std::uint64_t at, int depth);
  std::optional<FieldAt> find_field(const Format& f, std::string_view field, std::uint64_t at);
  std::optional<Extract> extractor(const Format& f, std::uint64_t at, const char* time_field,
                                   const char* relative_field, const char* triad,
                                   const char* const (&xyz)[3], Build* build);
  Build* build(const char* role, const std::string& topic, unsigned instance);
  void attach(Subscription* s, const Format& f, std::uint64_t at);

  void take(Extract& e, const unsigned char* p, std::size_t n, std::uint64_t at);
  LogSamples finish();
  std::string listing() const;
  void warn_corrected(LogSamples* out, const Build& b) const;

  Bytes& in_;
  std::string name_;
  LogSelection sel_;
  std::uint64_t start_us_ = 0;
  std::optional<std::uint64_t> appended_at_;  // the appended data's first byte
  bool first_message_ = true;
  std::map<std::string, Format> formats_;
  // By msg_id (grown to the largest seen; ids are small), null where none is subscribed.
  std::vector<std::unique_ptr<Subscription>> subs_;
  std::map<std::string, double> cal_params_;  // CAL_MAG* as logged
  // Series by role ("mag", "accel", "gyro") and topic instance; nodes are stable for Extract.
  std::map<std::tuple<std::string, std::string, unsigned>, Build> builds_;
  std::vector<std::string> warnings_;
  std::size_t dropouts_ = 0;
  std::uint64_t dropout_ms_ = 0;
  std::size_t unknown_id_messages_ = 0;
  std::uint64_t first_unknown_id_at_ = 0;
};

void Reader::read_header() {
  if (!in_.ensure(kHeaderSize)) {
    const std::size_t n = in_.available();
    if (n >= sizeof kMagic && std::memcmp(in_.ptr(), kMagic, sizeof kMagic) == 0)
      fail(n, fmt::format("the file ends inside the 16-byte ULog header ({} bytes); a log cut off "
                          "before any message has no samples",
                          n));
  }
  if (in_.available() < sizeof kMagic || std::memcmp(in_.ptr(), kMagic, sizeof kMagic) != 0)
    fail(0,
         "found no ULog file magic; expected the bytes 'ULog' 0x01 0x12 0x35 that begin every "
         "PX4 log (.ulg)");
  start_us_ = le64(in_.ptr() + 8);
  in_.skip(kHeaderSize);
}

void Reader::on_flag_bits(const unsigned char* p, std::size_t n, std::uint64_t at) {
  if (n < 40) fail(at, fmt::format("flag bits message ('B') of {} bytes; expected at least 40", n));
  const unsigned char* incompat = p + 8;
  if ((incompat[0] & ~1u) != 0 ||
      std::any_of(incompat + 1, incompat + 8, [](unsigned char c) { return c != 0; }))
    fail(at + kMessageHeader + 8,
         fmt::format("incompatible flag bits {:02X} {:02X} {:02X} {:02X} {:02X} {:02X} {:02X} "
                     "{:02X}; expected at most bit 0 (data appended): this log uses a format "
                     "extension this reader does not know, and cannot be read safely",
                     incompat[0], incompat[1], incompat[2], incompat[3], incompat[4], incompat[5],
                     incompat[6], incompat[7]));
  if ((incompat[0] & 1u) != 0) {
    for (int k = 0; k < 3; ++k) {
      const std::uint64_t off = le64(p + 16 + 8 * k);
      if (off == 0) continue;
      if (off < at)
        fail(at + kMessageHeader + 16 + 8 * k,
             fmt::format("appended data offset {} lies before this message", off));
      if (!appended_at_ || off < *appended_at_) appended_at_ = off;
    }
  }
}

void Reader::on_format(const unsigned char* p, std::size_t n, std::uint64_t at) {
  const std::string_view text(reinterpret_cast<const char*>(p), n);
  const std::size_t colon = text.find(':');
  if (colon == std::string_view::npos || colon == 0)
    fail(at, "format message ('F') without 'name:'; expected 'name:type field;...'");
  Format f;
  f.name = std::string(text.substr(0, colon));
  f.defined_at = at;
  std::string_view rest = text.substr(colon + 1);
  while (!rest.empty()) {
    const std::size_t semi = rest.find(';');
    std::string_view item = rest.substr(0, semi);
    rest = semi == std::string_view::npos ? std::string_view{} : rest.substr(semi + 1);
    if (item.empty()) continue;
    const std::size_t space = item.find(' ');
    if (space == std::string_view::npos || space == 0 || space + 1 == item.size())
      fail(at, fmt::format("format '{}': field '{}'; expected 'TYPE NAME' or 'TYPE[N] NAME'",
                           f.name, item));
    Field fd;
    std::string_view type = item.substr(0, space);
    fd.name = std::string(item.substr(space + 1));
    const std::size_t bracket = type.find('[');
    if (bracket != std::string_view::npos) {
      if (type.back() != ']' || bracket == 0)
        fail(at, fmt::format("format '{}': field type '{}'; expected 'TYPE[N]'", f.name, type));
      const std::string_view digits = type.substr(bracket + 1, type.size() - bracket - 2);
      std::size_t count = 0;
      for (const char c : digits) {
        if (c < '0' || c > '9' || count > 65535)
          fail(at, fmt::format("format '{}': array length '{}'; expected a number up to 65535",
                               f.name, digits));
        count = count * 10 + static_cast<std::size_t>(c - '0');
      }
      if (digits.empty() || count > 65535)
        fail(at, fmt::format("format '{}': array length '{}'; expected a number up to 65535",
                             f.name, digits));
      fd.count = count;
      fd.array = true;
      type = type.substr(0, bracket);
    }
    fd.type = std::string(type);
    f.fields.push_back(std::move(fd));
  }
  formats_[f.name] = std::move(f);
}

void Reader::on_key_value(const unsigned char* p, std::size_t n, std::uint64_t at, std::size_t skip,
                          bool parameter, const char* what) {
  if (n < skip + 1)
    fail(at, fmt::format("{} of {} bytes; expected at least {}", what, n, skip + 1));
  const std::size_t key_len = p[skip];
  if (skip + 1 + key_len > n)
    fail(at, fmt::format("{}: key of {} bytes in a message of {}; expected the key to fit", what,
                         key_len, n));
  const std::string_view key(reinterpret_cast<const char*>(p + skip + 1), key_len);
  const std::size_t space = key.find(' ');
  if (space == std::string_view::npos || space == 0)
    fail(at, fmt::format("{}: key '{}'; expected 'TYPE NAME'", what, key));
  if (!parameter) return;
  const std::string_view type = key.substr(0, space), pname = key.substr(space + 1);
  const std::size_t value_len = n - skip - 1 - key_len;
  const unsigned char* v = p + skip + 1 + key_len;
  if (type != "float" && type != "int32_t")
    fail(at, fmt::format("parameter '{}' of type '{}'; expected float or int32_t", pname, type));
  if (value_len != 4)
    fail(at, fmt::format("parameter '{}' with a {}-byte value; expected 4", pname, value_len));
  if (pname.starts_with("CAL_MAG"))
    cal_params_[std::string(pname)] = type == "float"
                                          ? static_cast<double>(lef32(v))
                                          : static_cast<double>(static_cast<std::int32_t>(le32(v)));
}

std::size_t Reader::size_of(const std::string& type, std::uint64_t at, int depth) {
  if (const std::size_t b = basic_size(type); b != 0) return b;
  if (depth > 16) fail(at, fmt::format("nested type '{}' more than 16 levels deep", type));
  const auto it = formats_.find(type);
  if (it == formats_.end())
    fail(at, fmt::format("field of type '{}', which no format message ('F') defines; expected a C "
                         "type or a defined format",
                         type));
  std::size_t size = 0;
  for (const Field& fd : it->second.fields) size += fd.count * size_of(fd.type, at, depth + 1);
  return size;
}

std::optional<FieldAt> Reader::find_field(const Format& f, std::string_view field,
                                          std::uint64_t at) {
  std::size_t offset = 0;
  for (const Field& fd : f.fields) {
    if (fd.name == field) return FieldAt{offset, &fd};
    offset += fd.count * size_of(fd.type, at, 0);
  }
  return std::nullopt;
}

Reader::Build* Reader::build(const char* role, const std::string& topic, unsigned instance) {
  Build& b = builds_[{role, topic, instance}];
  b.topic = topic;
  b.instance = instance;
  b.series.source = fmt::format("{}[{}]", topic, instance);
  return &b;
}

// The extraction of a triad: either one array field `triad` of 3 floats/doubles, or three scalar
// fields `xyz`; time from `time_field` (falling back to "timestamp"), plus `relative_field`.
std::optional<Reader::Extract> Reader::extractor(const Format& f, std::uint64_t at,
                                                 const char* time_field, const char* relative_field,
                                                 const char* triad, const char* const (&xyz)[3],
                                                 Build* b) {
  Extract e;
  e.build = b;
  std::optional<FieldAt> t = find_field(f, time_field, at);
  if (!t) t = find_field(f, "timestamp", at);
  if (!t) return std::nullopt;
  if (t->field->type != "uint64_t" || t->field->array)
    fail(f.defined_at, fmt::format("format '{}': field '{}' of type '{}'; expected uint64_t",
                                   f.name, t->field->name, t->field->type));
  e.time_at = t->offset;
  e.needed = t->offset + 8;
  if (relative_field != nullptr) {
    const std::optional<FieldAt> r = find_field(f, relative_field, at);
    if (!r) return std::nullopt;
    if (r->field->type != "int32_t" || r->field->array)
      fail(f.defined_at, fmt::format("format '{}': field '{}' of type '{}'; expected int32_t",
                                     f.name, relative_field, r->field->type));
    e.relative = r->offset;
    e.needed = std::max(e.needed, r->offset + 4);
  }
  const auto check_type = [&](const FieldAt& fa) {
    if (fa.field->type != "float" && fa.field->type != "double")
      fail(f.defined_at, fmt::format("format '{}': field '{}' of type '{}'; expected float", f.name,
                                     fa.field->name, fa.field->type));
    return fa.field->type == "double";
  };
  if (triad != nullptr) {
    const std::optional<FieldAt> a = find_field(f, triad, at);
    if (!a) return std::nullopt;
    if (a->field->count != 3 || !a->field->array)
      fail(f.defined_at, fmt::format("format '{}': field '{}' with {} values; expected 3", f.name,
                                     triad, a->field->count));
    e.is_double = check_type(*a);
    const std::size_t w = e.is_double ? 8 : 4;
    for (std::size_t k = 0; k < 3; ++k) e.at[k] = a->offset + k * w;
  } else {
    bool dbl[3] = {false, false, false};
    for (int k = 0; k < 3; ++k) {
      const std::optional<FieldAt> a = find_field(f, xyz[k], at);
      if (!a) return std::nullopt;
      if (a->field->array)
        fail(f.defined_at, fmt::format("format '{}': field '{}' is an array; expected one value",
                                       f.name, xyz[k]));
      dbl[k] = check_type(*a);
      e.at[k] = a->offset;
    }
    if (dbl[0] != dbl[1] || dbl[1] != dbl[2])
      fail(f.defined_at, fmt::format("format '{}': fields {}, {}, {} of different types; expected "
                                     "three floats",
                                     f.name, xyz[0], xyz[1], xyz[2]));
    e.is_double = dbl[0];
  }
  for (const std::size_t a : e.at) e.needed = std::max(e.needed, a + (e.is_double ? 8 : 4));
  return e;
}

void Reader::attach(Subscription* s, const Format& f, std::uint64_t at) {
  static constexpr const char* kXyz[3] = {"x", "y", "z"};
  static constexpr const char* kNone[3] = {"", "", ""};
  const std::string& t = s->topic;
  const unsigned id = s->multi_id;
  const auto add = [&](std::optional<Extract> e) {
    if (e) s->extracts.push_back(*e);
  };
  if (t == "sensor_mag") {
    add(extractor(f, at, "timestamp_sample", nullptr, nullptr, kXyz, build("mag", t, id)));
  } else if (t == "vehicle_magnetometer") {
    add(extractor(f, at, "timestamp_sample", nullptr, "magnetometer_ga", kNone,
                  build("mag", t, id)));
  } else if (t == "sensor_combined") {
    if (find_field(f, "magnetometer_ga", at))
      add(extractor(f, at, "timestamp", "magnetometer_timestamp_relative", "magnetometer_ga", kNone,
                    build("mag", t, id)));
    if (id == 0) {
      add(extractor(f, at, "timestamp", "accelerometer_timestamp_relative", "accelerometer_m_s2",
                    kNone, build("accel", t, id)));
      add(extractor(f, at, "timestamp", nullptr, "gyro_rad", kNone, build("gyro", t, id)));
    }
  } else if ((t == "sensor_accel" || t == "sensor_gyro") && id == 0) {
    add(extractor(f, at, "timestamp_sample", nullptr, nullptr, kXyz,
                  build(t == "sensor_accel" ? "accel" : "gyro", t, id)));
  }
}

void Reader::on_add(const unsigned char* p, std::size_t n, std::uint64_t at) {
  if (n < 4) fail(at, fmt::format("add-logged message ('A') of {} bytes; expected at least 4", n));
  Subscription s;
  s.multi_id = p[0];
  const std::uint16_t id = le16(p + 1);
  s.topic = std::string(reinterpret_cast<const char*>(p + 3), n - 3);
  const auto f = formats_.find(s.topic);
  if (f == formats_.end())
    fail(at, fmt::format("add-logged message for '{}', which no format message ('F') defines; "
                         "expected formats before the subscriptions",
                         s.topic));
  attach(&s, f->second, at);
  if (subs_.size() <= id) subs_.resize(std::size_t{id} + 1);
  subs_[id] = std::make_unique<Subscription>(std::move(s));
}

void Reader::take(Extract& e, const unsigned char* p, std::size_t n, std::uint64_t at) {
  if (n < e.needed)
    fail(at, fmt::format("data message ('D') for {} with {} bytes of data; its format needs at "
                         "least {}",
                         e.build->series.source, n, e.needed));
  std::uint64_t t = le64(p + e.time_at);
  if (e.relative) {
    const auto rel = static_cast<std::int32_t>(le32(p + *e.relative));
    if (rel == kRelativeInvalid) return;  // no sample of this sensor in the message
    t = static_cast<std::uint64_t>(static_cast<std::int64_t>(t) + rel);
  }
  Build& b = *e.build;
  if (b.last_time_us && *b.last_time_us == t) return;  // the same sample again
  b.last_time_us = t;
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k)
    v[k] = e.is_double ? lef64(p + e.at[k]) : static_cast<double>(lef32(p + e.at[k]));
  if (!v.allFinite()) {
    ++b.non_finite;
    return;
  }
  b.series.values.push_back(v);
  b.series.time_s.push_back(static_cast<double>(static_cast<std::int64_t>(t - start_us_)) / 1e6);
  b.series.byte_offsets.push_back(at);
}

void Reader::on_data(const unsigned char* p, std::size_t n, std::uint64_t at) {
  if (n < 2) fail(at, fmt::format("data message ('D') of {} bytes; expected at least 2", n));
  const std::uint16_t id = le16(p);
  Subscription* s = id < subs_.size() ? subs_[id].get() : nullptr;
  if (s == nullptr) {
    if (unknown_id_messages_++ == 0) first_unknown_id_at_ = at;
    return;
  }
  for (Extract& e : s->extracts) take(e, p + 2, n - 2, at);
}

// Reads one message; false at the end of the log (a clean end, a truncated message or a
// zero-filled tail: the last two warn).
bool Reader::read_message() {
  if (!in_.ensure(kMessageHeader)) {
    if (in_.available() == 0) return false;
    warnings_.push_back(fmt::format(
        "{}: byte {}: the log ends inside a message header ({} of 3 bytes); read up to the last "
        "whole message (a log cut off, e.g. when the flight controller lost power)",
        name_, in_.offset(), in_.available()));
    return false;
  }
  const std::uint64_t at = in_.offset();
  const std::size_t size = le16(in_.ptr());
  const unsigned char type = in_.ptr()[2];
  // The logger may cut a message short where the appended data begins: drop it, go on there.
  if (appended_at_ && at < *appended_at_ && at + kMessageHeader + size > *appended_at_) {
    if (!in_.seek_forward(*appended_at_)) return false;
    appended_at_.reset();
    return true;
  }
  static constexpr std::string_view kTypes = "BFIMPQARDLCSO";
  if (kTypes.find(static_cast<char>(type)) == std::string_view::npos || type == 0) {
    if (in_.rest_is_zero()) {
      warnings_.push_back(fmt::format(
          "{}: byte {}: the log ends in zero bytes where a message was expected; read up to the "
          "last whole message (blocks never written, e.g. when the flight controller lost power)",
          name_, at));
      return false;
    }
    fail(at + 2, fmt::format("found message type {}; expected one of B F I M P Q A R D L C S O",
                             type_name(type)));
  }
  if (!in_.ensure(kMessageHeader + size)) {
    warnings_.push_back(fmt::format(
        "{}: byte {}: the log ends inside a {} message ({} bytes, {} present); read up to the "
        "last whole message (a log cut off, e.g. when the flight controller lost power)",
        name_, at, type_name(type), size, in_.available() - kMessageHeader));
    return false;
  }
  const unsigned char* p = in_.ptr() + kMessageHeader;
  const bool first = first_message_;
  first_message_ = false;
  switch (type) {
    case 'B':
      if (!first)
        fail(at,
             "flag bits message ('B') after other messages; expected it only right after "
             "the header");
      on_flag_bits(p, size, at);
      break;
    case 'F':
      on_format(p, size, at);
      break;
    case 'I':
      on_key_value(p, size, at, 0, false, "information message ('I')");
      break;
    case 'M':
      on_key_value(p, size, at, 1, false, "multi information message ('M')");
      break;
    case 'P':
      on_key_value(p, size, at, 0, true, "parameter message ('P')");
      break;
    case 'Q':
      on_key_value(p, size, at, 1, false, "default parameter message ('Q')");
      break;
    case 'A':
      on_add(p, size, at);
      break;
    case 'R':
      if (size < 2) fail(at, fmt::format("remove message ('R') of {} bytes; expected 2", size));
      if (le16(p) < subs_.size()) subs_[le16(p)].reset();
      break;
    case 'D':
      on_data(p, size, at);
      break;
    case 'L':
      if (size < 9)
        fail(at, fmt::format("logging message ('L') of {} bytes; expected at least 9", size));
      break;
    case 'C':
      if (size < 11)
        fail(at,
             fmt::format("tagged logging message ('C') of {} bytes; expected at least 11", size));
      break;
    case 'S':
      if (size < 8 || std::memcmp(p, kSyncMagic, 8) != 0)
        fail(at + kMessageHeader,
             "sync message ('S') without its magic bytes 2F 73 13 20 25 0C BB 12");
      break;
    case 'O':
      if (size < 2) fail(at, fmt::format("dropout message ('O') of {} bytes; expected 2", size));
      ++dropouts_;
      dropout_ms_ += le16(p);
      break;
    default:
      break;
  }
  in_.skip(kMessageHeader + size);
  return true;
}

std::string Reader::listing() const {
  std::string s;
  for (const char* topic : kUlogMagTopics)
    for (const auto& [key, b] : builds_)
      if (std::get<0>(key) == "mag" && b.topic == topic)
        s += fmt::format(
            "\n  {} instance {}: {} samples{}", b.topic, b.instance, b.series.values.size(),
            b.topic == "sensor_mag" ? " (raw, sensor frame)" : " (already offset-corrected)");
  return s.empty() ? "\n  (no magnetometer topic)" : s;
}

void Reader::warn_corrected(LogSamples* out, const Build& b) const {
  std::string offsets;
  for (int n = 0; n < 4; ++n) {
    // A slot whose device id is logged as 0 holds no sensor's calibration.
    const auto id = cal_params_.find(fmt::format("CAL_MAG{}_ID", n));
    if (id != cal_params_.end() && id->second == 0) continue;
    for (const char* axis : {"X", "Y", "Z"}) {
      const auto it = cal_params_.find(fmt::format("CAL_MAG{}_{}OFF", n, axis));
      if (it != cal_params_.end())
        offsets += fmt::format("{}{} = {:.6g}", offsets.empty() ? "" : ", ", it->first, it->second);
    }
  }
  out->warnings.push_back(fmt::format(
      "{}: the magnetometer is read from {}, which PX4 writes after applying its stored "
      "calibration ({}); the fit measures the error that calibration left, not the sensor's own. "
      "For the raw field, log sensor_mag (PX4's sensor-comparison logging profile)",
      name_, b.series.source,
      offsets.empty() ? "the log holds no CAL_MAGn_XOFF/YOFF/ZOFF parameters"
                      : "gauss, the log's " + offsets));
}

LogSamples Reader::finish() {
  LogSamples out;
  out.format = InputFormat::kUlog;
  out.mag_units = "gauss";
  std::vector<Build*> mags;
  for (auto& [key, b] : builds_)
    if (std::get<0>(key) == "mag" && !b.series.values.empty()) mags.push_back(&b);
  const auto has = [&](std::string_view topic) {
    return std::any_of(mags.begin(), mags.end(), [&](const Build* b) { return b->topic == topic; });
  };
  std::string topic = sel_.topic;
  if (!topic.empty()) {
    if (std::none_of(std::begin(kUlogMagTopics), std::end(kUlogMagTopics),
                     [&](const char* t) { return topic == t; }))
      throw InputError(
          InputErrorKind::kAmbiguousSeries, name_, 0, 0,
          fmt::format("'{}' is not a magnetometer topic this reader takes (sensor_mag, "
                      "vehicle_magnetometer, sensor_combined); the log holds:{}",
                      topic, listing()));
    if (!has(topic))
      throw InputError(
          InputErrorKind::kAmbiguousSeries, name_, 0, 0,
          fmt::format("no magnetometer samples in topic '{}'; the log holds:{}", topic, listing()));
  } else if (has("sensor_mag")) {
    topic = "sensor_mag";
  } else if (has("vehicle_magnetometer") && has("sensor_combined")) {
    throw InputError(
        InputErrorKind::kAmbiguousSeries, name_, 0, 0,
        fmt::format("several magnetometer topics and none chosen; the log holds:{}", listing()));
  } else if (has("vehicle_magnetometer")) {
    topic = "vehicle_magnetometer";
  } else if (has("sensor_combined")) {
    topic = "sensor_combined";
  } else {
    throw InputError(InputErrorKind::kNoData, name_, 0, 0,
                     "no magnetometer samples: the log has none of the topics sensor_mag, "
                     "vehicle_magnetometer, sensor_combined (with magnetometer_ga)");
  }
  std::vector<Build*> instances;
  for (Build* b : mags)
    if (b->topic == topic && (!sel_.instance || b->instance == *sel_.instance))
      instances.push_back(b);
  if (instances.empty())
    throw InputError(InputErrorKind::kAmbiguousSeries, name_, 0, 0,
                     fmt::format("no instance {} of topic '{}'; the log holds:{}", *sel_.instance,
                                 topic, listing()));
  if (instances.size() > 1)
    throw InputError(InputErrorKind::kAmbiguousSeries, name_, 0, 0,
                     fmt::format("{} instances of topic '{}' and none chosen; the log holds:{}",
                                 instances.size(), topic, listing()));
  // The series are moved out: the reader is done with them (finish() is its last step).
  Build& mag = *instances.front();
  if (topic == "sensor_mag") {
    out.mag_frame = "sensor";
  } else {
    out.mag_frame = "px4-body";
    out.mag_already_corrected = true;
    warn_corrected(&out, mag);
  }
  if (mag.non_finite > 0)
    out.warnings.push_back(fmt::format("{}: skipped {} {} samples with a non-finite value", name_,
                                       mag.non_finite, mag.series.source));
  out.mag = std::move(mag.series);
  // The accelerometer and gyroscope: sensor_combined (body frame) first, else the raw topics.
  const auto pick = [&](const char* role, const char* raw_topic) -> LogSeries {
    for (const char* t : {"sensor_combined", raw_topic}) {
      const auto it = builds_.find({role, t, 0u});
      if (it != builds_.end() && !it->second.series.values.empty())
        return std::move(it->second.series);
    }
    return {};
  };
  out.accel = pick("accel", "sensor_accel");
  out.gyro = pick("gyro", "sensor_gyro");
  out.warnings.insert(out.warnings.end(), warnings_.begin(), warnings_.end());
  if (dropouts_ > 0)
    out.warnings.push_back(
        fmt::format("{}: the log reports {} dropout{} ({} ms in all) where the "
                    "logger lost data",
                    name_, dropouts_, dropouts_ == 1 ? "" : "s", dropout_ms_));
  if (unknown_id_messages_ > 0)
    out.warnings.push_back(fmt::format(
        "{}: byte {}: skipped {} data message{} of a msg_id that "
        "no add-logged message ('A') subscribed",
        name_, first_unknown_id_at_, unknown_id_messages_, unknown_id_messages_ == 1 ? "" : "s"));
  return out;
}

LogSamples Reader::read() {
  read_header();
  while (read_message()) {
  }
  return finish();
}

}  // namespace

LogSamples read_ulog(const std::string& path, const LogSelection& selection) {
  const std::string name = path == "-" ? "<stdin>" : path;
  std::FILE* f = path == "-" ? stdin : std::fopen(path.c_str(), "rb");
  if (f == nullptr)
    throw InputError(InputErrorKind::kCannotOpen, name, 0, 0,
                     fmt::format("cannot open: {}", std::strerror(errno)));
  Bytes in(f, name);
  return Reader(&in, name, selection).read();
}

LogSamples read_ulog_bytes(std::span<const unsigned char> bytes, const std::string& name,
                           const LogSelection& selection) {
  Bytes in(bytes);
  return Reader(&in, name, selection).read();
}

}  // namespace magcal::io
