#include <vita/message.hpp>

#include "envelope_msgpack.hpp"

#include <chrono>
#include <iterator>
#include <optional>
#include <cstring>
#include <stdexcept>

namespace vita {

Blob Blob::copy_of(const void* data, std::size_t size) {
  std::vector<std::byte> bytes(size);
  if (size) std::memcpy(bytes.data(), data, size);
  return from_vector(std::move(bytes));
}

Blob Blob::from_vector(std::vector<std::byte> bytes) { return from_values(std::move(bytes)); }

EncodedMessage encode(const Message& m) {
  EncodedMessage out;
  out.envelope.reserve(96 + m.type.size() + m.header.source.size());
  detail::mp::Writer w(out.envelope);
  w.map_header(8);
  w.str("v");
  w.uint(kEnvelopeVersion);
  w.str("type");
  w.str(m.type);
  w.str("seq");
  w.uint(m.header.seq);
  w.str("t_steady");
  w.sint(m.header.steady_ns);
  w.str("t_wall");
  w.sint(m.header.wall_ns);
  w.str("src");
  w.str(m.header.source);
  w.str("blobs");
  w.uint(m.blobs.size());
  w.str("body");
  w.raw(nlohmann::json::to_msgpack(m.body));
  out.blobs = m.blobs;
  return out;
}

namespace {

// One field's raw bytes, read with its expected type; a mismatch names the field and shows
// the value as JSON.
struct FieldBytes {
  std::string_view key;
  const std::uint8_t* begin;
  const std::uint8_t* end;

  std::string shown() const {
    try {
      return nlohmann::json::from_msgpack(begin, end).dump();
    } catch (const std::exception&) {
      return "(unreadable)";
    }
  }
  [[noreturn]] void wrong_type(const char* expected) const {
    throw std::runtime_error("message envelope field '" + std::string(key) + "' has the wrong type: expected " +
                             expected + ", got " + shown());
  }
  std::int64_t integer() const {
    detail::mp::Reader r(begin, static_cast<std::size_t>(end - begin));
    try {
      return r.integer();
    } catch (const std::runtime_error&) {
      wrong_type("an integer");
    }
  }
  std::string text() const {
    detail::mp::Reader r(begin, static_cast<std::size_t>(end - begin));
    if (!r.is_str()) wrong_type("a string");
    return std::string(r.str());
  }
};

}  // namespace

Message decode(std::span<const std::byte> bytes, std::vector<Blob> blobs) {
  const auto* base = reinterpret_cast<const std::uint8_t*>(bytes.data());
  // The envelope's fields by position in kKeys; unknown keys (a newer writer's) are skipped.
  static constexpr std::string_view kKeys[] = {"v", "type", "seq", "t_steady", "t_wall", "src", "body", "blobs"};
  std::optional<FieldBytes> fields[std::size(kKeys)];
  try {
    detail::mp::Reader r(base, bytes.size());
    const std::uint32_t n = r.map_header();
    for (std::uint32_t i = 0; i < n; ++i) {
      if (!r.is_str()) throw std::runtime_error("a key is not a string");
      const std::string_view key = r.str();
      const std::uint8_t* start = r.position();
      r.skip();
      for (std::size_t k = 0; k < std::size(kKeys); ++k)
        if (kKeys[k] == key) fields[k] = FieldBytes{kKeys[k], start, r.position()};
    }
    if (!r.at_end()) throw std::runtime_error("trailing bytes after the envelope");
  } catch (const std::runtime_error& ex) {
    throw std::runtime_error(std::string("message envelope is not MessagePack: ") + ex.what());
  }
  auto need = [&](std::string_view key) -> const FieldBytes& {
    for (std::size_t k = 0; k < std::size(kKeys); ++k)
      if (kKeys[k] == key && fields[k]) return *fields[k];
    throw std::runtime_error("message envelope lacks '" + std::string(key) + "'");
  };
  for (std::string_view key : kKeys) need(key);

  const FieldBytes& version = need("v");
  bool version_ok = false;
  try {
    version_ok = version.integer() == kEnvelopeVersion;
  } catch (const std::runtime_error&) {
  }
  if (!version_ok)
    throw std::runtime_error("message envelope version " + version.shown() + " is not " +
                             std::to_string(kEnvelopeVersion));
  Message m;
  m.type = need("type").text();
  const std::int64_t seq = need("seq").integer();
  if (seq < 0) need("seq").wrong_type("a non-negative integer");
  m.header.seq = static_cast<std::uint64_t>(seq);
  m.header.steady_ns = need("t_steady").integer();
  m.header.wall_ns = need("t_wall").integer();
  m.header.source = need("src").text();
  const FieldBytes& body = need("body");
  try {
    detail::mp::Reader r(body.begin, static_cast<std::size_t>(body.end - body.begin));
    m.body = r.value();
  } catch (const std::runtime_error& ex) {
    throw std::runtime_error(std::string("message envelope body is not MessagePack: ") + ex.what());
  }
  const std::int64_t count = need("blobs").integer();
  if (count < 0 || static_cast<std::size_t>(count) != blobs.size())
    throw std::runtime_error("message envelope announces " + std::to_string(count) + " blobs, " +
                             std::to_string(blobs.size()) + " arrived");
  m.blobs = std::move(blobs);
  return m;
}

std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t wall_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace vita
