// A malformed envelope or body is refused with a message saying what is wrong.
#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>

#include <algorithm>
#include <iterator>

using namespace vita;
using Catch::Matchers::Contains;
using nlohmann::json;

namespace {

json good_envelope() {
  return {{"v", 1},
          {"type", "text"},
          {"seq", 1},
          {"t_steady", 10},
          {"t_wall", 20},
          {"src", "asr/text"},
          {"body", {{"text", "hello"}}},
          {"blobs", 0}};
}

Message decode_json(const json& e, std::vector<Blob> blobs = {}) {
  const auto bytes = json::to_msgpack(e);
  return decode(std::as_bytes(std::span(bytes)), std::move(blobs));
}

}  // namespace

TEST_CASE("a good hand-made envelope decodes", "[sdk][codec]") {
  const Message m = decode_json(good_envelope());
  CHECK(msg::Text::from_message(m).text == "hello");
  CHECK(m.header.source == "asr/text");
}

TEST_CASE("malformed envelopes give clear errors", "[sdk][codec]") {
  SECTION("another envelope version") {
    json e = good_envelope();
    e["v"] = 2;
    CHECK_THROWS_WITH(decode_json(e), Contains("envelope version 2 is not 1"));
    e["v"] = "1";
    CHECK_THROWS_WITH(decode_json(e), Contains("envelope version \"1\" is not 1"));
  }
  SECTION("blob count differs from the parts that arrived") {
    json e = good_envelope();
    e["blobs"] = 2;
    CHECK_THROWS_WITH(decode_json(e, {Blob::copy_of("x", 1)}), Contains("announces 2 blobs, 1 arrived"));
    e["blobs"] = 0;
    CHECK_THROWS_WITH(decode_json(e, {Blob::copy_of("x", 1)}), Contains("announces 0 blobs, 1 arrived"));
  }
  SECTION("not MessagePack at all") {
    const std::string text = "{\"v\":1}";  // JSON text is not MessagePack
    CHECK_THROWS_WITH(decode(std::as_bytes(std::span(text.data(), text.size())), {}), Contains("not MessagePack"));
    const std::vector<std::byte> truncated(json::to_msgpack(good_envelope()).size() / 2, std::byte{0x81});
    CHECK_THROWS_AS(decode(truncated, {}), std::runtime_error);
    CHECK_THROWS_WITH(decode({}, {}), Contains("not MessagePack"));
  }
  SECTION("MessagePack but not a map") { CHECK_THROWS_WITH(decode_json(json::array({1, 2})), Contains("not a map")); }
  SECTION("a required field is missing") {
    for (const char* key : {"v", "type", "seq", "t_steady", "t_wall", "src", "body", "blobs"}) {
      json e = good_envelope();
      e.erase(key);
      CHECK_THROWS_WITH(decode_json(e), Contains(std::string("lacks '") + key + "'"));
    }
  }
  SECTION("a field has the wrong type") {
    json e = good_envelope();
    e["seq"] = "one";
    CHECK_THROWS_WITH(decode_json(e), Contains("wrong type"));
  }
}

TEST_CASE("typed views refuse bodies that do not fit", "[sdk][codec]") {
  SECTION("another type") {
    Message m = decode_json(good_envelope());
    CHECK_THROWS_WITH(msg::AudioChunk::from_message(m), Contains("expected a 'audio' message, got 'text'"));
  }
  SECTION("a blob reference to a part that is not there") {
    json e = good_envelope();
    e["type"] = "audio";
    e["body"] = {{"rate", 16000}, {"channels", 1}, {"format", "f32le"}, {"samples", {{"blob", 3}}}};
    e["blobs"] = 1;
    CHECK_THROWS_WITH(msg::AudioChunk::from_message(decode_json(e, {Blob::copy_of("abcd", 4)})),
                      Contains("missing blob 3"));
  }
  SECTION("audio in another sample format") {
    json e = good_envelope();
    e["type"] = "audio";
    e["body"] = {{"rate", 16000}, {"channels", 1}, {"format", "s16le"}, {"samples", {{"blob", 0}}}};
    e["blobs"] = 1;
    CHECK_THROWS_WITH(msg::AudioChunk::from_message(decode_json(e, {Blob::copy_of("abcd", 4)})), Contains("not f32le"));
  }
  SECTION("a video blob smaller than its geometry") {
    json e = good_envelope();
    e["type"] = "video";
    e["body"] = {{"width", 4}, {"height", 4}, {"stride", 12}, {"format", "rgb8"}, {"pixels", {{"blob", 0}}}};
    e["blobs"] = 1;
    CHECK_THROWS_WITH(msg::VideoFrame::from_message(decode_json(e, {Blob::copy_of("abcd", 4)})),
                      Contains("do not cover"));
    e["body"]["format"] = "yuv420";
    CHECK_THROWS_WITH(msg::VideoFrame::from_message(decode_json(e, {Blob::copy_of("abcd", 4)})),
                      Contains("unknown pixel format 'yuv420'"));
  }
  SECTION("features blob not a whole number of float64") {
    json e = good_envelope();
    e["type"] = "features";
    e["body"] = {{"names", json::array()}, {"values", {{"blob", 0}}}};
    e["blobs"] = 1;
    CHECK_THROWS_WITH(msg::FeatureVector::from_message(decode_json(e, {Blob::copy_of("abcde", 5)})),
                      Contains("multiple of 8"));
  }
}

TEST_CASE("an envelope in the writer's own layout that is wrong gets the same errors", "[sdk][codec]") {
  // decode reads its own writer's layout by position and hands anything unexpected to the
  // general reader, which names the fault: a damaged envelope must never decode by accident.
  Message m;
  m.type = "text";
  m.header = {7, 10, 20, "asr/text"};
  m.body = {{"text", "hello"}};
  m.blobs.push_back(Blob::copy_of("x", 1));
  std::vector<std::uint8_t> good;
  encode_envelope(m, good);
  auto decode_bytes = [](const std::vector<std::uint8_t>& bytes, std::vector<Blob> blobs) {
    return decode(std::as_bytes(std::span(bytes)), std::move(blobs));
  };
  const Message back = decode_bytes(good, {Blob::copy_of("x", 1)});
  CHECK(back.header.seq == 7);
  CHECK(msg::Text::from_message(back).text == "hello");

  SECTION("every truncation is refused") {
    for (std::size_t n = 0; n < good.size(); ++n) {
      INFO("first " << n << " bytes");
      CHECK_THROWS_AS(decode_bytes({good.begin(), good.begin() + static_cast<long>(n)}, {Blob::copy_of("x", 1)}),
                      std::runtime_error);
    }
  }
  SECTION("a byte after the body") {
    auto longer = good;
    longer.push_back(0xc0);
    CHECK_THROWS_WITH(decode_bytes(longer, {Blob::copy_of("x", 1)}), Contains("trailing bytes"));
  }
  SECTION("another version") {
    auto other = good;
    other[3] = 2;  // 0x88, "v", then the version
    CHECK_THROWS_WITH(decode_bytes(other, {Blob::copy_of("x", 1)}), Contains("envelope version 2 is not 1"));
  }
  SECTION("blob count differs from the parts that arrived") {
    CHECK_THROWS_WITH(decode_bytes(good, {}), Contains("announces 1 blobs, 0 arrived"));
  }
  SECTION("a negative sequence number") {
    Message negative = m;
    std::vector<std::uint8_t> bytes;
    encode_envelope(negative, bytes);
    // seq 7 is the fixint after "seq"; 0xff is the fixint -1.
    const std::uint8_t seq_key[] = {0xa3, 's', 'e', 'q', 0x07};
    auto at = std::search(bytes.begin(), bytes.end(), std::begin(seq_key), std::end(seq_key));
    REQUIRE(at != bytes.end());
    *(at + 4) = 0xff;
    CHECK_THROWS_WITH(decode_bytes(bytes, {Blob::copy_of("x", 1)}), Contains("'seq' has the wrong type"));
  }
  SECTION("a body that is not readable") {
    auto bad = good;
    const std::uint8_t body_key[] = {0xa4, 'b', 'o', 'd', 'y', 0x81};
    auto at = std::search(bad.begin(), bad.end(), std::begin(body_key), std::end(body_key));
    REQUIRE(at != bad.end());
    *(at + 5) = 0xc1;  // the body's map header becomes a byte MessagePack never uses
    CHECK_THROWS_WITH(decode_bytes(bad, {Blob::copy_of("x", 1)}), Contains("not MessagePack"));
  }
}
