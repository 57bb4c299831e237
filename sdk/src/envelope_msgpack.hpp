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

// The MessagePack forms, each written at a raw position that has room for its largest size:
// the writers below check for room once per value (or once per envelope header), not once
// per byte. Each returns the position after what it wrote.
namespace form {

inline constexpr std::size_t kMaxScalar = 9;     // a type byte and 8 bytes of integer or float
inline constexpr std::size_t kMaxStrHeader = 5;  // also the largest array and map header

[[gnu::always_inline]] inline std::uint8_t* big_endian(std::uint8_t* at, std::uint64_t v, int bytes) {
  for (int i = bytes - 1; i >= 0; --i, v >>= 8) at[i] = static_cast<std::uint8_t>(v);
  return at + bytes;
}

[[gnu::always_inline]] inline std::uint8_t* bytes(std::uint8_t* at, const void* data, std::size_t n) {
  if (n) std::memcpy(at, data, n);
  return at + n;
}

// The smallest form, as nlohmann::json::to_msgpack writes it.
inline std::uint8_t* uint(std::uint8_t* p, std::uint64_t v) {
  if (v < 128) {
    *p = static_cast<std::uint8_t>(v);
    return p + 1;
  }
  if (v <= 0xff) {
    p[0] = 0xcc;
    p[1] = static_cast<std::uint8_t>(v);
    return p + 2;
  }
  if (v <= 0xffff) {
    *p = 0xcd;
    return big_endian(p + 1, v, 2);
  }
  if (v <= 0xffffffffu) {
    *p = 0xce;
    return big_endian(p + 1, v, 4);
  }
  *p = 0xcf;
  return big_endian(p + 1, v, 8);
}

// The smallest form, as nlohmann::json::to_msgpack writes a signed integer.
inline std::uint8_t* sint(std::uint8_t* p, std::int64_t v) {
  if (v >= 0) return uint(p, static_cast<std::uint64_t>(v));
  if (v >= -32) {
    *p = static_cast<std::uint8_t>(static_cast<std::int8_t>(v));
    return p + 1;
  }
  if (v >= INT8_MIN) {
    p[0] = 0xd0;
    p[1] = static_cast<std::uint8_t>(static_cast<std::int8_t>(v));
    return p + 2;
  }
  if (v >= INT16_MIN) {
    *p = 0xd1;
    return big_endian(p + 1, static_cast<std::uint16_t>(static_cast<std::int16_t>(v)), 2);
  }
  if (v >= INT32_MIN) {
    *p = 0xd2;
    return big_endian(p + 1, static_cast<std::uint32_t>(static_cast<std::int32_t>(v)), 4);
  }
  *p = 0xd3;
  return big_endian(p + 1, static_cast<std::uint64_t>(v), 8);
}

inline std::uint8_t* str_header(std::uint8_t* p, std::size_t n) {
  if (n < 32) {
    *p = static_cast<std::uint8_t>(0xa0 | n);
    return p + 1;
  }
  if (n < 256) {
    p[0] = 0xd9;
    p[1] = static_cast<std::uint8_t>(n);
    return p + 2;
  }
  if (n < 65536) {
    *p = 0xda;
    return big_endian(p + 1, n, 2);
  }
  *p = 0xdb;
  return big_endian(p + 1, n, 4);
}

// Needs room for kMaxStrHeader + s.size() bytes.
inline std::uint8_t* str(std::uint8_t* p, std::string_view s) {
  return bytes(str_header(p, s.size()), s.data(), s.size());
}

// fixarray/fixmap up to 15 entries, then the 16- and 32-bit forms (fix | 0x0c, ... + 1).
inline std::uint8_t* container_header(std::uint8_t* p, std::size_t n, std::uint8_t fix, std::uint8_t form16) {
  if (n < 16) {
    *p = static_cast<std::uint8_t>(fix | n);
    return p + 1;
  }
  if (n <= 0xffff) {
    *p = form16;
    return big_endian(p + 1, n, 2);
  }
  *p = static_cast<std::uint8_t>(form16 + 1);
  return big_endian(p + 1, n, 4);
}

}  // namespace form

// Appends to `out` (a std::vector<std::uint8_t> or a std::string). It writes into room it
// makes ahead and trims `out` to what was written when it goes out of scope: a value costs
// one check for room and its stores, not a push_back call per byte.
template <typename Bytes>
class BasicWriter {
 public:
  BasicWriter(Bytes& out, std::size_t expected) : out_(out), used_(out.size()) { out_.resize(used_ + expected); }
  ~BasicWriter() { out_.resize(used_); }
  BasicWriter(const BasicWriter&) = delete;
  BasicWriter& operator=(const BasicWriter&) = delete;

  void map_header(std::size_t n) { commit(form::container_header(room(form::kMaxStrHeader), n, 0x80, 0xde)); }
  void array_header(std::size_t n) { commit(form::container_header(room(form::kMaxStrHeader), n, 0x90, 0xdc)); }
  void nil() { byte(0xc0); }
  void boolean(bool b) { byte(b ? 0xc3 : 0xc2); }
  // Raw MessagePack bytes of complete values, written as they are.
  void raw(const void* data, std::size_t n) { commit(form::bytes(room(n), data, n)); }
  void str(std::string_view s) { commit(form::str(room(form::kMaxStrHeader + s.size()), s)); }
  void uint(std::uint64_t v) { commit(form::uint(room(form::kMaxScalar), v)); }
  void sint(std::int64_t v) { commit(form::sint(room(form::kMaxScalar), v)); }
  // Several values at once: `write` gets a position with room for `at_most` bytes and
  // returns the position after what it wrote (the form:: functions chain so).
  template <typename Write>
  void direct(std::size_t at_most, Write&& write) {
    commit(write(room(at_most)));
  }
  // float32 when that keeps the value exactly, as nlohmann::json::to_msgpack does, else float64.
  void real(double d) {
    std::uint8_t* p = room(form::kMaxScalar);
    const auto f = static_cast<float>(d);
    if (d >= static_cast<double>(std::numeric_limits<float>::lowest()) &&
        d <= static_cast<double>(std::numeric_limits<float>::max()) && static_cast<double>(f) == d) {
      std::uint32_t bits;
      std::memcpy(&bits, &f, sizeof bits);
      *p = 0xca;
      return commit(form::big_endian(p + 1, bits, 4));
    }
    std::uint64_t bits;
    std::memcpy(&bits, &d, sizeof bits);
    *p = 0xcb;
    commit(form::big_endian(p + 1, bits, 8));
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
        return raw(bytes.data(), bytes.size());
      }
      case T::discarded: return;
    }
  }

 private:
  // A position with room for `n` more bytes; commit() then says how far was written.
  [[gnu::always_inline]] std::uint8_t* room(std::size_t n) {
    if (used_ + n > out_.size()) [[unlikely]]
      grow(n);
    return reinterpret_cast<std::uint8_t*>(out_.data()) + used_;
  }
  [[gnu::always_inline]] void commit(std::uint8_t* end) {
    used_ = static_cast<std::size_t>(end - reinterpret_cast<std::uint8_t*>(out_.data()));
  }
  [[gnu::noinline]] void grow(std::size_t n) { out_.resize(std::max(2 * out_.size(), used_ + n)); }
  void byte(std::uint8_t b) {
    std::uint8_t* p = room(1);
    *p = b;
    commit(p + 1);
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

  // The count a container header declares, checked against the bytes left (every entry
  // takes one at least), so that a caller may size a buffer by it: a header claiming 4 G
  // entries in a short message is refused here, before anything is allocated for them.
  std::uint32_t map_header() {
    const std::uint8_t b = byte();
    std::uint32_t n;
    if ((b & 0xf0) == 0x80) n = b & 0x0f;
    else if (b == 0xde) n = static_cast<std::uint32_t>(be(2));
    else if (b == 0xdf) n = static_cast<std::uint32_t>(be(4));
    else throw std::runtime_error("message envelope is not a map");
    need(2 * static_cast<std::size_t>(n));  // a key and a value each
    return n;
  }
  bool is_map() const { return p_ < end_ && ((*p_ & 0xf0) == 0x80 || *p_ == 0xde || *p_ == 0xdf); }
  bool is_array() const { return p_ < end_ && ((*p_ & 0xf0) == 0x90 || *p_ == 0xdc || *p_ == 0xdd); }
  std::uint32_t array_header() {
    const std::uint8_t b = byte();
    std::uint32_t n;
    if ((b & 0xf0) == 0x90) n = b & 0x0f;
    else if (b == 0xdc) n = static_cast<std::uint32_t>(be(2));
    else if (b == 0xdd) n = static_cast<std::uint32_t>(be(4));
    else throw std::runtime_error("expected an array");
    need(n);
    return n;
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
  // Consumes `n` bytes if they are next, exactly as given (a key the reader expects there).
  bool take(const std::uint8_t* expected, std::size_t n) {
    if (static_cast<std::size_t>(end_ - p_) < n || std::memcmp(p_, expected, n) != 0) return false;
    p_ += n;
    return true;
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
  // reads (no ext types), as a check that costs no allocation. Iterative: a container
  // pushes what is left of its parent and the loop goes on with its elements, so a body
  // costs a few instructions per value, not a call. A value nested deeper than kMaxDepth
  // (counting from `depth`) is refused, as value() refuses it.
  void skip(bool readable = false, int depth = 0) {
    std::uint64_t left = 1;                // values still to step over at this level
    std::uint64_t parents[kMaxDepth + 1];  // what was left at each enclosing level
    int open = 0;                          // how many of them there are
    while (true) {
      if (left == 0) {
        if (open == 0) return;
        left = parents[--open];
        --depth;
        continue;
      }
      --left;
      if (depth > kMaxDepth) throw std::runtime_error("nesting too deep");
      const std::uint8_t b = byte();
      if (b < 0x80 || b >= 0xe0 || b == 0xc0 || b == 0xc2 || b == 0xc3) continue;
      std::uint64_t elements = 0;  // of a container that starts here
      if ((b & 0xf0) == 0x80) {
        elements = 2ull * (b & 0x0f);
      } else if ((b & 0xf0) == 0x90) {
        elements = b & 0x0f;
      } else if ((b & 0xe0) == 0xa0) {
        advance(b & 0x1f);
        continue;
      } else {
        if (readable && ((b >= 0xc7 && b <= 0xc9) || (b >= 0xd4 && b <= 0xd8)))
          throw std::runtime_error("unsupported MessagePack type byte " + std::to_string(b));
        switch (b) {
          case 0xc4:
          case 0xd9: advance(be(1)); continue;
          case 0xc5:
          case 0xda: advance(be(2)); continue;
          case 0xc6:
          case 0xdb: advance(be(4)); continue;
          case 0xc7: advance(be(1) + 1); continue;
          case 0xc8: advance(be(2) + 1); continue;
          case 0xc9: advance(be(4) + 1); continue;
          case 0xca: advance(4); continue;
          case 0xcb: advance(8); continue;
          case 0xcc:
          case 0xd0: advance(1); continue;
          case 0xcd:
          case 0xd1: advance(2); continue;
          case 0xce:
          case 0xd2: advance(4); continue;
          case 0xcf:
          case 0xd3: advance(8); continue;
          case 0xd4: advance(2); continue;
          case 0xd5: advance(3); continue;
          case 0xd6: advance(5); continue;
          case 0xd7: advance(9); continue;
          case 0xd8: advance(17); continue;
          case 0xdc: elements = be(2); break;
          case 0xdd: elements = be(4); break;
          case 0xde: elements = 2 * be(2); break;
          case 0xdf: elements = 2 * be(4); break;
          default: throw std::runtime_error("invalid MessagePack byte " + std::to_string(b));
        }
      }
      if (elements == 0) continue;
      parents[open++] = left;  // open <= depth - (the caller's depth) + 1 <= kMaxDepth + 1
      left = elements;
      ++depth;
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
        // Shown as JSON text; bytes that are not UTF-8 (a string inside the key) are
        // replaced, as dump() would otherwise throw its own error for them.
        const nlohmann::json key = value(depth + 1);
        name = key.is_string() ? key.get<std::string>()
                               : key.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
      }
      // Writers from a std::map (nlohmann's included) give keys in order, and an insertion
      // at the end with that hint takes constant time. Out of order or repeated (the last
      // value wins), the ordinary way.
      if (entries.empty() || entries.rbegin()->first < name)
        entries.emplace_hint(entries.end(), std::move(name), value(depth + 1));
      else entries[std::move(name)] = value(depth + 1);
    }
    return o;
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
