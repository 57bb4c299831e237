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
#include <vector>

namespace vita {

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
  std::uint64_t seq = 0;        // per publishing port, from 1; gaps mean drops
  std::int64_t steady_ns = 0;   // steady clock at publication (same host: latency)
  std::int64_t wall_ns = 0;     // wall clock at publication (records, other hosts)
  std::string source;           // "node_id/port" that published it
};

struct Message {
  std::string type;  // see messages.hpp; "vita.eos" is reserved for end of stream
  Header header;
  nlohmann::json body = nlohmann::json::object();
  std::vector<Blob> blobs;
};

inline constexpr int kEnvelopeVersion = 1;

// Encoded form: the MessagePack envelope plus the blobs, one ZeroMQ part each.
struct EncodedMessage {
  std::vector<std::uint8_t> envelope;
  std::vector<Blob> blobs;
};

EncodedMessage encode(const Message& message);
// Throws std::runtime_error naming what is wrong with a malformed envelope.
Message decode(std::span<const std::byte> envelope, std::vector<Blob> blobs);

// Clocks used in headers, in nanoseconds.
std::int64_t steady_now_ns();
std::int64_t wall_now_ns();

}  // namespace vita
