#include <vita/messages.hpp>

#include "envelope_msgpack.hpp"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <type_traits>

namespace vita::msg {

namespace {
using nlohmann::json;
namespace mp = vita::detail::mp;
using vita::detail::BodyAccess;

void expect_type(const Message& m, const char* type) {
  if (m.type != type)
    throw std::invalid_argument("expected a '" + std::string(type) + "' message, got '" + m.type + "'");
}

// ---- Writing: the body's MessagePack bytes, with no JSON tree in between.
//
// Each to_message() writes its map's keys in the order a std::map keeps them (byte order),
// which is the order nlohmann::json, and so every earlier version of these views, wrote.
// With the writer's number forms (those of nlohmann's to_msgpack) the bytes are the same
// as those of the JSON tree the views built before; test_messages checks it for every type.

template <typename Fill>
Message make(const char* type, const Header& h, std::size_t expected_bytes, Fill fill) {
  std::string bytes;
  {
    mp::StringWriter w(bytes, expected_bytes);
    fill(w);
  }
  Message m;
  m.type = type;
  m.header = h;
  m.body = BodyAccess::adopt(std::move(bytes));
  return m;
}

void blob_ref(mp::StringWriter& w, std::size_t index) {
  w.map_header(1);
  w.str("blob");
  w.uint(index);
}

// ---- Reading: one pass over the body's map, each value read where it stands.

// One field's value, read with the type the view expects; an error names the message
// type, the field and the value found.
class Field {
 public:
  Field(const char* type, std::string_view key, mp::Reader& r) : type_(type), key_(key), r_(r) {}

  std::string text() {
    return read("a string", [](mp::Reader& r) { return std::string(r.str()); });
  }
  double number() {
    return read("a number", [](mp::Reader& r) { return r.number(); });
  }
  std::int64_t integer() {
    return read("an integer", [](mp::Reader& r) {
      if (!r.is_float()) return r.integer();
      // 16000.0 from a writer that knows only floats: accepted when it is whole.
      const double d = r.number();
      if (d != std::floor(d) || !(std::fabs(d) < 9.2e18)) throw std::runtime_error("not whole");
      return static_cast<std::int64_t>(d);
    });
  }
  int int32() {
    const std::int64_t v = integer();
    if (v < INT32_MIN || v > INT32_MAX) fail("a 32-bit integer");
    return static_cast<int>(v);
  }
  bool boolean() {
    return read("true or false", [](mp::Reader& r) { return r.boolean(); });
  }
  std::vector<double> numbers() {
    return read("an array of numbers", [](mp::Reader& r) {
      std::vector<double> v(r.array_header());
      for (double& x : v) x = r.number();
      return v;
    });
  }
  std::vector<std::string> texts() {
    return read("an array of strings", [](mp::Reader& r) {
      std::vector<std::string> v(r.array_header());
      for (std::string& x : v) x = std::string(r.str());
      return v;
    });
  }
  json tree() {
    return read("a value", [](mp::Reader& r) { return r.value(); });
  }
  // {"blob": i}, checked against the message's blobs.
  const Blob& blob(const Message& m) {
    const std::int64_t index = read("a blob reference {blob: index}", [](mp::Reader& r) {
      std::int64_t found = -1;
      for (std::uint32_t n = r.map_header(), i = 0; i < n; ++i) {
        const bool is_index = r.is_str() ? r.str() == "blob" : (r.skip(), false);  // the key
        if (is_index) found = r.integer();
        else r.skip();  // the value
      }
      if (found < 0) throw std::runtime_error("no blob index");
      return found;
    });
    if (static_cast<std::uint64_t>(index) >= m.blobs.size())
      throw std::invalid_argument("field '" + std::string(key_) + "' refers to missing blob " + std::to_string(index));
    return m.blobs[static_cast<std::size_t>(index)];
  }

 private:
  template <typename Read>
  std::invoke_result_t<Read, mp::Reader&> read(const char* expected, Read read_value) {
    mp::Reader probe = r_;
    start_ = r_.position();
    try {
      auto v = read_value(probe);
      r_ = probe;
      return v;
    } catch (const std::runtime_error&) {
      fail(expected);
    }
  }
  [[noreturn]] void fail(const char* expected) const {
    std::string shown = "(unreadable)";
    try {
      mp::Reader whole = r_;
      whole.skip();
      shown = json::from_msgpack(start_, whole.position()).dump();
    } catch (const std::exception&) {
    }
    throw std::invalid_argument(std::string(type_) + " message field '" + std::string(key_) + "' is not " + expected +
                                ": " + shown);
  }

  const char* type_;
  std::string_view key_;
  mp::Reader& r_;
  const std::uint8_t* start_ = nullptr;
};

// Calls on_field(key, field) for each field of m's body whose value is not nil (nil counts
// as missing, as it always has); on_field returns false for a key it does not know, which
// is skipped (a newer writer's field).
template <typename OnField>
void read_fields(const Message& m, const char* type, OnField on_field) {
  expect_type(m, type);
  const std::span<const std::uint8_t> bytes = m.body.msgpack();
  mp::Reader r(bytes.data(), bytes.size());
  if (!r.is_map())  // shown with U+FFFD for bytes that are not UTF-8, which dump() would refuse
    throw std::invalid_argument(std::string(type) + " message body is not a map: " +
                                m.body.json().dump(-1, ' ', false, json::error_handler_t::replace));
  for (std::uint32_t n = r.map_header(), i = 0; i < n; ++i) {
    if (!r.is_str()) {  // a key that is not a string names no field
      r.skip();
      r.skip();
      continue;
    }
    const std::string_view key = r.str();
    if (r.nil()) continue;
    Field field(type, key, r);
    if (!on_field(key, field)) r.skip();
  }
}

[[noreturn]] void missing(const char* type, const char* key) {
  throw std::invalid_argument(std::string(type) + " message body lacks '" + key + "'");
}
}  // namespace

Message AudioChunk::to_message() const {
  Message m = make(type_name, header, 48, [&](mp::StringWriter& w) {
    w.map_header(5);
    w.str("channels");
    w.sint(channels);
    w.str("format");
    w.str("f32le");
    w.str("frames");
    w.uint(frames());
    w.str("rate");
    w.sint(rate);
    w.str("samples");
    blob_ref(w, 0);
  });
  m.blobs.push_back(Blob::from_values(samples));
  return m;
}

AudioChunk AudioChunk::from_message(const Message& m) {
  AudioChunk a;
  a.header = m.header;
  bool has_rate = false, has_channels = false;
  const Blob* b = nullptr;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "rate") a.rate = f.int32(), has_rate = true;
    else if (key == "channels") a.channels = f.int32(), has_channels = true;
    else if (key == "samples") b = &f.blob(m);
    else if (key == "format") {
      const std::string format = f.text();
      if (format != "f32le") throw std::invalid_argument("audio format \"" + format + "\" is not f32le");
    } else return false;
    return true;
  });
  if (!has_rate) missing(type_name, "rate");
  if (!has_channels) missing(type_name, "channels");
  if (!b) missing(type_name, "samples");
  if (b->size() % sizeof(float)) throw std::invalid_argument("audio blob size is not a multiple of 4");
  a.samples.resize(b->size() / sizeof(float));
  if (b->size()) std::memcpy(a.samples.data(), b->data(), b->size());
  return a;
}

std::string_view to_string(PixelFormat f) {
  switch (f) {
    case PixelFormat::gray8: return "gray8";
    case PixelFormat::rgb8: return "rgb8";
    case PixelFormat::bgr8: return "bgr8";
    case PixelFormat::rgba8: return "rgba8";
    case PixelFormat::bgra8: return "bgra8";
  }
  return "unknown";
}

int bytes_per_pixel(PixelFormat f) {
  switch (f) {
    case PixelFormat::gray8: return 1;
    case PixelFormat::rgb8:
    case PixelFormat::bgr8: return 3;
    case PixelFormat::rgba8:
    case PixelFormat::bgra8: return 4;
  }
  return 0;
}

namespace {
PixelFormat pixel_format_from(const std::string& s) {
  for (auto f : {PixelFormat::gray8, PixelFormat::rgb8, PixelFormat::bgr8, PixelFormat::rgba8, PixelFormat::bgra8})
    if (to_string(f) == s) return f;
  throw std::invalid_argument("unknown pixel format '" + s + "'");
}
}  // namespace

Message VideoFrame::to_message() const {
  Message m = make(type_name, header, 56, [&](mp::StringWriter& w) {
    w.map_header(5);
    w.str("format");
    w.str(to_string(format));
    w.str("height");
    w.sint(height);
    w.str("pixels");
    blob_ref(w, 0);
    w.str("stride");
    w.sint(stride);
    w.str("width");
    w.sint(width);
  });
  m.blobs.push_back(pixels);
  return m;
}

VideoFrame VideoFrame::from_message(const Message& m) {
  VideoFrame v;
  v.header = m.header;
  bool has_width = false, has_height = false, has_stride = false, has_format = false, has_pixels = false;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "width") v.width = f.int32(), has_width = true;
    else if (key == "height") v.height = f.int32(), has_height = true;
    else if (key == "stride") v.stride = f.int32(), has_stride = true;
    else if (key == "format") v.format = pixel_format_from(f.text()), has_format = true;
    else if (key == "pixels") v.pixels = f.blob(m), has_pixels = true;
    else return false;
    return true;
  });
  if (!has_width) missing(type_name, "width");
  if (!has_height) missing(type_name, "height");
  if (!has_stride) missing(type_name, "stride");
  if (!has_format) missing(type_name, "format");
  if (!has_pixels) missing(type_name, "pixels");
  if (v.width < 0 || v.height < 0 || v.stride < 0)
    throw std::invalid_argument("video frame geometry is negative: " + std::to_string(v.width) + "x" +
                                std::to_string(v.height) + ", stride " + std::to_string(v.stride));
  // In 64 bits: a row of 2^30 four-byte pixels is 2^32 bytes, which an int would wrap to 0.
  if (v.stride < static_cast<std::int64_t>(v.width) * bytes_per_pixel(v.format) ||
      v.pixels.size() < static_cast<std::uint64_t>(v.stride) * static_cast<std::uint64_t>(v.height))
    throw std::invalid_argument("video frame pixels do not cover width x height at the stated stride");
  return v;
}

Message Text::to_message() const {
  return make(type_name, header, 72 + text.size() + language.size(), [&](mp::StringWriter& w) {
    w.map_header(6);
    w.str("confidence");
    w.real(confidence);
    w.str("end_ns");
    w.sint(end_ns);
    w.str("final");
    w.boolean(is_final);
    w.str("lang");
    w.str(language);
    w.str("start_ns");
    w.sint(start_ns);
    w.str("text");
    w.str(text);
  });
}

Text Text::from_message(const Message& m) {
  Text t;
  t.header = m.header;
  bool has_text = false;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "text") t.text = f.text(), has_text = true;
    else if (key == "confidence") t.confidence = f.number();
    else if (key == "final") t.is_final = f.boolean();
    else if (key == "lang") t.language = f.text();
    else if (key == "start_ns") t.start_ns = f.integer();
    else if (key == "end_ns") t.end_ns = f.integer();
    else return false;
    return true;
  });
  if (!has_text) missing(type_name, "text");
  return t;
}

Message FeatureVector::to_message() const {
  if (!names.empty() && static_cast<Eigen::Index>(names.size()) != values.size())
    throw std::invalid_argument("feature vector has " + std::to_string(names.size()) + " names but " +
                                std::to_string(values.size()) + " values");
  std::size_t expected = 48;
  for (const auto& n : names) expected += n.size() + 5;
  Message m = make(type_name, header, expected, [&](mp::StringWriter& w) {
    w.map_header(3);
    w.str("count");
    w.sint(values.size());
    w.str("names");
    w.array_header(names.size());
    for (const auto& n : names) w.str(n);
    w.str("values");
    blob_ref(w, 0);
  });
  m.blobs.push_back(Blob::from_values(std::vector<double>(values.data(), values.data() + values.size())));
  return m;
}

FeatureVector FeatureVector::from_message(const Message& m) {
  FeatureVector v;
  v.header = m.header;
  const Blob* b = nullptr;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "names") v.names = f.texts();
    else if (key == "values") b = &f.blob(m);
    else return false;
    return true;
  });
  if (!b) missing(type_name, "values");
  if (b->size() % sizeof(double)) throw std::invalid_argument("feature blob size is not a multiple of 8");
  v.values.resize(static_cast<Eigen::Index>(b->size() / sizeof(double)));
  if (b->size()) std::memcpy(v.values.data(), b->data(), b->size());
  if (!v.names.empty() && static_cast<Eigen::Index>(v.names.size()) != v.values.size())
    throw std::invalid_argument("feature vector names and values differ in length");
  return v;
}

Message Event::to_message() const {
  return make(type_name, header, 48 + label.size(), [&](mp::StringWriter& w) {
    w.map_header(3);
    w.str("data");
    w.value(data);
    w.str("label");
    w.str(label);
    w.str("probability");
    w.real(probability);
  });
}

Event Event::from_message(const Message& m) {
  Event e;
  e.header = m.header;
  bool has_label = false;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "label") e.label = f.text(), has_label = true;
    else if (key == "probability") e.probability = f.number();
    else if (key == "data") e.data = f.tree();
    else return false;
    return true;
  });
  if (!has_label) missing(type_name, "label");
  return e;
}

Message DialogueAction::to_message() const {
  return make(type_name, header, 64 + action.size() + reason.size() + 9 * q_values.size(), [&](mp::StringWriter& w) {
    w.map_header(5);
    w.str("action");
    w.str(action);
    w.str("forced");
    w.boolean(forced);
    w.str("index");
    w.sint(index);
    w.str("q_values");
    w.array_header(q_values.size());
    for (double q : q_values) w.real(q);
    w.str("reason");
    w.str(reason);
  });
}

DialogueAction DialogueAction::from_message(const Message& m) {
  DialogueAction a;
  a.header = m.header;
  bool has_action = false;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "action") a.action = f.text(), has_action = true;
    else if (key == "index") a.index = f.int32();
    else if (key == "q_values") a.q_values = f.numbers();
    else if (key == "forced") a.forced = f.boolean();
    else if (key == "reason") a.reason = f.text();
    else return false;
    return true;
  });
  if (!has_action) missing(type_name, "action");
  return a;
}

Message Utterance::to_message() const {
  return make(type_name, header, 64 + text.size() + emotion.size() + gesture.size(), [&](mp::StringWriter& w) {
    w.map_header(4);
    w.str("emotion");
    w.str(emotion);
    w.str("gesture");
    w.str(gesture);
    w.str("meta");
    w.value(meta);
    w.str("text");
    w.str(text);
  });
}

Utterance Utterance::from_message(const Message& m) {
  Utterance u;
  u.header = m.header;
  bool has_text = false;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key == "text") u.text = f.text(), has_text = true;
    else if (key == "emotion") u.emotion = f.text();
    else if (key == "gesture") u.gesture = f.text();
    else if (key == "meta") u.meta = f.tree();
    else return false;
    return true;
  });
  if (!has_text) missing(type_name, "text");
  return u;
}

Message Record::to_message() const {
  return make(type_name, header, 64, [&](mp::StringWriter& w) {
    w.map_header(1);
    w.str("fields");
    w.value(fields);
  });
}

Record Record::from_message(const Message& m) {
  Record r;
  r.header = m.header;
  read_fields(m, type_name, [&](std::string_view key, Field& f) {
    if (key != "fields") return false;
    r.fields = f.tree();
    return true;
  });
  return r;
}

const std::vector<std::string>& known_types() {
  static const std::vector<std::string> types = {
      AudioChunk::type_name, VideoFrame::type_name,     Text::type_name,      FeatureVector::type_name,
      Event::type_name,      DialogueAction::type_name, Utterance::type_name, Record::type_name,
  };
  return types;
}

bool is_known_type(std::string_view type) {
  const auto& t = known_types();
  return type == "any" || std::find(t.begin(), t.end(), type) != t.end();
}

bool types_compatible(std::string_view from, std::string_view to) { return to == "any" || from == "any" || from == to; }

}  // namespace vita::msg
