// A bounded fuzz run of what reads bytes from the bus: the envelope (vita::decode, through
// the frames a socket delivers), the body (Body::from_msgpack, Body::json) and every typed
// view's from_message. Inputs are valid messages of every type the SDK defines, mutated
// byte-wise (vita_test/fuzz.hpp), nested 100,000 deep, and given headers that declare 4 GB.
// The property: each decoder returns or throws the SDK's errors (std::runtime_error from
// decode, std::invalid_argument from the body and the views), and no single allocation is
// larger than the input could justify. The seed (15 unless VITA_FUZZ_SEED gives
// another) and the count (VITA_FUZZ_ITERATIONS, 300,000) are printed. Run it once under VITA_SANITIZE=ON
// for what a crash-free run cannot show (reads out of bounds).
#include "bus/wire.hpp"

#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <vita_test/fuzz.hpp>

#include <catch2/catch.hpp>

#include <zmq.hpp>

#include <atomic>
#include <climits>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <new>

using namespace vita;
namespace fuzz = vita::test::fuzz;
using fuzz::Bytes;

// ---- The largest single allocation while a decoder runs ----------------------------------
//
// Replaces the global operator new of this test program: while `g_watch` is set (on this
// thread), the largest request is noted. A reader that allocates from a declared length it
// has not checked against the bytes left shows up here even when the allocation succeeds.
namespace {
thread_local bool g_watch = false;
thread_local std::size_t g_largest = 0;

void* allocate(std::size_t size) {
  if (g_watch && size > g_largest) g_largest = size;
  if (void* p = std::malloc(size ? size : 1)) return p;
  throw std::bad_alloc();
}
}  // namespace

void* operator new(std::size_t size) { return allocate(size); }
void* operator new[](std::size_t size) { return allocate(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  try {
    return allocate(size);
  } catch (...) {
    return nullptr;
  }
}
void* operator new[](std::size_t size, const std::nothrow_t& tag) noexcept { return operator new(size, tag); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace {

const std::filesystem::path kRegressions = std::filesystem::path(VITA_SOURCE_DIR) / "tests/fixtures/fuzz/bus";

// ---- The fuzz input: the frames of one bus message, in one byte string ---------------------
//
// Byte 0: the number of blob frames (mod 4); then each blob's size (16 bits, little endian);
// then the envelope. Mutations change the blob count and sizes as they change the envelope.
struct Frames {
  std::vector<std::size_t> blob_sizes;
  std::span<const std::uint8_t> envelope;
};

Frames split(const Bytes& input) {
  Frames f;
  if (input.empty()) return f;
  const std::size_t blobs = input[0] % 4;
  std::size_t at = 1;
  for (std::size_t i = 0; i < blobs && at + 2 <= input.size(); ++i, at += 2)
    f.blob_sizes.push_back(input[at] | (static_cast<std::size_t>(input[at + 1]) << 8));
  f.envelope = std::span<const std::uint8_t>(input).subspan(std::min(at, input.size()));
  return f;
}

Bytes join(const Message& m) {
  Bytes input{static_cast<std::uint8_t>(m.blobs.size())};
  for (const Blob& b : m.blobs) {
    REQUIRE(b.size() < 65536);
    input.push_back(static_cast<std::uint8_t>(b.size()));
    input.push_back(static_cast<std::uint8_t>(b.size() >> 8));
  }
  std::vector<std::uint8_t> envelope;
  encode_envelope(m, envelope);
  input.insert(input.end(), envelope.begin(), envelope.end());
  return input;
}

// Valid messages of every type the SDK defines, with their blobs, the end-of-stream marker,
// and a body written from a JSON tree (nlohmann's number forms).
std::vector<Bytes> seeds() {
  const Header h{42, 123456789, 987654321, "node/port"};
  std::vector<Message> m;
  {
    msg::AudioChunk a;
    a.header = h;
    a.samples = {0.0f, 0.5f, -0.5f, 1.0f};
    m.push_back(a.to_message());
  }
  {
    msg::VideoFrame v;
    v.header = h;
    v.width = 4;
    v.height = 2;
    v.stride = 12;
    v.format = msg::PixelFormat::rgb8;
    v.pixels = Blob::from_vector(std::vector<std::byte>(24, std::byte{7}));
    m.push_back(v.to_message());
  }
  {
    msg::Text t;
    t.header = h;
    t.text = "I went for a walk";
    t.language = "en";
    t.start_ns = 10;
    t.end_ns = 20;
    m.push_back(t.to_message());
  }
  {
    msg::FeatureVector f;
    f.header = h;
    f.names = {"a", "b", "c"};
    f.values = Eigen::VectorXd::LinSpaced(3, 0.0, 1.0);
    m.push_back(f.to_message());
  }
  {
    msg::Event e;
    e.header = h;
    e.label = "smile";
    e.probability = 0.75;
    e.data = {{"box", {1, 2, 3, 4}}, {"nested", {{"deep", {true, nullptr, -5, 1.5}}}}};
    m.push_back(e.to_message());
  }
  {
    msg::DialogueAction a;
    a.header = h;
    a.action = "follow_up";
    a.index = 1;
    a.q_values = {0.1, 0.2, 0.3};
    a.reason = "policy";
    m.push_back(a.to_message());
  }
  {
    msg::Utterance u;
    u.header = h;
    u.text = "Tell me more.";
    u.emotion = "happy";
    u.gesture = "nod";
    u.meta = {{"kind", "follow_up"}, {"turn", 3}};
    m.push_back(u.to_message());
  }
  {
    msg::Record r;
    r.header = h;
    r.fields = {{"text", "hello"}, {"n", 1}, {"list", {1, "two", 3.5}}};
    m.push_back(r.to_message());
  }
  {
    Message eos;
    eos.type = core::wire::kEndOfStream;
    eos.header = h;
    m.push_back(eos);
  }
  {
    Message tree;  // a body from a JSON tree, with a binary value and a big integer
    tree.type = "record";
    tree.header = h;
    tree.body = nlohmann::json{{"fields", {{"bin", nlohmann::json::binary({1, 2, 3})}, {"big", 1ull << 63}}}};
    m.push_back(tree);
  }
  std::vector<Bytes> out;
  for (const auto& message : m) out.push_back(join(message));
  return out;
}

// ---- MessagePack-aware mutations: deep nesting and huge declared lengths -----------------

// A header that claims far more than any input holds: 4 GB strings, binaries, arrays and
// maps, and their 64 KB forms.
Bytes huge_header(std::mt19937_64& rng) {
  static const Bytes forms[] = {
      {0xdb, 0xff, 0xff, 0xff, 0xff},
      {0xc6, 0xff, 0xff, 0xff, 0xff},
      {0xdd, 0xff, 0xff, 0xff, 0xff},
      {0xdf, 0xff, 0xff, 0xff, 0xff},
      {0xdd, 0x7f, 0xff, 0xff, 0xff},
      {0xdf, 0x80, 0x00, 0x00, 0x00},
      {0xda, 0xff, 0xff},
      {0xc5, 0xff, 0xff},
      {0xdc, 0xff, 0xff},
      {0xde, 0xff, 0xff},
      {0xc9, 0xff, 0xff, 0xff, 0xff, 0x01},
      {0xd9, 0xff},
  };
  return forms[rng() % std::size(forms)];
}

// `depth` arrays (or maps keyed "a") nested inside each other around one integer.
Bytes nested(std::size_t depth, bool maps) {
  Bytes b;
  b.reserve(depth * 3 + 1);
  for (std::size_t i = 0; i < depth; ++i) {
    if (maps) b.insert(b.end(), {0x81, 0xa1, 'a'});
    else b.push_back(0x91);
  }
  b.push_back(0x01);
  return b;
}

// Puts `value` where a value of the envelope starts: at a random offset, replacing the
// rest (the body is last), or in place of a range.
void implant(Bytes& input, const Bytes& value, std::mt19937_64& rng) {
  const std::size_t at = input.empty() ? 0 : rng() % input.size();
  if (rng() % 2) {
    input.resize(at);
    input.insert(input.end(), value.begin(), value.end());
  } else {
    const std::size_t cut = std::min<std::size_t>(input.size() - at, rng() % 8);
    input.erase(input.begin() + static_cast<std::ptrdiff_t>(at), input.begin() + static_cast<std::ptrdiff_t>(at + cut));
    input.insert(input.begin() + static_cast<std::ptrdiff_t>(at), value.begin(), value.end());
  }
}

// ---- The property -------------------------------------------------------------------------

struct Outcome {
  bool ok = true;
  std::string what;
};

// An allocation beyond this, for an input of `bytes`, came from a declared length: a JSON
// tree of the input takes a few dozen bytes per input byte at most.
std::size_t allocation_limit(std::size_t bytes) { return 64 * bytes + (64 << 10); }

template <typename Decode>
void expect_sdk_errors(Outcome& out, const char* decoder, Decode&& decode) {
  if (!out.ok) return;
  try {
    decode();
  } catch (const std::runtime_error&) {
  } catch (const std::invalid_argument&) {
  } catch (const std::exception& e) {
    out = {false, std::string(decoder) + " threw " + typeid(e).name() + ": " + e.what()};
  } catch (...) {
    out = {false, std::string(decoder) + " threw something that is not a std::exception"};
  }
}

// What a view that accepts a message promises its reader, beyond not crashing.
void check_promises(Outcome& out, const msg::VideoFrame& v) {
  const std::int64_t row = static_cast<std::int64_t>(v.width) * msg::bytes_per_pixel(v.format);
  if (v.width < 0 || v.height < 0 || v.stride < row ||
      v.pixels.size() < static_cast<std::uint64_t>(v.stride) * static_cast<std::uint64_t>(v.height))
    out = {false, "a video frame of " + std::to_string(v.width) + "x" + std::to_string(v.height) + ", stride " +
                      std::to_string(v.stride) + " was accepted with " + std::to_string(v.pixels.size()) +
                      " bytes of pixels"};
}
template <typename View>
void check_promises(Outcome&, const View&) {}

template <typename View>
void read_as(Outcome& out, const Message& m) {
  Message typed = m;
  typed.type = View::type_name;
  std::optional<View> view;
  expect_sdk_errors(out, View::type_name, [&] { view = View::from_message(typed); });
  if (out.ok && view) check_promises(out, *view);
}

Outcome try_input(const Bytes& input) {
  Outcome out;
  const Frames f = split(input);
  g_largest = 0;
  g_watch = true;
  // The frames as a socket delivers them, decoded as the bus does (wire::decode_frames).
  std::vector<zmq::message_t> frames;
  frames.emplace_back(f.envelope.data(), f.envelope.size());
  for (std::size_t i = 0; i < f.blob_sizes.size(); ++i) {
    zmq::message_t blob(f.blob_sizes[i]);
    if (blob.size()) std::memset(blob.data(), static_cast<int>(i * 37 + 1), blob.size());
    frames.push_back(std::move(blob));
  }
  std::optional<Message> decoded;
  expect_sdk_errors(out, "decode", [&] { decoded = core::wire::decode_frames(frames); });
  // The envelope's bytes as a body, as a node's own reader would meet them.
  expect_sdk_errors(out, "Body::from_msgpack", [&] { (void)Body::from_msgpack(f.envelope).json(); });
  if (decoded) {
    expect_sdk_errors(out, "Body::json", [&] { (void)decoded->body.json(); });
    read_as<msg::AudioChunk>(out, *decoded);
    read_as<msg::VideoFrame>(out, *decoded);
    read_as<msg::Text>(out, *decoded);
    read_as<msg::FeatureVector>(out, *decoded);
    read_as<msg::Event>(out, *decoded);
    read_as<msg::DialogueAction>(out, *decoded);
    read_as<msg::Utterance>(out, *decoded);
    read_as<msg::Record>(out, *decoded);
  }
  g_watch = false;
  // The blob frames themselves are allocated from sizes the input gives (at most 64 KB
  // each, as a socket would deliver them): they are not the decoder's.
  std::size_t frame_bytes = 0;
  for (std::size_t s : f.blob_sizes) frame_bytes += s;
  if (out.ok && g_largest > allocation_limit(input.size() + frame_bytes))
    out = {false, "an allocation of " + std::to_string(g_largest) + " bytes for an input of " +
                      std::to_string(input.size()) + " bytes"};
  return out;
}

}  // namespace

TEST_CASE("a video frame whose row size overflows an int is refused", "[bus][fuzz]") {
  // width x 4 bytes is 2^32: in 32-bit arithmetic 0, which any stride and blob would pass.
  for (const int width : {1 << 30, INT32_MAX}) {
    msg::VideoFrame v;
    v.width = width;
    v.height = 1;
    v.stride = 0;
    v.format = msg::PixelFormat::bgra8;
    v.pixels = Blob::from_vector(std::vector<std::byte>(16));
    Message m = v.to_message();
    INFO("width " << width);
    CHECK_THROWS_AS(msg::VideoFrame::from_message(m), std::invalid_argument);
  }
  msg::VideoFrame negative;
  negative.width = -4;
  negative.height = 0;
  negative.stride = -16;
  negative.pixels = Blob::from_vector(std::vector<std::byte>(16));
  CHECK_THROWS_AS(msg::VideoFrame::from_message(negative.to_message()), std::invalid_argument);
}

TEST_CASE("the bus's decoders return or throw their errors on any input", "[bus][fuzz]") {
  fuzz::CrashKeeper keeper(kRegressions);
  // Inputs that once failed come first.
  std::vector<Bytes> kept;
  for (const auto& file : fuzz::kept(kRegressions, "crash-")) kept.push_back(fuzz::read_bytes(file));
  for (const Bytes& input : kept) {
    keeper.set(input);
    const Outcome o = try_input(input);
    INFO("regression input of " << input.size() << " bytes: " << o.what);
    CHECK(o.ok);
  }

  const std::vector<Bytes> valid = seeds();
  for (const Bytes& input : valid) {
    const Outcome o = try_input(input);
    INFO(o.what);
    REQUIRE(o.ok);
  }
  // Deep nesting, as the body and as the envelope itself.
  for (const bool maps : {false, true}) {
    Message empty;
    empty.type = "record";
    Bytes deep = join(empty);
    REQUIRE(deep.back() == 0x80);  // an empty body is written as an empty map, last
    deep.pop_back();
    const Bytes value = nested(100'000, maps);
    deep.insert(deep.end(), value.begin(), value.end());
    Bytes bare{0};
    bare.insert(bare.end(), value.begin(), value.end());
    for (const Bytes& input : {deep, bare}) {
      keeper.set(input);
      const Outcome o = try_input(input);
      INFO((maps ? "maps" : "arrays") << " nested 100,000 deep: " << o.what);
      CHECK(o.ok);
    }
  }

  const std::uint64_t seed = fuzz::seed(15);
  const std::size_t runs = fuzz::iterations(300'000);
  std::cerr << "fuzz bus decoders: seed " << seed << ", " << runs << " inputs (VITA_FUZZ_SEED and "
            << "VITA_FUZZ_ITERATIONS change them)\n";
  fuzz::Rng rng(seed);
  std::size_t tried = 0, failed = 0;
  Bytes input;
  while (tried < runs) {
    input = valid[rng() % valid.size()];
    for (std::size_t k = 1 + rng() % 4; k > 0; --k) {
      switch (rng() % 8) {
        case 0: implant(input, huge_header(rng), rng); break;
        case 1: implant(input, nested(1 + rng() % 400, rng() % 2), rng); break;
        default: fuzz::mutate(input, rng, valid[rng() % valid.size()]);
      }
    }
    keeper.set(input);
    const Outcome o = try_input(input);
    ++tried;
    if (!o.ok && failed++ < 5) {
      const auto kept_as = keeper.keep(input);
      FAIL_CHECK(o.what << " (input kept as " << kept_as.string() << ")");
    }
  }
  std::cerr << "fuzz bus decoders: " << tried << " inputs, " << failed << " failed\n";
  CHECK(failed == 0);
}
