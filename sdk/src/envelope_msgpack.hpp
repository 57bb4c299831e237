// Direct MessagePack reading and writing, for the envelope and for the typed views' bodies.
// Nothing here builds a JSON tree unless asked (Reader::value): a tree cost several
// microseconds per message, a large share of a small message's bus hop. The bytes are
// ordinary MessagePack, in the forms nlohmann::json::to_msgpack chooses, so any reader
// decodes them and a body written here equals the one written from a JSON tree.
#pragma once

#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include <vita/message.hpp>

#include <nlohmann/json.hpp>

namespace vita::detail::mp {

// Appends to `out` (a std::vector<std::uint8_t> or a std::string). It writes into room it
// makes ahead and trims `out` to what was written when it goes out of scope: a byte costs a
// compare and a store, not a push_back call.
template <typename Bytes>
class BasicWriter {
 public:
  BasicWriter(Bytes& out, std::size_t expected) : out_(out), used_(out.size()) { out_.resize(used_ + expected); }
  ~BasicWriter() { out_.resize(used_); }
  BasicWriter(const BasicWriter&) = delete;
  BasicWriter& operator=(const BasicWriter&) = delete;

  void map_header(std::size_t n) { container_header(n, 0x80, 0xde); }
  void array_header(std::size_t n) { container_header(n, 0x90, 0xdc); }
  void nil() { byte(0xc0); }
  void boolean(bool b) { byte(b ? 0xc3 : 0xc2); }
  // Raw MessagePack bytes of complete values, written as they are.
  void raw(const void* data, std::size_t n) { put(data, n); }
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
    put(s.data(), n);
  }
  // The smallest form, as nlohmann::json::to_msgpack writes it.
  void uint(std::uint64_t v) {
    if (v < 128) {
      byte(static_cast<std::uint8_t>(v));
    } else if (v <= 0xff) {
      byte(0xcc);
      byte(static_cast<std::uint8_t>(v));
    } else if (v <= 0xffff) {
      byte(0xcd);
      be16(static_cast<std::uint16_t>(v));
    } else if (v <= 0xffffffffu) {
      byte(0xce);
      be32(static_cast<std::uint32_t>(v));
    } else {
      byte(0xcf);
      be64(v);
    }
  }
  // The smallest form, as nlohmann::json::to_msgpack writes a signed integer.
  void sint(std::int64_t v) {
    if (v >= 0) return uint(static_cast<std::uint64_t>(v));
    if (v >= -32) return byte(static_cast<std::uint8_t>(static_cast<std::int8_t>(v)));
    if (v >= INT8_MIN) {
      byte(0xd0);
      return byte(static_cast<std::uint8_t>(static_cast<std::int8_t>(v)));
    }
    if (v >= INT16_MIN) {
      byte(0xd1);
      return be16(static_cast<std::uint16_t>(static_cast<std::int16_t>(v)));
    }
    if (v >= INT32_MIN) {
      byte(0xd2);
      return be32(static_cast<std::uint32_t>(static_cast<std::int32_t>(v)));
    }
    byte(0xd3);
    be64(static_cast<std::uint64_t>(v));
  }
  // float32 when that keeps the value exactly, as nlohmann::json::to_msgpack does, else float64.
  void real(double d) {
    const auto f = static_cast<float>(d);
    if (d >= static_cast<double>(std::numeric_limits<float>::lowest()) &&
        d <= static_cast<double>(std::numeric_limits<float>::max()) && static_cast<double>(f) == d) {
      std::uint32_t bits;
      std::memcpy(&bits, &f, sizeof bits);
      byte(0xca);
      return be32(bits);
    }
    std::uint64_t bits;
    std::memcpy(&bits, &d, sizeof bits);
    byte(0xcb);
    be64(bits);
  }
  // One JSON value, in the same bytes as nlohmann::json::to_msgpack (the smallest integer
  // and float forms), several times faster for the small bodies messages carry.
  void value(const nlohmann::json& j) {
    using T = nlohmann::json::value_t;
    switch (j.type()) {
      case T::null: return nil();
      // get_ref: the stored value itself, without get<>'s conversions.
      case T::boolean: return boolean(j.get_ref<const nlohmann::json::boolean_t&>());
      case T::number_unsigned: return uint(j.get_ref<const nlohmann::json::number_unsigned_t&>());
      case T::number_integer: return sint(j.get_ref<const nlohmann::json::number_integer_t&>());
      case T::number_float: return real(j.get_ref<const nlohmann::json::number_float_t&>());
      case T::string: return str(j.get_ref<const std::string&>());
      case T::array: {
        const auto& a = j.get_ref<const nlohmann::json::array_t&>();
        array_header(a.size());
        for (const auto& v : a) value(v);
        return;
      }
      case T::object: {
        const auto& o = j.get_ref<const nlohmann::json::object_t&>();
        map_header(o.size());
        for (const auto& [k, v] : o) {
          str(k);
          value(v);
        }
        return;
      }
      case T::binary: {  // rare: nlohmann's own writer, for its choice among the ext forms
        const std::vector<std::uint8_t> bytes = nlohmann::json::to_msgpack(j);
        return put(bytes.data(), bytes.size());
      }
      case T::discarded: return;
    }
  }

 private:
  // fixarray/fixmap up to 15 entries, then the 16- and 32-bit forms (fix | 0x0c, ... + 1).
  void container_header(std::size_t n, std::uint8_t fix, std::uint8_t form16) {
    if (n < 16) {
      byte(static_cast<std::uint8_t>(fix | n));
    } else if (n <= 0xffff) {
      byte(form16);
      be16(static_cast<std::uint16_t>(n));
    } else {
      byte(static_cast<std::uint8_t>(form16 + 1));
      be32(static_cast<std::uint32_t>(n));
    }
  }
  [[gnu::always_inline]] std::uint8_t* room(std::size_t n) {
    if (used_ + n > out_.size()) [[unlikely]]
      grow(n);
    std::uint8_t* at = reinterpret_cast<std::uint8_t*>(out_.data()) + used_;
    used_ += n;
    return at;
  }
  [[gnu::noinline]] void grow(std::size_t n) { out_.resize(std::max(2 * out_.size(), used_ + n)); }
  void put(const void* data, std::size_t n) {
    if (n) std::memcpy(room(n), data, n);
  }
  void byte(std::uint8_t b) { *room(1) = b; }
  void be16(std::uint16_t v) { big_endian(v, 2); }
  void be32(std::uint32_t v) { big_endian(v, 4); }
  void be64(std::uint64_t v) { big_endian(v, 8); }
  void big_endian(std::uint64_t v, int bytes) {
    std::uint8_t* at = room(static_cast<std::size_t>(bytes));
    for (int i = bytes - 1; i >= 0; --i, v >>= 8) at[i] = static_cast<std::uint8_t>(v);
  }
  Bytes& out_;
  std::size_t used_;
};

using Writer = BasicWriter<std::vector<std::uint8_t>>;
using StringWriter = BasicWriter<std::string>;

// How deep a value may nest: deeper input is refused rather than allowed to exhaust the
// stack of a recursive reader.
inline constexpr int kMaxDepth = 256;

class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size) : p_(data), end_(data + size) {}

  std::size_t offset(const std::uint8_t* base) const { return static_cast<std::size_t>(p_ - base); }
  const std::uint8_t* position() const { return p_; }
  bool at_end() const { return p_ == end_; }

  std::uint32_t map_header() {
    const std::uint8_t b = byte();
    if ((b & 0xf0) == 0x80) return b & 0x0f;
    if (b == 0xde) return static_cast<std::uint32_t>(be(2));
    if (b == 0xdf) return static_cast<std::uint32_t>(be(4));
    throw std::runtime_error("message envelope is not a map");
  }
  bool is_map() const { return p_ < end_ && ((*p_ & 0xf0) == 0x80 || *p_ == 0xde || *p_ == 0xdf); }
  bool is_array() const { return p_ < end_ && ((*p_ & 0xf0) == 0x90 || *p_ == 0xdc || *p_ == 0xdd); }
  std::uint32_t array_header() {
    const std::uint8_t b = byte();
    if ((b & 0xf0) == 0x90) return b & 0x0f;
    if (b == 0xdc) return static_cast<std::uint32_t>(be(2));
    if (b == 0xdd) return static_cast<std::uint32_t>(be(4));
    throw std::runtime_error("expected an array");
  }
  // Consumes a nil if one is next.
  bool nil() {
    if (p_ < end_ && *p_ == 0xc0) {
      ++p_;
      return true;
    }
    return false;
  }
  bool boolean() {
    const std::uint8_t b = byte();
    if (b == 0xc2 || b == 0xc3) return b == 0xc3;
    throw std::runtime_error("expected a boolean");
  }
  bool is_float() const { return p_ < end_ && (*p_ == 0xca || *p_ == 0xcb); }
  // Any MessagePack integer or float, as a double (nlohmann's get<double> converts likewise).
  double number() {
    if (!is_float()) {
      const bool unsigned64 = p_ < end_ && *p_ == 0xcf;
      if (unsigned64) {
        ++p_;
        return static_cast<double>(be(8));
      }
      return static_cast<double>(integer());
    }
    const std::uint8_t b = byte();
    if (b == 0xca) {
      const auto bits = static_cast<std::uint32_t>(be(4));
      float f;
      std::memcpy(&f, &bits, sizeof f);
      return static_cast<double>(f);
    }
    const std::uint64_t bits = be(8);
    double d;
    std::memcpy(&d, &bits, sizeof d);
    return d;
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
    if (depth > kMaxDepth) throw std::runtime_error("nesting too deep");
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

  // Steps over one complete value of any type. With `readable`, only over one that value()
  // reads (no ext types), as a check that costs no allocation.
  void skip(bool readable = false, int depth = 0) {
    if (depth > kMaxDepth) throw std::runtime_error("nesting too deep");
    const std::uint8_t b = byte();
    if (b < 0x80 || b >= 0xe0 || b == 0xc0 || b == 0xc2 || b == 0xc3) return;
    if ((b & 0xf0) == 0x80) return skip_n(2ull * (b & 0x0f), readable, depth);
    if ((b & 0xf0) == 0x90) return skip_n(b & 0x0f, readable, depth);
    if ((b & 0xe0) == 0xa0) return advance(b & 0x1f);
    if (readable && ((b >= 0xc7 && b <= 0xc9) || (b >= 0xd4 && b <= 0xd8)))
      throw std::runtime_error("unsupported MessagePack type byte " + std::to_string(b));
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
      case 0xdc: return skip_n(be(2), readable, depth);
      case 0xdd: return skip_n(be(4), readable, depth);
      case 0xde: return skip_n(2 * be(2), readable, depth);
      case 0xdf: return skip_n(2 * be(4), readable, depth);
      default: throw std::runtime_error("invalid MessagePack byte " + std::to_string(b));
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
    auto& entries = o.get_ref<nlohmann::json::object_t&>();
    for (std::uint64_t i = 0; i < n; ++i) {
      std::string name;
      if (is_str()) {
        name = std::string(str());
      } else {
        const nlohmann::json key = value(depth + 1);
        name = key.is_string() ? key.get<std::string>() : key.dump();
      }
      // Writers from a std::map (nlohmann's included) give keys in order, and an insertion
      // at the end with that hint takes constant time. Out of order or repeated (the last
      // value wins), the ordinary way.
      if (entries.empty() || entries.rbegin()->first < name)
        entries.emplace_hint(entries.end(), std::move(name), value(depth + 1));
      else
        entries[std::move(name)] = value(depth + 1);
    }
    return o;
  }
  void skip_n(std::uint64_t values, bool readable, int depth) {
    for (std::uint64_t i = 0; i < values; ++i) skip(readable, depth + 1);
  }
  const std::uint8_t* p_;
  const std::uint8_t* end_;
};

}  // namespace vita::detail::mp

namespace vita::detail {

// The SDK's own way into a Body: the envelope codec and the typed views write and read its
// MessagePack bytes directly.
struct BodyAccess {
  // Bytes that the SDK wrote itself or has checked (one complete, readable value).
  static Body adopt(std::string bytes) {
    Body body;
    body.bytes_ = std::move(bytes);
    return body;
  }
  // Writes the body as one value: its bytes as they are, or, after an edit, straight from
  // the tree (sending does not need the bytes kept).
  template <typename Bytes>
  static void write(mp::BasicWriter<Bytes>& w, const Body& body) {
    if (body.edited_ && body.tree_) return w.value(*body.tree_);
    if (body.bytes_.empty()) return w.map_header(0);
    w.raw(body.bytes_.data(), body.bytes_.size());
  }
  static std::size_t size_hint(const Body& body) { return body.edited_ ? 64 : body.bytes_.size(); }
};

}  // namespace vita::detail
