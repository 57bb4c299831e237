#include <vita/messages.hpp>

#include <algorithm>
#include <cstring>
#include <stdexcept>

namespace vita::msg {

namespace {
using nlohmann::json;

void expect_type(const Message& m, const char* type) {
  if (m.type != type)
    throw std::invalid_argument("expected a '" + std::string(type) + "' message, got '" + m.type + "'");
}

json blob_ref(std::size_t index) { return {{"blob", index}}; }

const Blob& blob_at(const Message& m, const json& ref, const char* field) {
  if (!ref.is_object() || !ref.contains("blob"))
    throw std::invalid_argument(std::string("field '") + field + "' is not a blob reference");
  const auto index = ref.at("blob").get<std::size_t>();
  if (index >= m.blobs.size())
    throw std::invalid_argument(std::string("field '") + field + "' refers to missing blob " + std::to_string(index));
  return m.blobs[index];
}

template <typename T>
T field(const json& body, const char* key, T fallback) {
  auto it = body.find(key);
  return it == body.end() || it->is_null() ? fallback : it->get<T>();
}

Message make(const char* type, const Header& h, json body) {
  Message m;
  m.type = type;
  m.header = h;
  m.body = std::move(body);
  return m;
}
}  // namespace

Message AudioChunk::to_message() const {
  Message m = make(type_name, header,
                   {{"rate", rate}, {"channels", channels}, {"frames", frames()}, {"format", "f32le"},
                    {"samples", blob_ref(0)}});
  m.blobs.push_back(Blob::from_values(samples));
  return m;
}

AudioChunk AudioChunk::from_message(const Message& m) {
  expect_type(m, type_name);
  AudioChunk a;
  a.header = m.header;
  a.rate = m.body.at("rate").get<int>();
  a.channels = m.body.at("channels").get<int>();
  if (field<std::string>(m.body, "format", "f32le") != "f32le")
    throw std::invalid_argument("audio format " + m.body.at("format").dump() + " is not f32le");
  const Blob& b = blob_at(m, m.body.at("samples"), "samples");
  if (b.size() % sizeof(float)) throw std::invalid_argument("audio blob size is not a multiple of 4");
  a.samples.resize(b.size() / sizeof(float));
  if (b.size()) std::memcpy(a.samples.data(), b.data(), b.size());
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
  Message m = make(type_name, header,
                   {{"width", width}, {"height", height}, {"stride", stride},
                    {"format", std::string(to_string(format))}, {"pixels", blob_ref(0)}});
  m.blobs.push_back(pixels);
  return m;
}

VideoFrame VideoFrame::from_message(const Message& m) {
  expect_type(m, type_name);
  VideoFrame f;
  f.header = m.header;
  f.width = m.body.at("width").get<int>();
  f.height = m.body.at("height").get<int>();
  f.stride = m.body.at("stride").get<int>();
  f.format = pixel_format_from(m.body.at("format").get<std::string>());
  f.pixels = blob_at(m, m.body.at("pixels"), "pixels");
  if (f.stride < f.width * bytes_per_pixel(f.format) ||
      f.pixels.size() < static_cast<std::size_t>(f.stride) * static_cast<std::size_t>(f.height))
    throw std::invalid_argument("video frame pixels do not cover width x height at the stated stride");
  return f;
}

Message Text::to_message() const {
  return make(type_name, header,
              {{"text", text}, {"confidence", confidence}, {"final", is_final}, {"lang", language},
               {"start_ns", start_ns}, {"end_ns", end_ns}});
}

Text Text::from_message(const Message& m) {
  expect_type(m, type_name);
  Text t;
  t.header = m.header;
  t.text = m.body.at("text").get<std::string>();
  t.confidence = field<double>(m.body, "confidence", 1.0);
  t.is_final = field<bool>(m.body, "final", true);
  t.language = field<std::string>(m.body, "lang", "");
  t.start_ns = field<std::int64_t>(m.body, "start_ns", 0);
  t.end_ns = field<std::int64_t>(m.body, "end_ns", 0);
  return t;
}

Message FeatureVector::to_message() const {
  if (!names.empty() && static_cast<Eigen::Index>(names.size()) != values.size())
    throw std::invalid_argument("feature vector has " + std::to_string(names.size()) + " names but " +
                                std::to_string(values.size()) + " values");
  Message m = make(type_name, header, {{"names", names}, {"values", blob_ref(0)}, {"count", values.size()}});
  m.blobs.push_back(Blob::from_values(std::vector<double>(values.data(), values.data() + values.size())));
  return m;
}

FeatureVector FeatureVector::from_message(const Message& m) {
  expect_type(m, type_name);
  FeatureVector f;
  f.header = m.header;
  f.names = field<std::vector<std::string>>(m.body, "names", {});
  const Blob& b = blob_at(m, m.body.at("values"), "values");
  if (b.size() % sizeof(double)) throw std::invalid_argument("feature blob size is not a multiple of 8");
  f.values.resize(static_cast<Eigen::Index>(b.size() / sizeof(double)));
  if (b.size()) std::memcpy(f.values.data(), b.data(), b.size());
  if (!f.names.empty() && static_cast<Eigen::Index>(f.names.size()) != f.values.size())
    throw std::invalid_argument("feature vector names and values differ in length");
  return f;
}

Message Event::to_message() const {
  return make(type_name, header, {{"label", label}, {"probability", probability}, {"data", data}});
}

Event Event::from_message(const Message& m) {
  expect_type(m, type_name);
  Event e;
  e.header = m.header;
  e.label = m.body.at("label").get<std::string>();
  e.probability = field<double>(m.body, "probability", 1.0);
  e.data = field<json>(m.body, "data", json::object());
  return e;
}

Message DialogueAction::to_message() const {
  return make(type_name, header,
              {{"action", action}, {"index", index}, {"q_values", q_values}, {"forced", forced},
               {"reason", reason}});
}

DialogueAction DialogueAction::from_message(const Message& m) {
  expect_type(m, type_name);
  DialogueAction a;
  a.header = m.header;
  a.action = m.body.at("action").get<std::string>();
  a.index = field<int>(m.body, "index", -1);
  a.q_values = field<std::vector<double>>(m.body, "q_values", {});
  a.forced = field<bool>(m.body, "forced", false);
  a.reason = field<std::string>(m.body, "reason", "");
  return a;
}

Message Utterance::to_message() const {
  return make(type_name, header, {{"text", text}, {"emotion", emotion}, {"gesture", gesture}, {"meta", meta}});
}

Utterance Utterance::from_message(const Message& m) {
  expect_type(m, type_name);
  Utterance u;
  u.header = m.header;
  u.text = m.body.at("text").get<std::string>();
  u.emotion = field<std::string>(m.body, "emotion", "");
  u.gesture = field<std::string>(m.body, "gesture", "");
  u.meta = field<json>(m.body, "meta", json::object());
  return u;
}

Message Record::to_message() const { return make(type_name, header, {{"fields", fields}}); }

Record Record::from_message(const Message& m) {
  expect_type(m, type_name);
  Record r;
  r.header = m.header;
  r.fields = field<json>(m.body, "fields", json::object());
  return r;
}

const std::vector<std::string>& known_types() {
  static const std::vector<std::string> types = {
      AudioChunk::type_name, VideoFrame::type_name, Text::type_name,      FeatureVector::type_name,
      Event::type_name,      DialogueAction::type_name, Utterance::type_name, Record::type_name,
  };
  return types;
}

bool is_known_type(std::string_view type) {
  const auto& t = known_types();
  return type == "any" || std::find(t.begin(), t.end(), type) != t.end();
}

bool types_compatible(std::string_view from, std::string_view to) {
  return to == "any" || from == "any" || from == to;
}

}  // namespace vita::msg
