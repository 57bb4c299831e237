// Every typed message survives encode -> decode -> from_message, and large payloads travel
// as blobs beside the envelope rather than inside it.
#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

using namespace vita;
using nlohmann::json;

namespace {

Header sample_header() {
  Header h;
  h.seq = 42;
  h.steady_ns = 123456789012345;
  h.wall_ns = 1765000000123456789;
  h.source = "mic/audio";
  return h;
}

// What a receiving process sees: only bytes, copied out of the sender's buffers.
Message wire_round_trip(const Message& m) {
  EncodedMessage enc = encode(m);
  std::vector<Blob> blobs;
  for (const auto& b : enc.blobs) blobs.push_back(Blob::copy_of(b.data(), b.size()));
  const std::vector<std::uint8_t> envelope = enc.envelope;
  return decode(std::as_bytes(std::span(envelope)), std::move(blobs));
}

json envelope_json(const Message& m) { return json::from_msgpack(encode(m).envelope); }

void check_header(const Header& h) {
  const Header want = sample_header();
  CHECK(h.seq == want.seq);
  CHECK(h.steady_ns == want.steady_ns);
  CHECK(h.wall_ns == want.wall_ns);
  CHECK(h.source == want.source);
}

bool bytes_equal(const Blob& a, const Blob& b) {
  return a.size() == b.size() && (a.size() == 0 || std::memcmp(a.data(), b.data(), a.size()) == 0);
}

}  // namespace

TEST_CASE("envelope carries the header and type, decode restores them", "[sdk][codec]") {
  Message m;
  m.type = "record";
  m.header = sample_header();
  m.body = {{"fields", {{"a", 1}}}};
  const json e = envelope_json(m);
  CHECK(e.at("v") == kEnvelopeVersion);
  CHECK(e.at("type") == "record");
  CHECK(e.at("seq") == 42);
  CHECK(e.at("t_steady") == 123456789012345);
  CHECK(e.at("t_wall") == 1765000000123456789);
  CHECK(e.at("src") == "mic/audio");
  CHECK(e.at("blobs") == 0);
  CHECK(e.size() == 8);

  const Message d = wire_round_trip(m);
  CHECK(d.type == "record");
  check_header(d.header);
  CHECK(d.body == m.body);
  CHECK(d.blobs.empty());
}

TEST_CASE("AudioChunk round trip keeps samples bit-exact in a blob", "[sdk][codec]") {
  msg::AudioChunk a;
  a.header = sample_header();
  a.rate = 48000;
  a.channels = 2;
  a.samples.resize(2 * 4800);
  for (std::size_t i = 0; i < a.samples.size(); ++i)
    a.samples[i] = static_cast<float>(std::sin(0.01 * static_cast<double>(i)));
  a.samples[1] = -1.0f;
  a.samples[2] = 1.0f;

  const Message m = a.to_message();
  REQUIRE(m.blobs.size() == 1);
  CHECK(m.blobs[0].size() == a.samples.size() * sizeof(float));
  const auto enc = encode(m);
  // The envelope stays small; the 38 KB of samples are not in it.
  CHECK(enc.envelope.size() < 200);
  const json body = json::from_msgpack(enc.envelope).at("body");
  CHECK(body.at("samples") == json({{"blob", 0}}));
  CHECK(body.at("frames") == 4800);
  CHECK(body.at("format") == "f32le");

  const Message d = wire_round_trip(m);
  CHECK(bytes_equal(d.blobs[0], m.blobs[0]));
  const auto back = msg::AudioChunk::from_message(d);
  check_header(back.header);
  CHECK(back.rate == 48000);
  CHECK(back.channels == 2);
  CHECK(back.frames() == 4800);
  CHECK(back.samples == a.samples);
}

TEST_CASE("VideoFrame round trip keeps the pixel blob and geometry", "[sdk][codec]") {
  msg::VideoFrame f;
  f.header = sample_header();
  f.width = 64;
  f.height = 48;
  f.format = msg::PixelFormat::rgb8;
  f.stride = 64 * 3 + 8;  // padded rows
  std::vector<std::byte> pixels(static_cast<std::size_t>(f.stride * f.height));
  for (std::size_t i = 0; i < pixels.size(); ++i) pixels[i] = static_cast<std::byte>(i * 7 % 251);
  f.pixels = Blob::from_vector(pixels);

  const Message m = f.to_message();
  REQUIRE(m.blobs.size() == 1);
  CHECK(m.blobs[0].data() == f.pixels.data());  // no copy on the way into a message
  const auto enc = encode(m);
  CHECK(enc.envelope.size() < 200);
  CHECK(json::from_msgpack(enc.envelope).at("body").at("pixels") == json({{"blob", 0}}));

  const auto back = msg::VideoFrame::from_message(wire_round_trip(m));
  check_header(back.header);
  CHECK(back.width == 64);
  CHECK(back.height == 48);
  CHECK(back.stride == 64 * 3 + 8);
  CHECK(back.format == msg::PixelFormat::rgb8);
  CHECK(bytes_equal(back.pixels, f.pixels));

  for (auto pf : {msg::PixelFormat::gray8, msg::PixelFormat::rgb8, msg::PixelFormat::bgr8, msg::PixelFormat::rgba8,
                  msg::PixelFormat::bgra8}) {
    msg::VideoFrame g;
    g.width = 2;
    g.height = 2;
    g.format = pf;
    g.stride = 2 * msg::bytes_per_pixel(pf);
    g.pixels = Blob::from_vector(std::vector<std::byte>(static_cast<std::size_t>(g.stride * 2)));
    CHECK(msg::VideoFrame::from_message(wire_round_trip(g.to_message())).format == pf);
  }
}

TEST_CASE("Text round trip", "[sdk][codec]") {
  msg::Text t;
  t.header = sample_header();
  t.text = "Heute geht es mir besser – danke! 😊";
  t.confidence = 0.875;
  t.is_final = false;
  t.language = "de";
  t.start_ns = 1000;
  t.end_ns = 2500000000;
  const Message m = t.to_message();
  CHECK(m.blobs.empty());
  const auto back = msg::Text::from_message(wire_round_trip(m));
  check_header(back.header);
  CHECK(back.text == t.text);
  CHECK(back.confidence == 0.875);
  CHECK(back.is_final == false);
  CHECK(back.language == "de");
  CHECK(back.start_ns == 1000);
  CHECK(back.end_ns == 2500000000);
  CHECK(envelope_json(m).at("body").at("final") == false);
}

TEST_CASE("FeatureVector round trip keeps float64 values in a blob", "[sdk][codec]") {
  msg::FeatureVector f;
  f.header = sample_header();
  f.names = {"pitch_mean", "energy", "speech_rate"};
  f.values.resize(3);
  f.values << 183.25, 1e-300, -0.1;
  const Message m = f.to_message();
  REQUIRE(m.blobs.size() == 1);
  CHECK(m.blobs[0].size() == 3 * sizeof(double));
  const json body = envelope_json(m).at("body");
  CHECK(body.at("values") == json({{"blob", 0}}));
  CHECK(body.at("names") == json({"pitch_mean", "energy", "speech_rate"}));

  const auto back = msg::FeatureVector::from_message(wire_round_trip(m));
  check_header(back.header);
  CHECK(back.names == f.names);
  REQUIRE(back.values.size() == 3);
  CHECK(back.values[0] == 183.25);
  CHECK(back.values[1] == 1e-300);
  CHECK(back.values[2] == -0.1);

  msg::FeatureVector bad;
  bad.names = {"a", "b"};
  bad.values.resize(3);
  CHECK_THROWS_WITH(bad.to_message(), Catch::Contains("2 names but 3 values"));
}

TEST_CASE("Event round trip keeps nested data", "[sdk][codec]") {
  msg::Event e;
  e.header = sample_header();
  e.label = "distress";
  e.probability = 0.93;
  e.data = {{"cues", {"tremor", "long_pause"}}, {"score", {{"valence", -0.4}, {"arousal", 0.7}}}, {"n", 3}};
  const auto back = msg::Event::from_message(wire_round_trip(e.to_message()));
  check_header(back.header);
  CHECK(back.label == "distress");
  CHECK(back.probability == 0.93);
  CHECK(back.data == e.data);
}

TEST_CASE("DialogueAction round trip", "[sdk][codec]") {
  msg::DialogueAction a;
  a.header = sample_header();
  a.action = "follow_up";
  a.index = 1;
  a.q_values = {0.1, 0.75, -0.2, 0.0};
  a.forced = true;
  a.reason = "user asked a question";
  const auto back = msg::DialogueAction::from_message(wire_round_trip(a.to_message()));
  check_header(back.header);
  CHECK(back.action == "follow_up");
  CHECK(back.index == 1);
  CHECK(back.q_values == a.q_values);
  CHECK(back.forced);
  CHECK(back.reason == a.reason);
}

TEST_CASE("Utterance round trip", "[sdk][codec]") {
  msg::Utterance u;
  u.header = sample_header();
  u.text = "That sounds like a lot. Do you want to tell me more?";
  u.emotion = "concerned";
  u.gesture = "lean_forward";
  u.meta = {{"turn", 7}, {"template", "follow_up/3"}};
  const auto back = msg::Utterance::from_message(wire_round_trip(u.to_message()));
  check_header(back.header);
  CHECK(back.text == u.text);
  CHECK(back.emotion == "concerned");
  CHECK(back.gesture == "lean_forward");
  CHECK(back.meta == u.meta);
}

TEST_CASE("Record round trip keeps arbitrary JSON", "[sdk][codec]") {
  msg::Record r;
  r.header = sample_header();
  r.fields = {{"null", nullptr}, {"big", 9007199254740993LL}, {"neg", -5},
              {"pi", 3.14159},   {"list", {1, "two", false}}, {"deep", {{"a", {{"b", {{"c", "d"}}}}}}}};
  const auto back = msg::Record::from_message(wire_round_trip(r.to_message()));
  check_header(back.header);
  CHECK(back.fields == r.fields);
  CHECK(back.fields.at("big").get<std::int64_t>() == 9007199254740993LL);
}

TEST_CASE("every known type is covered by a round trip above", "[sdk][codec]") {
  // If someone adds a message type, this fails until a round trip (and docs) exist for it.
  CHECK(msg::known_types() ==
        std::vector<std::string>{"audio", "video", "text", "features", "event", "action", "utterance", "record"});
  CHECK(msg::is_known_type("any"));
  CHECK_FALSE(msg::is_known_type("audi"));
  CHECK(msg::types_compatible("audio", "any"));
  CHECK_FALSE(msg::types_compatible("audio", "text"));
}

TEST_CASE("missing optional body fields take their defaults", "[sdk][codec]") {
  Message m;
  m.type = "text";
  m.body = {{"text", "hi"}};
  const auto t = msg::Text::from_message(m);
  CHECK(t.confidence == 1.0);
  CHECK(t.is_final);
  CHECK(t.language.empty());

  m.type = "action";
  m.body = {{"action", "repair"}};
  const auto a = msg::DialogueAction::from_message(m);
  CHECK(a.index == -1);
  CHECK(a.q_values.empty());
  CHECK_FALSE(a.forced);
}

TEST_CASE("the body is written in the bytes nlohmann's to_msgpack writes, every form at its edges", "[sdk][codec]") {
  // The envelope writer has its own MessagePack writer for the body (it is faster); a reader
  // must see no difference, down to the choice of integer, float and length forms.
  json body = json::object();
  json ints = json::array();
  for (long long v : {0LL,
                      1LL,
                      127LL,
                      128LL,
                      255LL,
                      256LL,
                      65535LL,
                      65536LL,
                      4294967295LL,
                      4294967296LL,
                      -1LL,
                      -32LL,
                      -33LL,
                      -128LL,
                      -129LL,
                      -32768LL,
                      -32769LL,
                      -2147483648LL,
                      -2147483649LL,
                      std::numeric_limits<long long>::min(),
                      std::numeric_limits<long long>::max()})
    ints.push_back(v);
  ints.push_back(std::numeric_limits<std::uint64_t>::max());
  ints.push_back(std::uint64_t{200});
  body["ints"] = ints;
  body["floats"] = {0.0, 0.5, -2.25, 0.1, 1e300, -1e-300, 3.4028234663852886e38, 1e39, std::nan("")};
  body["strings"] = {"",
                     std::string(31, 'a'),
                     std::string(32, 'b'),
                     std::string(255, 'c'),
                     std::string(256, 'd'),
                     std::string(65535, 'e'),
                     std::string(65536, 'f')};
  body["flags"] = {true, false, nullptr};
  body["arrays"] = {json::array(), json(std::vector<int>(15, 7)), json(std::vector<int>(16, 7)),
                    json(std::vector<int>(65535, 1)), json(std::vector<int>(65536, 1))};
  json small = json::object(), sixteen = json::object(), wide = json::object();
  for (int i = 0; i < 15; ++i) small["k" + std::to_string(i)] = i;
  for (int i = 0; i < 16; ++i) sixteen["k" + std::to_string(i)] = i;
  for (int i = 0; i < 70000; ++i) wide["k" + std::to_string(i)] = i;
  body["maps"] = {json::object(), small, sixteen, wide, {{"nested", {{"deeper", {1, {{"x", "y"}}}}}}}};
  body["binary"] = json::binary({1, 2, 3});

  // "body" is the envelope's last field, so the envelope ends with the body's bytes.
  auto ends_with_body = [](const json& b) {
    Message m;
    m.type = "record";
    m.body = b;
    const EncodedMessage encoded = encode(m);
    const std::vector<std::uint8_t> expected = json::to_msgpack(b);
    return encoded.envelope.size() > expected.size() &&
           std::equal(expected.begin(), expected.end(), encoded.envelope.end() - static_cast<long>(expected.size()));
  };
  CHECK(ends_with_body(body));
  CHECK(ends_with_body({{"ext", json::binary({1, 2, 3, 4}, 7)}}));  // a subtype: MessagePack's ext forms

  Message m;
  m.type = "record";
  m.body = body;
  const EncodedMessage encoded = encode(m);

  const Message back = decode(std::as_bytes(std::span(encoded.envelope)), {});
  // NaN is not equal to itself; everything else must come back as it was.
  CHECK(std::isnan(back.body.json()["floats"].back().get<double>()));
  json without_nan = body, back_without_nan = back.body.json();
  without_nan["floats"].erase(without_nan["floats"].size() - 1);
  back_without_nan["floats"].erase(back_without_nan["floats"].size() - 1);
  CHECK(back_without_nan == without_nan);
}

namespace {

// The envelope as its format says, assembled from nlohmann's MessagePack of each key and
// value: a map of 8 in the writer's order (v, type, seq, t_steady, t_wall, src, blobs, body).
std::vector<std::uint8_t> reference_envelope(const Message& m) {
  std::vector<std::uint8_t> out{0x88};
  auto add = [&](const char* key, const json& value) {
    for (const json& part : {json(key), value}) {
      const auto bytes = json::to_msgpack(part);
      out.insert(out.end(), bytes.begin(), bytes.end());
    }
  };
  add("v", kEnvelopeVersion);
  add("type", m.type);
  add("seq", m.header.seq);
  add("t_steady", m.header.steady_ns);
  add("t_wall", m.header.wall_ns);
  add("src", m.header.source);
  add("blobs", m.blobs.size());
  add("body", m.body.json());
  return out;
}

}  // namespace

TEST_CASE("the envelope's bytes are those of its format, every header field at its edges", "[sdk][codec]") {
  // Other-language nodes read the envelope with msgpack alone, and recorded sessions keep it:
  // the writer's shortcuts must not change a byte. Every integer form of the header, and the
  // string forms of type and source.
  const std::int64_t ints[] = {0,
                               1,
                               127,
                               128,
                               255,
                               256,
                               65535,
                               65536,
                               4294967295LL,
                               4294967296LL,
                               -1,
                               -32,
                               -33,
                               -128,
                               -129,
                               -32768,
                               -32769,
                               -2147483648LL,
                               -2147483649LL,
                               std::numeric_limits<std::int64_t>::min(),
                               std::numeric_limits<std::int64_t>::max()};
  const std::string texts[] = {
      "", "record", std::string(31, 't'), std::string(32, 'u'), std::string(256, 'v'), std::string(65536, 'w')};
  int checked = 0;
  for (const std::int64_t v : ints) {
    for (const std::string& text : texts) {
      Message m;
      m.type = text;
      m.header.seq = static_cast<std::uint64_t>(v < 0 ? -(v + 1) : v);
      m.header.steady_ns = v;
      m.header.wall_ns = -v - 1;
      m.header.source = text + "/out";
      for (std::size_t b = 0; b < static_cast<std::size_t>(checked % 3); ++b) m.blobs.push_back(Blob::copy_of("ab", 2));
      // Bodies of both kinds: bytes from a typed view, and an edited JSON tree.
      if (checked % 2) m.body = {{"fields", {{"n", v}}}, {"payload", {{"blob", 0}}}};
      else
        m = [&] {
          msg::Text t;
          t.text = text;
          Message typed = t.to_message();
          typed.header = m.header;
          typed.blobs = m.blobs;
          return typed;
        }();
      const std::vector<std::uint8_t> want = reference_envelope(m);
      std::vector<std::uint8_t> got;
      encode_envelope(m, got);
      INFO("integer " << v << ", text of " << text.size() << " bytes");
      REQUIRE(got == want);
      CHECK(encode(m).envelope == want);
      // And back: the decoder reads every field as written.
      std::vector<Blob> blobs(m.blobs);
      const Message back = decode(std::as_bytes(std::span(got)), std::move(blobs));
      CHECK(back.type == m.type);
      CHECK(back.header.seq == m.header.seq);
      CHECK(back.header.steady_ns == m.header.steady_ns);
      CHECK(back.header.wall_ns == m.header.wall_ns);
      CHECK(back.header.source == m.header.source);
      CHECK(back.body == m.body);
      ++checked;
    }
  }
  CHECK(checked == 126);
}
