// Direct MessagePack reading and writing of the envelope's fixed fields. The header is
// written and read without building a JSON tree (that cost several microseconds per message,
// a noticeable share of a bus hop); only the body goes through nlohmann-json. The bytes are
// ordinary MessagePack, so any reader decodes them, and decode() accepts any key order.
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <nlohmann/json.hpp>

namespace vita::detail::mp {

class Writer {
 public:
  explicit Writer(std::vector<std::uint8_t>& out) : out_(out) {}

  void map_header(std::uint32_t n) {
    if (n < 16) {
      byte(0x80 | n);
    } else {
      byte(0xdf);
      be32(n);
    }
  }
  void str(std::string_view s) {
    const auto n = s.size();
    if (n < 32) {
      byte(static_cast<std::uint8_t>(0xa0 | n));
    } else if (n < 256) {
      byte(0xd9);
      byte(static_cast<std::uint8_t>(n));
    } else if (n < 65536) {
      byte(0xda);
      be16(static_cast<std::uint16_t>(n));
    } else {
      byte(0xdb);
      be32(static_cast<std::uint32_t>(n));
    }
    out_.insert(out_.end(), s.begin(), s.end());
  }
  void uint(std::uint64_t v) {
    if (v < 128) {
      byte(static_cast<std::uint8_t>(v));
    } else if (v <= 0xffffffffu) {
      byte(0xce);
      be32(static_cast<std::uint32_t>(v));
    } else {
      byte(0xcf);
      be64(v);
    }
  }
  void sint(std::int64_t v) {
    if (v >= 0) {
      uint(static_cast<std::uint64_t>(v));
    } else {
      byte(0xd3);
      be64(static_cast<std::uint64_t>(v));
    }
  }
  void raw(const std::vector<std::uint8_t>& bytes) { out_.insert(out_.end(), bytes.begin(), bytes.end()); }

 private:
  void byte(std::uint8_t b) { out_.push_back(b); }
  void be16(std::uint16_t v) {
    byte(static_cast<std::uint8_t>(v >> 8));
    byte(static_cast<std::uint8_t>(v));
  }
  void be32(std::uint32_t v) {
    for (int s = 24; s >= 0; s -= 8) byte(static_cast<std::uint8_t>(v >> s));
  }
  void be64(std::uint64_t v) {
    for (int s = 56; s >= 0; s -= 8) byte(static_cast<std::uint8_t>(v >> s));
  }
  std::vector<std::uint8_t>& out_;
};

class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : p_(data), end_(data + size) {}

  std::size_t offset(const std::uint8_t* base) const { return static_cast<std::size_t>(p_ - base); }
  const std::uint8_t* position() const { return p_; }
  bool at_end() const { return p_ == end_; }

  std::uint32_t map_header() {
    const std::uint8_t b = byte();
    if ((b & 0xf0) == 0x80) return b & 0x0f;
    if (b == 0xde) return be(2);
    if (b == 0xdf) return static_cast<std::uint32_t>(be(4));
    throw std::runtime_error("message envelope is not a map");
  }
  bool is_str() const { return p_ < end_ && ((*p_ & 0xe0) == 0xa0 || *p_ == 0xd9 || *p_ == 0xda || *p_ == 0xdb); }
  std::string_view str() {
    const std::uint8_t b = byte();
    std::size_t n;
    if ((b & 0xe0) == 0xa0) n = b & 0x1f;
    else if (b == 0xd9) n = be(1);
    else if (b == 0xda) n = be(2);
    else if (b == 0xdb) n = be(4);
    else throw std::runtime_error("expected a string");
    need(n);
    std::string_view s(reinterpret_cast<const char*>(p_), n);
    p_ += n;
    return s;
  }
  // Any MessagePack integer, as signed 64 bit (uint64 above INT64_MAX is refused).
  std::int64_t integer() {
    const std::uint8_t b = byte();
    if (b < 0x80) return b;
    if (b >= 0xe0) return static_cast<std::int8_t>(b);
    switch (b) {
      case 0xcc: return static_cast<std::int64_t>(be(1));
      case 0xcd: return static_cast<std::int64_t>(be(2));
      case 0xce: return static_cast<std::int64_t>(be(4));
      case 0xcf: {
        const std::uint64_t v = be(8);
        if (v > static_cast<std::uint64_t>(INT64_MAX)) throw std::runtime_error("integer out of range");
        return static_cast<std::int64_t>(v);
      }
      case 0xd0: return static_cast<std::int8_t>(be(1));
      case 0xd1: return static_cast<std::int16_t>(be(2));
      case 0xd2: return static_cast<std::int32_t>(be(4));
      case 0xd3: return static_cast<std::int64_t>(be(8));
      default: throw std::runtime_error("expected an integer");
    }
  }
  // One complete value as JSON: a direct recursive reader, several times faster than
  // nlohmann's general-purpose MessagePack parser for the small bodies messages carry.
  nlohmann::json value(int depth = 0) {
    if (depth > 256) throw std::runtime_error("nesting too deep");
    const std::uint8_t b = byte();
    if (b < 0x80) return b;
    if (b >= 0xe0) return static_cast<std::int8_t>(b);
    if ((b & 0xf0) == 0x80) return map(b & 0x0f, depth);
    if ((b & 0xf0) == 0x90) return array(b & 0x0f, depth);
    if ((b & 0xe0) == 0xa0) return text(b & 0x1f);
    switch (b) {
      case 0xc0: return nullptr;
      case 0xc2: return false;
      case 0xc3: return true;
      case 0xc4: return binary(be(1));
      case 0xc5: return binary(be(2));
      case 0xc6: return binary(be(4));
      case 0xca: {
        const auto bits = static_cast<std::uint32_t>(be(4));
        float f;
        std::memcpy(&f, &bits, sizeof f);
        return static_cast<double>(f);
      }
      case 0xcb: {
        const std::uint64_t bits = be(8);
        double d;
        std::memcpy(&d, &bits, sizeof d);
        return d;
      }
      case 0xcc: return be(1);
      case 0xcd: return be(2);
      case 0xce: return be(4);
      case 0xcf: return be(8);
      case 0xd0: return static_cast<std::int8_t>(be(1));
      case 0xd1: return static_cast<std::int16_t>(be(2));
      case 0xd2: return static_cast<std::int32_t>(be(4));
      case 0xd3: return static_cast<std::int64_t>(be(8));
      case 0xd9: return text(be(1));
      case 0xda: return text(be(2));
      case 0xdb: return text(be(4));
      case 0xdc: return array(be(2), depth);
      case 0xdd: return array(be(4), depth);
      case 0xde: return map(be(2), depth);
      case 0xdf: return map(be(4), depth);
      default: throw std::runtime_error("unsupported MessagePack type byte " + std::to_string(b));
    }
  }

  // Steps over one complete value of any type.
  void skip() {
    const std::uint8_t b = byte();
    if (b < 0x80 || b >= 0xe0 || b == 0xc0 || b == 0xc2 || b == 0xc3) return;
    if ((b & 0xf0) == 0x80) return skip_n(2ull * (b & 0x0f));
    if ((b & 0xf0) == 0x90) return skip_n(b & 0x0f);
    if ((b & 0xe0) == 0xa0) return advance(b & 0x1f);
    switch (b) {
      case 0xc4: case 0xd9: return advance(be(1));
      case 0xc5: case 0xda: return advance(be(2));
      case 0xc6: case 0xdb: return advance(be(4));
      case 0xc7: return advance(be(1) + 1);
      case 0xc8: return advance(be(2) + 1);
      case 0xc9: return advance(be(4) + 1);
      case 0xca: return advance(4);
      case 0xcb: return advance(8);
      case 0xcc: case 0xd0: return advance(1);
      case 0xcd: case 0xd1: return advance(2);
      case 0xce: case 0xd2: return advance(4);
      case 0xcf: case 0xd3: return advance(8);
      case 0xd4: return advance(2);
      case 0xd5: return advance(3);
      case 0xd6: return advance(5);
      case 0xd7: return advance(9);
      case 0xd8: return advance(17);
      case 0xdc: return skip_n(be(2));
      case 0xdd: return skip_n(be(4));
      case 0xde: return skip_n(2 * be(2));
      case 0xdf: return skip_n(2 * be(4));
      default: throw std::runtime_error("invalid MessagePack byte");
    }
  }

 private:
  void need(std::size_t n) const {
    if (static_cast<std::size_t>(end_ - p_) < n) throw std::runtime_error("message envelope is truncated");
  }
  std::uint8_t byte() {
    need(1);
    return *p_++;
  }
  std::uint64_t be(int n) {
    need(static_cast<std::size_t>(n));
    std::uint64_t v = 0;
    for (int i = 0; i < n; ++i) v = (v << 8) | *p_++;
    return v;
  }
  void advance(std::uint64_t n) {
    need(static_cast<std::size_t>(n));
    p_ += n;
  }
  nlohmann::json text(std::uint64_t n) {
    need(static_cast<std::size_t>(n));
    std::string s(reinterpret_cast<const char*>(p_), static_cast<std::size_t>(n));
    p_ += n;
    return s;
  }
  nlohmann::json binary(std::uint64_t n) {
    need(static_cast<std::size_t>(n));
    std::vector<std::uint8_t> bytes(p_, p_ + n);
    p_ += n;
    return nlohmann::json::binary(std::move(bytes));
  }
  nlohmann::json array(std::uint64_t n, int depth) {
    nlohmann::json a = nlohmann::json::array();
    for (std::uint64_t i = 0; i < n; ++i) a.push_back(value(depth + 1));
    return a;
  }
  nlohmann::json map(std::uint64_t n, int depth) {
    nlohmann::json o = nlohmann::json::object();
    for (std::uint64_t i = 0; i < n; ++i) {
      nlohmann::json key = value(depth + 1);
      std::string name = key.is_string() ? key.get<std::string>() : key.dump();
      o[std::move(name)] = value(depth + 1);
    }
    return o;
  }
  void skip_n(std::uint64_t values) {
    for (std::uint64_t i = 0; i < values; ++i) skip();
  }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
};

}  // namespace vita::detail::mp
