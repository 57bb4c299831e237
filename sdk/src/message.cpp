#include <vita/message.hpp>

#include "envelope_msgpack.hpp"

#include <chrono>
#include <cstring>
#include <iterator>
#include <optional>
#include <stdexcept>

namespace vita {

Blob Blob::copy_of(const void* data, std::size_t size) {
  std::vector<std::byte> bytes(size);
  if (size) std::memcpy(bytes.data(), data, size);
  return from_vector(std::move(bytes));
}

Blob Blob::from_vector(std::vector<std::byte> bytes) { return from_values(std::move(bytes)); }

// ---- Body ---------------------------------------------------------------------------

namespace {
// What an empty bytes_ stands for.
constexpr std::uint8_t kEmptyMap[] = {0x80};

nlohmann::json read_tree(const std::string& bytes) {
  if (bytes.empty()) return nlohmann::json::object();
  detail::mp::Reader r(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
  return r.value();
}
}  // namespace

Body::Body(nlohmann::json value) : tree_(std::make_unique<nlohmann::json>(std::move(value))), edited_(true) {}

Body Body::from_msgpack(std::span<const std::uint8_t> bytes) {
  try {
    detail::mp::Reader r(bytes.data(), bytes.size());
    r.skip(/*readable=*/true);
    if (!r.at_end()) throw std::runtime_error("bytes after the first value");
  } catch (const std::runtime_error& e) {
    throw std::invalid_argument(std::string("message body is not one MessagePack value: ") + e.what());
  }
  return detail::BodyAccess::adopt(std::string(reinterpret_cast<const char*>(bytes.data()), bytes.size()));
}

Body::Body(const Body& other) : edited_(other.edited_ && other.tree_) {
  // The tree is copied only when it is what counts; otherwise the bytes say it all.
  if (edited_) tree_ = std::make_unique<nlohmann::json>(*other.tree_);
  else bytes_ = other.bytes_;
}

Body& Body::operator=(const Body& other) {
  if (this != &other) *this = Body(other);
  return *this;
}

Body::Body(Body&& other) noexcept
    : bytes_(std::move(other.bytes_)), tree_(std::move(other.tree_)), edited_(other.edited_) {
  other.bytes_.clear();
  other.edited_ = false;
}

Body& Body::operator=(Body&& other) noexcept {
  if (this != &other) {
    bytes_ = std::move(other.bytes_);
    tree_ = std::move(other.tree_);
    edited_ = other.edited_;
    other.bytes_.clear();
    other.edited_ = false;
  }
  return *this;
}

Body::~Body() = default;

const nlohmann::json& Body::json() const {
  if (!tree_) tree_ = std::make_unique<nlohmann::json>(read_tree(bytes_));
  return *tree_;
}

nlohmann::json& Body::edit() {
  json();
  edited_ = true;
  return *tree_;
}

std::span<const std::uint8_t> Body::msgpack() const {
  if (edited_ && tree_) {
    bytes_.clear();
    {
      detail::mp::StringWriter w(bytes_, 64);
      w.value(*tree_);
    }
    edited_ = false;  // the tree stays, as the cache of these bytes
  }
  if (bytes_.empty()) return kEmptyMap;
  return {reinterpret_cast<const std::uint8_t*>(bytes_.data()), bytes_.size()};
}

void to_json(nlohmann::json& j, const Body& body) { j = body.json(); }

// ---- Envelope ---------------------------------------------------------------------------

namespace {

// The envelope's keys as encode_envelope writes them (fixstr: 0xa0 | length, then the
// letters). The map header, "v" and its value come first: the version is part of the layout.
static_assert(kEnvelopeVersion >= 0 && kEnvelopeVersion < 128, "the version is a positive fixint");
constexpr std::uint8_t kHeadKeys[] = {0x88, 0xa1, 'v', kEnvelopeVersion, 0xa4, 't', 'y', 'p', 'e'};
constexpr std::uint8_t kSeqKey[] = {0xa3, 's', 'e', 'q'};
constexpr std::uint8_t kSteadyKey[] = {0xa8, 't', '_', 's', 't', 'e', 'a', 'd', 'y'};
constexpr std::uint8_t kWallKey[] = {0xa6, 't', '_', 'w', 'a', 'l', 'l'};
constexpr std::uint8_t kSourceKey[] = {0xa3, 's', 'r', 'c'};
constexpr std::uint8_t kBlobsKey[] = {0xa5, 'b', 'l', 'o', 'b', 's'};
constexpr std::uint8_t kBodyKey[] = {0xa4, 'b', 'o', 'd', 'y'};

}  // namespace

void encode_envelope(const Message& m, std::vector<std::uint8_t>& out) {
  namespace form = detail::mp::form;
  // Everything before the body in one go: one check for room, the keys as constant bytes.
  const std::size_t header_bytes = sizeof kHeadKeys + form::kMaxStrHeader + m.type.size() + sizeof kSeqKey +
                                   sizeof kSteadyKey + sizeof kWallKey + sizeof kSourceKey + form::kMaxStrHeader +
                                   m.header.source.size() + sizeof kBlobsKey + 4 * form::kMaxScalar + sizeof kBodyKey;
  detail::mp::Writer w(out, header_bytes + detail::BodyAccess::size_hint(m.body));
  w.direct(header_bytes, [&](std::uint8_t* p) {
    p = form::bytes(p, kHeadKeys, sizeof kHeadKeys);
    p = form::str(p, m.type);
    p = form::bytes(p, kSeqKey, sizeof kSeqKey);
    p = form::uint(p, m.header.seq);
    p = form::bytes(p, kSteadyKey, sizeof kSteadyKey);
    p = form::sint(p, m.header.steady_ns);
    p = form::bytes(p, kWallKey, sizeof kWallKey);
    p = form::sint(p, m.header.wall_ns);
    p = form::bytes(p, kSourceKey, sizeof kSourceKey);
    p = form::str(p, m.header.source);
    p = form::bytes(p, kBlobsKey, sizeof kBlobsKey);
    p = form::uint(p, m.blobs.size());
    return form::bytes(p, kBodyKey, sizeof kBodyKey);
  });
  detail::BodyAccess::write(w, m.body);
}

EncodedMessage encode(const Message& m) {
  EncodedMessage out;
  encode_envelope(m, out.envelope);
  out.blobs = m.blobs;
  return out;
}

namespace {

// Where one field's value lies, for an error that names the field and shows the value.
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
};

}  // namespace

namespace {

// The layout encode_envelope writes, read by position: the keys in its order, each value of
// its field's type, the body a readable value that ends the envelope, and as many blobs as
// it says. Anything else (another writer's key order, an unknown key, a field that is wrong)
// returns false, and decode's general reader below takes over and names what is wrong.
struct OwnLayout {
  std::string_view type, source;
  std::int64_t seq = 0, steady = 0, wall = 0;
  const std::uint8_t* body = nullptr;
};

bool read_own_layout(const std::uint8_t* base, std::size_t size, std::size_t blobs, OwnLayout& out) {
  try {
    detail::mp::Reader r(base, size);
    if (!r.take(kHeadKeys, sizeof kHeadKeys) || !r.is_str()) return false;
    out.type = r.str();
    if (!r.take(kSeqKey, sizeof kSeqKey)) return false;
    out.seq = r.integer();
    if (out.seq < 0 || !r.take(kSteadyKey, sizeof kSteadyKey)) return false;
    out.steady = r.integer();
    if (!r.take(kWallKey, sizeof kWallKey)) return false;
    out.wall = r.integer();
    if (!r.take(kSourceKey, sizeof kSourceKey) || !r.is_str()) return false;
    out.source = r.str();
    if (!r.take(kBlobsKey, sizeof kBlobsKey)) return false;
    const std::int64_t count = r.integer();
    if (count < 0 || static_cast<std::size_t>(count) != blobs || !r.take(kBodyKey, sizeof kBodyKey)) return false;
    out.body = r.position();
    r.skip(/*readable=*/true);  // checked as a JSON tree would read it, and kept as bytes
    return r.at_end();
  } catch (const std::runtime_error&) {
    return false;  // malformed: the general reader says how
  }
}

}  // namespace

Message decode(std::span<const std::byte> bytes, std::vector<Blob> blobs) {
  const auto* base = reinterpret_cast<const std::uint8_t*>(bytes.data());
  if (OwnLayout own; read_own_layout(base, bytes.size(), blobs.size(), own)) {
    const auto* body = reinterpret_cast<const char*>(own.body);
    return Message{std::string(own.type),
                   Header{static_cast<std::uint64_t>(own.seq), own.steady, own.wall, std::string(own.source)},
                   detail::BodyAccess::adopt(std::string(body, reinterpret_cast<const char*>(base) + bytes.size())),
                   std::move(blobs)};
  }
  // The envelope's fields by position in kKeys; unknown keys (a newer writer's) are skipped.
  static constexpr std::string_view kKeys[] = {"v", "type", "seq", "t_steady", "t_wall", "src", "body", "blobs"};
  enum Field : std::size_t { kVersion, kType, kSeq, kSteady, kWall, kSource, kBody, kBlobs, kUnknown };
  constexpr std::size_t kFields = std::size(kKeys);
  // One pass: each value is read where it stands, with the type its field expects. A value
  // of another type is only noted here and reported below, after a missing field.
  std::optional<FieldBytes> fields[kFields];
  std::int64_t integers[kFields] = {};
  bool is_integer[kFields] = {};
  std::string_view texts[kFields];
  bool is_text[kFields] = {};
  Body body;
  std::optional<std::string> body_error;
  try {
    detail::mp::Reader r(base, bytes.size());
    const std::uint32_t n = r.map_header();
    for (std::uint32_t i = 0; i < n; ++i) {
      if (!r.is_str()) throw std::runtime_error("a key is not a string");
      const std::string_view key = r.str();
      std::size_t k = 0;
      while (k < kFields && kKeys[k] != key) ++k;
      const std::uint8_t* start = r.position();
      detail::mp::Reader value = r;
      switch (k) {
        case kType:
        case kSource:
          if (value.is_str()) {
            texts[k] = value.str();
            is_text[k] = true;
            r = value;
          } else {
            r.skip();
          }
          break;
        case kBody:
          // Checked (every byte, as a JSON tree would read it) and kept as bytes: no tree.
          try {
            value.skip(/*readable=*/true);
            body = detail::BodyAccess::adopt(
                std::string(reinterpret_cast<const char*>(start), static_cast<std::size_t>(value.position() - start)));
            r = value;
          } catch (const std::runtime_error& ex) {
            body_error = ex.what();
            r.skip();  // a structural error is the envelope's (caught below)
          }
          break;
        case kUnknown: r.skip(); break;
        default:
          try {
            integers[k] = value.integer();
            is_integer[k] = true;
            r = value;
          } catch (const std::runtime_error&) {
            r.skip();
          }
      }
      if (k < kFields) fields[k] = FieldBytes{kKeys[k], start, r.position()};
    }
    if (!r.at_end()) throw std::runtime_error("trailing bytes after the envelope");
  } catch (const std::runtime_error& ex) {
    throw std::runtime_error(std::string("message envelope is not MessagePack: ") + ex.what());
  }
  for (std::size_t k = 0; k < kFields; ++k)
    if (!fields[k]) throw std::runtime_error("message envelope lacks '" + std::string(kKeys[k]) + "'");
  auto integer = [&](Field k) {
    if (!is_integer[k]) fields[k]->wrong_type("an integer");
    return integers[k];
  };
  auto text = [&](Field k) {
    if (!is_text[k]) fields[k]->wrong_type("a string");
    return std::string(texts[k]);
  };

  if (!is_integer[kVersion] || integers[kVersion] != kEnvelopeVersion)
    throw std::runtime_error("message envelope version " + fields[kVersion]->shown() + " is not " +
                             std::to_string(kEnvelopeVersion));
  std::string type = text(kType);
  const std::int64_t seq = integer(kSeq);
  if (seq < 0) fields[kSeq]->wrong_type("a non-negative integer");
  Header header{static_cast<std::uint64_t>(seq), integer(kSteady), integer(kWall), text(kSource)};
  if (body_error) throw std::runtime_error("message envelope body is not MessagePack: " + *body_error);
  const std::int64_t count = integer(kBlobs);
  if (count < 0 || static_cast<std::size_t>(count) != blobs.size())
    throw std::runtime_error("message envelope announces " + std::to_string(count) + " blobs, " +
                             std::to_string(blobs.size()) + " arrived");
  return Message{std::move(type), std::move(header), std::move(body), std::move(blobs)};
}

std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

std::int64_t wall_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace vita
