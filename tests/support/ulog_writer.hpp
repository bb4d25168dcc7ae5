// A small PX4 ULog writer for the tests: the 16-byte header, then messages appended one by one,
// written from the published file-format description (little endian; each message a uint16
// size, a uint8 type and its body). It writes what a test needs, including wrong bytes.
#pragma once

#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <string>
#include <string_view>

namespace magcal::test {

class UlogWriter {
 public:
  /// The header: the magic, version 1 and the log's start time in microseconds.
  explicit UlogWriter(std::uint64_t start_us = 1'000'000) {
    bytes_ = std::string("ULog\x01\x12\x35", 7);
    bytes_ += '\x01';
    u64(&bytes_, start_us);
  }

  /// Appends a message of `type` with `body`.
  UlogWriter& message(char type, std::string_view body) {
    u16(&bytes_, static_cast<std::uint16_t>(body.size()));
    bytes_ += type;
    bytes_ += body;
    return *this;
  }
  /// Flag bits ('B'): incompat_flags[0] and the first appended-data offset.
  UlogWriter& flag_bits(std::uint8_t incompat0 = 0, std::uint64_t appended = 0) {
    std::string b(16, '\0');
    b[8] = static_cast<char>(incompat0);
    u64(&b, appended);
    u64(&b, 0);
    u64(&b, 0);
    return message('B', b);
  }
  /// A format ('F'): "name:uint64_t timestamp;float x;..."
  UlogWriter& format(std::string_view text) { return message('F', text); }
  /// A float parameter ('P').
  UlogWriter& param(std::string_view name, float value) {
    const std::string key = "float " + std::string(name);
    std::string b(1, static_cast<char>(key.size()));
    b += key;
    f32(&b, value);
    return message('P', b);
  }
  /// An int32 parameter ('P').
  UlogWriter& param_int(std::string_view name, std::int32_t value) {
    const std::string key = "int32_t " + std::string(name);
    std::string b(1, static_cast<char>(key.size()));
    b += key;
    u32(&b, static_cast<std::uint32_t>(value));
    return message('P', b);
  }
  /// An information message ('I') with a string value.
  UlogWriter& info(std::string_view key, std::string_view value) {
    std::string b(1, static_cast<char>(key.size()));
    b += key;
    b += value;
    return message('I', b);
  }
  /// A subscription ('A').
  UlogWriter& add(std::uint8_t multi_id, std::uint16_t msg_id, std::string_view topic) {
    std::string b(1, static_cast<char>(multi_id));
    u16(&b, msg_id);
    b += topic;
    return message('A', b);
  }
  /// A data message ('D') with `payload` after the msg_id.
  UlogWriter& data(std::uint16_t msg_id, std::string_view payload) {
    std::string b;
    u16(&b, msg_id);
    b += payload;
    return message('D', b);
  }
  /// A log string ('L').
  UlogWriter& log_string(std::string_view text, std::uint64_t t = 0) {
    std::string b(1, '6');
    u64(&b, t);
    b += text;
    return message('L', b);
  }
  /// A sync message ('S').
  UlogWriter& sync() { return message('S', std::string("\x2F\x73\x13\x20\x25\x0C\xBB\x12", 8)); }
  /// A dropout ('O') of `ms` milliseconds.
  UlogWriter& dropout(std::uint16_t ms) {
    std::string b;
    u16(&b, ms);
    return message('O', b);
  }
  /// Raw bytes, as they are.
  UlogWriter& raw(std::string_view b) {
    bytes_ += b;
    return *this;
  }

  const std::string& bytes() const { return bytes_; }
  std::size_t size() const { return bytes_.size(); }

  // Little-endian packing for payloads.
  static void u16(std::string* s, std::uint16_t v) {
    for (int k = 0; k < 2; ++k) *s += static_cast<char>((v >> (8 * k)) & 0xFF);
  }
  static void u32(std::string* s, std::uint32_t v) {
    for (int k = 0; k < 4; ++k) *s += static_cast<char>((v >> (8 * k)) & 0xFF);
  }
  static void u64(std::string* s, std::uint64_t v) {
    for (int k = 0; k < 8; ++k) *s += static_cast<char>((v >> (8 * k)) & 0xFF);
  }
  static void f32(std::string* s, float v) {
    std::uint32_t u;
    std::memcpy(&u, &v, 4);
    u32(s, u);
  }
  /// A payload of a uint64 time stamp followed by floats.
  static std::string stamped(std::uint64_t t, std::initializer_list<float> values) {
    std::string s;
    u64(&s, t);
    for (const float v : values) f32(&s, v);
    return s;
  }

 private:
  std::string bytes_;
};

}  // namespace magcal::test
