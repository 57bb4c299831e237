// vita::Body: a message body kept as its MessagePack bytes. Generic code reads and edits it
// as JSON; the typed views read and write the bytes directly, in the very bytes the JSON
// tree gave, and decoding a message builds no tree.
#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>

#include <cstdlib>
#include <limits>
#include <new>
#include <string>

using namespace vita;
using Catch::Matchers::Contains;
using nlohmann::json;

// ---- Counting heap allocations on this thread ------------------------------------------
// The point of the body's representation is what it does not allocate; counting operator
// new calls is exact and does not depend on the machine's load, as a timing would.
namespace {
thread_local std::size_t allocations = 0;
}

[[gnu::noinline]] void* operator new(std::size_t size) {
  ++allocations;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
// None of them inlined: GCC would otherwise pair malloc/free with new/delete and warn.
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace {

template <typename F>
std::size_t allocations_in(F&& f) {
  const std::size_t before = allocations;
  f();
  return allocations - before;
}

std::vector<std::uint8_t> bytes_of(const Body& b) {
  const auto span = b.msgpack();
  return {span.begin(), span.end()};
}

Message wire_round_trip(const Message& m) {
  EncodedMessage enc = encode(m);
  std::vector<Blob> blobs;
  for (const auto& b : enc.blobs) blobs.push_back(Blob::copy_of(b.data(), b.size()));
  return decode(std::as_bytes(std::span(enc.envelope)), std::move(blobs));
}

Message decode_envelope(const json& envelope) {
  const auto bytes = json::to_msgpack(envelope);
  return decode(std::as_bytes(std::span(bytes)), {});
}

json envelope_with_body(const std::string& type, json body) {
  return {{"v", 1},
          {"type", type},
          {"seq", 1},
          {"t_steady", 10},
          {"t_wall", 20},
          {"src", "a/b"},
          {"body", std::move(body)},
          {"blobs", 0}};
}

}  // namespace

TEST_CASE("a body is an empty map by default and allocates nothing for it", "[sdk][body]") {
  std::size_t made = allocations_in([] {
    Message m;
    (void)m;
  });
  CHECK(made == 0);
  const Body b;
  CHECK(bytes_of(b) == std::vector<std::uint8_t>{0x80});
  CHECK(b.json() == json::object());
}

TEST_CASE("a body from JSON reads back as that JSON and writes nlohmann's bytes", "[sdk][body]") {
  Message m;
  m.body = {{"text", "hi"}, {"n", -3}, {"list", {1, 2.5, nullptr}}};
  CHECK(m.body.json() == json{{"text", "hi"}, {"n", -3}, {"list", {1, 2.5, nullptr}}});
  CHECK(m.body.at("text") == "hi");
  CHECK(m.body.contains("n"));
  CHECK_FALSE(m.body.contains("absent"));
  CHECK(m.body.dump() == R"({"list":[1,2.5,null],"n":-3,"text":"hi"})");
  CHECK(bytes_of(m.body) == json::to_msgpack(m.body.json()));
  // nlohmann's own conversions see the JSON.
  const json copy = m.body;
  CHECK(copy == m.body.json());
  const json line = {{"body", m.body}};
  CHECK(line.at("body").at("text") == "hi");
  const Body back = copy;
  CHECK(back == m.body);
}

TEST_CASE("an edit after decoding is what gets sent", "[sdk][body]") {
  Message m;
  m.type = "record";
  m.body = {{"fields", {{"n", 1}}}};
  Message d = wire_round_trip(m);
  d.body.edit()["payload"] = {{"blob", 0}};
  d.blobs.push_back(Blob::copy_of("abcd", 4));
  const Message again = wire_round_trip(d);
  CHECK(again.body == json{{"fields", {{"n", 1}}}, {"payload", {{"blob", 0}}}});

  // After the bytes were asked for, a second edit() counts as well.
  CHECK(bytes_of(d.body) == json::to_msgpack(again.body.json()));
  d.body.edit()["fields"]["n"] = 2;
  CHECK(wire_round_trip(d).body.at("fields").at("n") == 2);
}

TEST_CASE("copies and moves of a body are independent values", "[sdk][body]") {
  Body a = json{{"k", 1}};
  Body b = a;
  b.edit()["k"] = 2;
  CHECK(a.at("k") == 1);
  CHECK(b.at("k") == 2);
  Body c = std::move(b);
  CHECK(c.at("k") == 2);
  CHECK(b.json() == json::object());  // NOLINT(bugprone-use-after-move): moved-from is an empty map
  CHECK(bytes_of(b) == std::vector<std::uint8_t>{0x80});

  const Message decoded = decode_envelope(envelope_with_body("record", {{"fields", {{"x", "y"}}}}));
  Message copy = decoded;
  copy.body.edit()["fields"]["x"] = "z";
  CHECK(decoded.body.at("fields").at("x") == "y");
  CHECK(copy.body.at("fields").at("x") == "z");
}

TEST_CASE("Body::from_msgpack takes one readable value and refuses anything else", "[sdk][body]") {
  const auto good = json::to_msgpack(json{{"a", {1, 2}}});
  CHECK(Body::from_msgpack(good).json() == json{{"a", {1, 2}}});
  auto trailing = good;
  trailing.push_back(0x01);
  CHECK_THROWS_WITH(Body::from_msgpack(trailing), Contains("bytes after the first value"));
  const std::vector<std::uint8_t> truncated(good.begin(), good.end() - 1);
  CHECK_THROWS_WITH(Body::from_msgpack(truncated), Contains("not one MessagePack value"));
  const std::vector<std::uint8_t> ext = {0x81, 0xa1, 'e', 0xd4, 0x01, 0x02};  // fixext 1
  CHECK_THROWS_WITH(Body::from_msgpack(ext), Contains("unsupported MessagePack type byte 212"));
  const std::vector<std::uint8_t> reserved = {0xc1};
  CHECK_THROWS_WITH(Body::from_msgpack(reserved), Contains("invalid MessagePack byte 193"));
}

TEST_CASE("decode checks the body's bytes although it builds no tree from them", "[sdk][body]") {
  // An ext value (nlohmann reads it as a binary with a subtype, a JSON tree cannot hold it).
  json e = envelope_with_body("record", {{"ext", json::binary({1, 2, 3, 4}, 7)}});
  CHECK_THROWS_WITH(decode_envelope(e), Contains("message envelope body is not MessagePack") &&
                                            Contains("unsupported MessagePack type byte"));
  // Nesting beyond 256 levels is refused, in the body and in a field the decoder skips.
  json deep = json::array();
  for (int i = 0; i < 300; ++i) deep = json::array({deep});
  CHECK_THROWS_WITH(decode_envelope(envelope_with_body("record", {{"deep", deep}})), Contains("nesting too deep"));
  json unknown_field = envelope_with_body("record", json::object());
  unknown_field["future"] = deep;
  CHECK_THROWS_WITH(decode_envelope(unknown_field), Contains("nesting too deep"));
}

TEST_CASE("decoding a small message and reading it through its typed view build no JSON tree", "[sdk][body]") {
  // The benchmark's 64 B message: a record, its body referring to the payload blob.
  Message m;
  m.type = "record";
  m.header.source = "src/out";
  m.body = {{"fields", {{"n", 12345}}}, {"payload", {{"blob", 0}}}};
  m.blobs.push_back(Blob::copy_of(std::string(64, 'x').data(), 64));
  const EncodedMessage enc = encode(m);
  std::vector<Blob> blobs = enc.blobs;
  // The body's bytes are one allocation (they outgrow std::string's inline room); a JSON
  // tree took one per map, per map entry and per long string.
  std::size_t blobs_decoded = 0;
  const std::size_t decoding = allocations_in([&] {
    const Message d = decode(std::as_bytes(std::span(enc.envelope)), std::move(blobs));
    blobs_decoded = d.blobs.size();
  });
  CHECK(blobs_decoded == 1);
  CHECK(decoding <= 1);

  msg::Text t;
  t.header.source = "asr/text";
  t.text = "a transcript longer than fifteen characters";
  t.language = "en";
  t.confidence = 0.75;
  const EncodedMessage text = encode(t.to_message());
  std::size_t reading = 0;
  bool same_text = false;
  {
    const Message d = decode(std::as_bytes(std::span(text.envelope)), {});
    // The view's own strings are all it allocates: its text (the language fits inline).
    reading = allocations_in([&] { same_text = msg::Text::from_message(d).text == t.text; });
  }
  CHECK(same_text);
  CHECK(reading <= 1);
  // Writing: the body's bytes, and nothing for a tree.
  CHECK(allocations_in([&] { (void)t.to_message(); }) <= 1);
}

TEST_CASE("typed views write the bytes of the JSON tree they used to build", "[sdk][body]") {
  // Each expected body is the JSON the views built before they wrote MessagePack directly;
  // other-language nodes and recorded sessions rely on these bytes.
  auto same = [](const Message& m, const json& old_tree) { return bytes_of(m.body) == json::to_msgpack(old_tree); };
  const std::string long_text(40, 't');

  msg::AudioChunk a;
  a.rate = 44100;
  a.channels = -1;  // nonsense, but written as the tree wrote it
  a.samples.assign(70000, 0.5f);
  CHECK(same(a.to_message(), {{"rate", a.rate},
                              {"channels", a.channels},
                              {"frames", a.frames()},
                              {"format", "f32le"},
                              {"samples", {{"blob", 0}}}}));

  msg::VideoFrame v;
  v.width = 640;
  v.height = 70000;
  v.stride = -5;
  v.format = msg::PixelFormat::bgra8;
  CHECK(same(v.to_message(),
             {{"width", 640}, {"height", 70000}, {"stride", -5}, {"format", "bgra8"}, {"pixels", {{"blob", 0}}}}));

  for (double confidence : {1.0, 0.1, -2.5, 1e300, 0.0}) {
    msg::Text t;
    t.text = long_text;
    t.confidence = confidence;
    t.is_final = confidence > 0.5;
    t.language = "de";
    t.start_ns = -40;
    t.end_ns = 5'000'000'000;
    CHECK(same(t.to_message(), {{"text", t.text},
                                {"confidence", t.confidence},
                                {"final", t.is_final},
                                {"lang", t.language},
                                {"start_ns", t.start_ns},
                                {"end_ns", t.end_ns}}));
  }

  msg::FeatureVector f;
  for (int i = 0; i < 17; ++i) f.names.push_back("feature_" + std::to_string(i));
  f.values = Eigen::VectorXd::Constant(17, 0.25);
  CHECK(same(f.to_message(), {{"names", f.names}, {"values", {{"blob", 0}}}, {"count", f.values.size()}}));
  msg::FeatureVector unnamed;
  unnamed.values = Eigen::VectorXd::Zero(3);
  CHECK(same(unnamed.to_message(), {{"names", unnamed.names}, {"values", {{"blob", 0}}}, {"count", 3}}));

  msg::Event e;
  e.label = "laughter";
  e.probability = 0.8;
  e.data = {{"cues", {"a", "b"}}, {"n", -200}};
  CHECK(same(e.to_message(), {{"label", e.label}, {"probability", e.probability}, {"data", e.data}}));

  msg::DialogueAction d;
  d.action = "repair";
  d.index = 3;
  for (int i = 0; i < 20; ++i) d.q_values.push_back(0.1 * i - 1.0);
  d.forced = true;
  d.reason = long_text;
  CHECK(same(d.to_message(), {{"action", d.action},
                              {"index", d.index},
                              {"q_values", d.q_values},
                              {"forced", d.forced},
                              {"reason", d.reason}}));

  msg::Utterance u;
  u.text = long_text;
  u.emotion = "calm";
  u.meta = {{"turn", 7}};
  CHECK(same(u.to_message(), {{"text", u.text}, {"emotion", u.emotion}, {"gesture", u.gesture}, {"meta", u.meta}}));

  msg::Record r;
  r.fields = {{"x", {1, 2, 3}}, {"y", "z"}};
  CHECK(same(r.to_message(), {{"fields", r.fields}}));
}

TEST_CASE("typed views read bodies given as JSON, and name the field a wrong value is in", "[sdk][body]") {
  Message m;
  m.type = "text";
  m.body = {{"text", "hello"}, {"confidence", 0.5}, {"lang", nullptr}, {"newer_field", {1, 2}}};
  const auto t = msg::Text::from_message(m);
  CHECK(t.text == "hello");
  CHECK(t.confidence == 0.5);
  CHECK(t.language.empty());  // nil counts as missing

  m.body = {{"text", "hello"}, {"confidence", "high"}};
  CHECK_THROWS_WITH(msg::Text::from_message(m), Contains("text message field 'confidence' is not a number: \"high\""));
  m.body = {{"confidence", 0.5}};
  CHECK_THROWS_WITH(msg::Text::from_message(m), Contains("text message body lacks 'text'"));
  m.body = json::array({1, 2});
  CHECK_THROWS_WITH(msg::Text::from_message(m), Contains("text message body is not a map: [1,2]"));

  m.type = "action";
  m.body = {{"action", "summarise"}, {"index", 2.0}, {"q_values", {1, 2.5}}};
  const auto a = msg::DialogueAction::from_message(m);
  CHECK(a.index == 2);  // a whole float from a writer without integers
  CHECK(a.q_values == std::vector<double>{1.0, 2.5});
  m.body = {{"action", "summarise"}, {"index", 2.5}};
  CHECK_THROWS_WITH(msg::DialogueAction::from_message(m), Contains("field 'index' is not an integer: 2.5"));
  m.body = {{"action", "summarise"}, {"index", 1LL << 40}};
  CHECK_THROWS_WITH(msg::DialogueAction::from_message(m), Contains("field 'index' is not a 32-bit integer"));
  m.body = {{"action", "summarise"}, {"q_values", {1, "x"}}};
  CHECK_THROWS_WITH(msg::DialogueAction::from_message(m), Contains("field 'q_values' is not an array of numbers"));

  m.type = "audio";
  m.body = {{"rate", 16000}, {"channels", 1}};
  CHECK_THROWS_WITH(msg::AudioChunk::from_message(m), Contains("audio message body lacks 'samples'"));
  m.body = {{"rate", 16000}, {"channels", 1}, {"samples", 0}};
  CHECK_THROWS_WITH(msg::AudioChunk::from_message(m), Contains("field 'samples' is not a blob reference"));
  // A blob reference with a key that is not a string (another writer's): skipped whole.
  const std::vector<std::uint8_t> odd_ref = {0x83, 0xa4, 'r',  'a',  't', 'e',  0xcd, 0x3e, 0x80, 0xa8, 'c', 'h', 'a',
                                             'n',  'n',  'e',  'l',  's', 0x01, 0xa7, 's',  'a',  'm',  'p', 'l', 'e',
                                             's',  0x82, 0x07, 0xa1, 'x', 0xa4, 'b',  'l',  'o',  'b',  0x00};
  m.body = Body::from_msgpack(odd_ref);
  m.blobs = {Blob::copy_of("abcd", 4)};
  CHECK(msg::AudioChunk::from_message(m).samples.size() == 1);
}

TEST_CASE("a body nested 256 levels deep is read, one level more is refused", "[sdk][body]") {
  // The check steps over scalars inside containers without a call; the limit must stay where
  // the reader's is, for a scalar, a string and a container at the innermost level.
  for (const json& innermost : {json(1), json("s"), json::object()}) {
    json at_limit = innermost;
    for (int i = 0; i < 256; ++i) at_limit = json::array({at_limit});
    const auto ok = json::to_msgpack(at_limit);
    CHECK(Body::from_msgpack(ok).json() == at_limit);
    const auto too_deep = json::to_msgpack(json::array({at_limit}));
    CHECK_THROWS_WITH(Body::from_msgpack(too_deep), Contains("nesting too deep"));
  }
}
