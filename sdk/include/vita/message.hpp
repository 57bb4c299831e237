// The one envelope every message travels in, and its codec.
//
// On the wire a message is one ZeroMQ multipart message: part 0 is a MessagePack map
//   {"v":1, "type":"audio", "seq":12, "t_steady":<ns>, "t_wall":<ns since epoch>,
//    "src":"mic/audio", "body":{...}, "blobs":1}
// and parts 1..n are the raw bytes of large payloads (audio samples, frame pixels), which the
// body refers to as {"blob": i}. A node in any language reads it with msgpack alone.
#pragma once

#include <nlohmann/json.hpp>

#include <cstddef>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace vita {

namespace detail {
struct BodyAccess;  // the SDK's own MessagePack writers and readers
}

// Read-only bytes with shared ownership. The owner can be a vector, a ZeroMQ frame or
// anything else, so payloads move between nodes without copies.
class Blob {
 public:
  Blob() = default;
  Blob(std::shared_ptr<const void> owner, const std::byte* data, std::size_t size)
      : owner_(std::move(owner)), data_(data), size_(size) {}

  static Blob copy_of(const void* data, std::size_t size);
  static Blob from_vector(std::vector<std::byte> bytes);
  template <typename T>
  static Blob from_values(std::vector<T> values) {
    auto owned = std::make_shared<const std::vector<T>>(std::move(values));
    const auto* bytes = reinterpret_cast<const std::byte*>(owned->data());
    const std::size_t size = owned->size() * sizeof(T);
    return Blob(std::move(owned), bytes, size);
  }

  const std::byte* data() const { return data_; }
  std::size_t size() const { return size_; }
  std::span<const std::byte> bytes() const { return {data_, size_}; }
  const std::shared_ptr<const void>& owner() const { return owner_; }

 private:
  std::shared_ptr<const void> owner_;
  const std::byte* data_ = nullptr;
  std::size_t size_ = 0;
};

struct Header {
  std::uint64_t seq = 0;       // per publishing port, from 1; gaps mean drops
  std::int64_t steady_ns = 0;  // steady clock at publication (same host: latency)
  std::int64_t wall_ns = 0;    // wall clock at publication (records, other hosts)
  std::string source;          // "node_id/port" that published it
};

// A message's body: the type's fields as one MessagePack map (see messages.hpp), kept as its
// MessagePack bytes. Decoding a message copies these bytes and builds nothing from them, and
// the typed views (messages.hpp) read and write them directly, so a small message crosses
// the bus without a JSON tree. Generic code works on a JSON tree all the same:
//
//   const nlohmann::json& j = m.body.json();   // built on first use, then kept
//   m.body.edit()["end"] = true;                // the tree, to change; bytes rewritten when sent
//   m.body = {{"text", "hi"}};                  // a new body from JSON
//   nlohmann::json copy = m.body;               // to_json() below
//
// The reference edit() returns is for changing the body there and then: after any other
// call on the body (json(), msgpack(), a copy, sending it), call edit() again to change it
// further. A Body is not safe to read from two threads at once (json() fills a cache);
// messages are handed to one node thread at a time, so this never arises in a pipeline.
class Body {
 public:
  Body() = default;            // an empty map
  Body(nlohmann::json value);  // implicit on purpose: m.body = some_json
  Body(nlohmann::json::initializer_list_t init) : Body(nlohmann::json(init)) {}  // m.body = {{"k", 1}}
  // The bytes of one MessagePack value that nlohmann::json can represent; throws
  // std::invalid_argument naming what is wrong otherwise.
  static Body from_msgpack(std::span<const std::uint8_t> bytes);

  Body(const Body& other);
  Body(Body&& other) noexcept;  // leaves `other` an empty map
  Body& operator=(const Body& other);
  Body& operator=(Body&& other) noexcept;
  ~Body();

  // The body as a JSON tree, read-only (built from the bytes on first use).
  const nlohmann::json& json() const;
  // The body as a JSON tree to change.
  nlohmann::json& edit();
  // The MessagePack bytes (written from the tree first if it was edited).
  std::span<const std::uint8_t> msgpack() const;

  // Shorthands for reading, through json().
  bool contains(std::string_view key) const { return json().contains(key); }
  const nlohmann::json& at(std::string_view key) const { return json().at(key); }
  std::string dump(int indent = -1) const { return json().dump(indent); }

  bool operator==(const Body& other) const { return json() == other.json(); }
  bool operator==(const nlohmann::json& other) const { return json() == other; }

 private:
  friend struct detail::BodyAccess;
  // MessagePack of the body; empty stands for an empty map (so a default Body allocates
  // nothing). Stale while `edited_`.
  mutable std::string bytes_;
  mutable std::unique_ptr<nlohmann::json> tree_;  // null until json() or edit() asks
  mutable bool edited_ = false;                   // the tree is what counts; bytes_ is stale
};

// For nlohmann::json's conversions: json j = m.body; json{{"body", m.body}}. (The other way
// needs nothing: Body b = j.)
void to_json(nlohmann::json& j, const Body& body);

struct Message {
  std::string type;  // see messages.hpp; "vita.eos" is reserved for end of stream
  Header header;
  Body body;
  std::vector<Blob> blobs;
};

inline constexpr int kEnvelopeVersion = 1;

// Encoded form: the MessagePack envelope plus the blobs, one ZeroMQ part each.
struct EncodedMessage {
  std::vector<std::uint8_t> envelope;
  std::vector<Blob> blobs;
};

EncodedMessage encode(const Message& message);
// Appends the MessagePack envelope of `message` to `out` (encode() without the blob list, for
// a sender that reuses one buffer).
void encode_envelope(const Message& message, std::vector<std::uint8_t>& out);
// Throws std::runtime_error naming what is wrong with a malformed envelope.
Message decode(std::span<const std::byte> envelope, std::vector<Blob> blobs);

// Clocks used in headers, in nanoseconds.
std::int64_t steady_now_ns();
std::int64_t wall_now_ns();

}  // namespace vita
