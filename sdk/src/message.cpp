#include <vita/message.hpp>

#include <chrono>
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
  nlohmann::json envelope = {
      {"v", kEnvelopeVersion},
      {"type", m.type},
      {"seq", m.header.seq},
      {"t_steady", m.header.steady_ns},
      {"t_wall", m.header.wall_ns},
      {"src", m.header.source},
      {"body", m.body},
      {"blobs", m.blobs.size()},
  };
  return {nlohmann::json::to_msgpack(envelope), m.blobs};
}

Message decode(std::span<const std::byte> bytes, std::vector<Blob> blobs) {
  nlohmann::json e;
  try {
    const auto* first = reinterpret_cast<const std::uint8_t*>(bytes.data());
    e = nlohmann::json::from_msgpack(first, first + bytes.size());
  } catch (const nlohmann::json::exception& ex) {
    throw std::runtime_error(std::string("message envelope is not MessagePack: ") + ex.what());
  }
  if (!e.is_object()) throw std::runtime_error("message envelope is not a map");
  auto need = [&](const char* key) -> const nlohmann::json& {
    auto it = e.find(key);
    if (it == e.end()) throw std::runtime_error(std::string("message envelope lacks '") + key + "'");
    return *it;
  };
  const auto& version = need("v");
  if (!version.is_number_integer() || version.get<int>() != kEnvelopeVersion)
    throw std::runtime_error("message envelope version " + version.dump() + " is not " +
                             std::to_string(kEnvelopeVersion));
  Message m;
  try {
    m.type = need("type").get<std::string>();
    m.header.seq = need("seq").get<std::uint64_t>();
    m.header.steady_ns = need("t_steady").get<std::int64_t>();
    m.header.wall_ns = need("t_wall").get<std::int64_t>();
    m.header.source = need("src").get<std::string>();
    m.body = need("body");
    const auto count = need("blobs").get<std::size_t>();
    if (count != blobs.size())
      throw std::runtime_error("message envelope announces " + std::to_string(count) + " blobs, " +
                               std::to_string(blobs.size()) + " arrived");
  } catch (const nlohmann::json::exception& ex) {
    throw std::runtime_error(std::string("message envelope field has the wrong type: ") + ex.what());
  }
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
