// The envelope is language-neutral: Debian's python3 with nothing but msgpack reads what
// C++ encodes and writes what C++ decodes (script: tests/fixtures/python/vita_envelope.py).
#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <catch2/catch.hpp>
#include <vita_test/process.hpp>

#include <zmq.hpp>
#include <zmq_addon.hpp>

#include <sys/wait.h>
#include <unistd.h>
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <sstream>
#include <thread>

namespace fs = std::filesystem;
using namespace vita;
using nlohmann::json;

namespace {

// Debian's interpreter on purpose: the one on PATH may be a pyenv build without msgpack.
const std::string kPython = "/usr/bin/python3";
const fs::path kScript = fs::path(VITA_SOURCE_DIR) / "tests" / "fixtures" / "python" / "vita_envelope.py";

using Run = vita::test::CommandResult;
using vita::test::run_command;

void require_python_msgpack() {
  if (::access(kPython.c_str(), X_OK) != 0)
    FAIL(kPython << " not found: install python3 and python3-msgpack (the project's setup script does)");
  const Run r = run_command(kPython + " -c 'import msgpack' 2>&1");
  if (r.status != 0)
    FAIL(kPython << " cannot import msgpack: install python3-msgpack (apt-get install python3-msgpack; "
                    "the project's setup script installs it). Output: "
                 << r.out);
}

void require_python_zmq() {
  require_python_msgpack();
  const Run r = run_command(kPython + " -c 'import zmq' 2>&1");
  if (r.status != 0)
    FAIL(kPython << " cannot import zmq: install python3-zmq (apt-get install python3-zmq; "
                    "the project's setup script installs it). Output: "
                 << r.out);
}

class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    path_ =
        fs::temp_directory_path() / ("vita-interop-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

void write_file(const fs::path& p, const void* data, std::size_t size) {
  std::ofstream f(p, std::ios::binary);
  f.write(static_cast<const char*>(data), static_cast<std::streamsize>(size));
  REQUIRE(f.good());
}

std::vector<std::byte> read_file(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  REQUIRE(f.good());
  std::vector<char> chars((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::vector<std::byte> bytes(chars.size());
  std::memcpy(bytes.data(), chars.data(), chars.size());
  return bytes;
}

// One file per ZeroMQ part, as the script expects.
void write_message(const fs::path& dir, const std::string& name, const Message& m) {
  const EncodedMessage enc = encode(m);
  write_file(dir / (name + ".env"), enc.envelope.data(), enc.envelope.size());
  for (std::size_t i = 0; i < enc.blobs.size(); ++i)
    write_file(dir / (name + ".blob" + std::to_string(i)), enc.blobs[i].data(), enc.blobs[i].size());
}

Message read_message(const fs::path& dir, const std::string& name) {
  const auto envelope = read_file(dir / (name + ".env"));
  std::vector<Blob> blobs;
  for (int i = 0; fs::exists(dir / (name + ".blob" + std::to_string(i))); ++i)
    blobs.push_back(Blob::from_vector(read_file(dir / (name + ".blob" + std::to_string(i)))));
  return decode(envelope, std::move(blobs));
}

Header header(std::uint64_t seq, std::string src) {
  Header h;
  h.seq = seq;
  h.steady_ns = 7000000000 + static_cast<std::int64_t>(seq);
  h.wall_ns = 1765432100000000000 + static_cast<std::int64_t>(seq);
  h.source = std::move(src);
  return h;
}

}  // namespace

TEST_CASE("python with msgpack alone decodes C++ messages", "[sdk][interop]") {
  require_python_msgpack();
  TempDir dir;

  msg::AudioChunk audio;
  audio.header = header(1, "mic/audio");
  audio.rate = 16000;
  audio.channels = 1;
  audio.samples = {0.0f, 0.1f, -0.333f, 1.0f, -1.0f};
  write_message(dir.path(), "a_audio", audio.to_message());

  msg::VideoFrame video;
  video.header = header(2, "cam/frames");
  video.width = 3;
  video.height = 2;
  video.stride = 9;
  video.format = msg::PixelFormat::bgr8;
  std::vector<std::byte> px(18);
  for (std::size_t i = 0; i < px.size(); ++i) px[i] = static_cast<std::byte>(200 + i);
  video.pixels = Blob::from_vector(px);
  write_message(dir.path(), "b_video", video.to_message());

  msg::Text text;
  text.header = header(3, "asr/text");
  text.text = "I slept badly — again.";
  text.confidence = 0.8125;
  text.is_final = false;
  text.language = "en";
  text.start_ns = 11;
  text.end_ns = 22;
  write_message(dir.path(), "c_text", text.to_message());

  msg::FeatureVector features;
  features.header = header(4, "prosody/features");
  features.names = {"pitch", "energy"};
  features.values.resize(2);
  features.values << 123.456, -1e-12;
  write_message(dir.path(), "d_features", features.to_message());

  msg::Event event;
  event.header = header(5, "mood/events");
  event.label = "low_mood";
  event.probability = 0.625;
  event.data = {{"valence", -0.5}, {"cues", {"sigh"}}};
  write_message(dir.path(), "e_event", event.to_message());

  msg::DialogueAction action;
  action.header = header(6, "policy/action");
  action.action = "summarise";
  action.index = 0;
  action.q_values = {0.5, 0.25};
  action.reason = "end of topic";
  write_message(dir.path(), "f_action", action.to_message());

  const Run r = run_command(kPython + " " + kScript.string() + " decode " + dir.path().string() + " 2>&1");
  INFO(r.out);
  REQUIRE(r.status == 0);

  std::map<std::string, json> got;
  std::istringstream lines(r.out);
  for (std::string line; std::getline(lines, line);) {
    const json j = json::parse(line);
    got[j.at("name").get<std::string>()] = j;
  }
  REQUIRE(got.size() == 6);

  for (const auto& [name, j] : got) {
    CHECK(j.at("v") == 1);
    CHECK(j.at("t_steady") == 7000000000 + j.at("seq").get<std::int64_t>());
    CHECK(j.at("t_wall") == 1765432100000000000 + j.at("seq").get<std::int64_t>());
  }

  const json& a = got.at("a_audio");
  CHECK(a.at("type") == "audio");
  CHECK(a.at("seq") == 1);
  CHECK(a.at("src") == "mic/audio");
  CHECK(a.at("body").at("rate") == 16000);
  CHECK(a.at("body").at("frames") == 5);
  CHECK(a.at("blob_sizes") == json({20}));
  const auto samples = a.at("payload").at("samples").get<std::vector<double>>();
  REQUIRE(samples.size() == audio.samples.size());
  for (std::size_t i = 0; i < samples.size(); ++i) CHECK(samples[i] == static_cast<double>(audio.samples[i]));

  const json& v = got.at("b_video");
  CHECK(v.at("body").at("format") == "bgr8");
  CHECK(v.at("body").at("stride") == 9);
  CHECK(v.at("payload").at("pixel_bytes") == 18);
  CHECK(v.at("payload").at("pixel_sum") == 18 * 200 + 17 * 18 / 2);
  CHECK(v.at("payload").at("first_pixels") == json({200, 201, 202, 203, 204, 205}));

  const json& t = got.at("c_text");
  CHECK(t.at("body").at("text") == "I slept badly — again.");
  CHECK(t.at("body").at("confidence") == 0.8125);
  CHECK(t.at("body").at("final") == false);
  CHECK(t.at("body").at("lang") == "en");
  CHECK(t.at("body").at("end_ns") == 22);
  CHECK(t.at("blob_sizes") == json::array());

  const json& f = got.at("d_features");
  CHECK(f.at("body").at("names") == json({"pitch", "energy"}));
  CHECK(f.at("payload").at("values") == json({123.456, -1e-12}));

  const json& e = got.at("e_event");
  CHECK(e.at("body").at("label") == "low_mood");
  CHECK(e.at("body").at("probability") == 0.625);
  CHECK(e.at("body").at("data") == event.data);

  const json& act = got.at("f_action");
  CHECK(act.at("body").at("action") == "summarise");
  CHECK(act.at("body").at("q_values") == json({0.5, 0.25}));
  CHECK(act.at("body").at("forced") == false);
}

TEST_CASE("C++ decodes messages that python wrote with msgpack alone", "[sdk][interop]") {
  require_python_msgpack();
  TempDir dir;
  const Run r = run_command(kPython + " " + kScript.string() + " encode " + dir.path().string() + " 2>&1");
  INFO(r.out);
  REQUIRE(r.status == 0);

  const auto text = msg::Text::from_message(read_message(dir.path(), "text"));
  CHECK(text.header.seq == 1);
  CHECK(text.header.steady_ns == 5000000001);
  CHECK(text.header.wall_ns == 1765000000000000001);
  CHECK(text.header.source == "py_asr/text");
  CHECK(text.text == "Mir geht's gut, danke 🙂");
  CHECK(text.confidence == 0.5);
  CHECK(text.is_final);
  CHECK(text.language == "de");
  CHECK(text.start_ns == 100);
  CHECK(text.end_ns == 2000000000);

  const auto event = msg::Event::from_message(read_message(dir.path(), "event"));
  CHECK(event.label == "laughter");
  CHECK(event.probability == 0.25);
  CHECK(event.data == json({{"count", 3}, {"tags", {"a", "b"}}}));

  const auto audio = msg::AudioChunk::from_message(read_message(dir.path(), "audio"));
  CHECK(audio.header.source == "py_mic/audio");
  CHECK(audio.rate == 16000);
  CHECK(audio.channels == 2);
  CHECK(audio.frames() == 3);
  CHECK(audio.samples == std::vector<float>{0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 0.25f});

  const auto features = msg::FeatureVector::from_message(read_message(dir.path(), "features"));
  CHECK(features.names == std::vector<std::string>{"pitch", "energy", "tiny"});
  REQUIRE(features.values.size() == 3);
  CHECK(features.values[0] == 1.5);
  CHECK(features.values[1] == -2.25);
  CHECK(features.values[2] == 1e-300);

  const auto record = msg::Record::from_message(read_message(dir.path(), "record"));
  CHECK(record.header.seq == 5);
  CHECK(record.fields.at("big").get<std::int64_t>() == 9007199254740993LL);
  CHECK(record.fields.at("neg") == -7);
  CHECK(record.fields.at("none").is_null());
  CHECK(record.fields.at("nested") == json({{"list", {1, "x", false}}}));
}

TEST_CASE("C++ and python exchange messages over real ZeroMQ sockets", "[sdk][interop]") {
  require_python_zmq();
  TempDir dir;
  zmq::context_t zctx;
  // `timeout` so that a lost message fails the test instead of hanging it.
  const std::string script = "timeout 30 " + kPython + " " + kScript.string();

  SECTION("C++ publishes, python subscribes") {
    const std::string address = "ipc://" + (dir.path() / "c2py").string();
    zmq::socket_t pub(zctx, zmq::socket_type::xpub);
    pub.set(zmq::sockopt::linger, 0);
    pub.bind(address);
    Run r;
    std::thread python([&] { r = run_command(script + " sub " + address + " 3 2>&1"); });
    // XPUB shows the subscription, after which nothing sent is lost.
    zmq::pollitem_t item{pub.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(20000));
    const bool subscribed = (item.revents & ZMQ_POLLIN) != 0;
    if (subscribed) {
      zmq::message_t subscription;
      (void)pub.recv(subscription, zmq::recv_flags::none);

      msg::AudioChunk audio;
      audio.header = header(1, "mic/audio");
      audio.samples = {0.25f, -0.75f, 0.125f};
      msg::Text text;
      text.header = header(2, "asr/text");
      text.text = "über den Wolken";
      text.language = "de";
      msg::FeatureVector features;
      features.header = header(3, "prosody/features");
      features.names = {"f0"};
      features.values.resize(1);
      features.values << 211.5;
      for (const Message& m : {audio.to_message(), text.to_message(), features.to_message()}) {
        const EncodedMessage enc = encode(m);
        const bool more = !enc.blobs.empty();
        pub.send(zmq::buffer(enc.envelope), more ? zmq::send_flags::sndmore : zmq::send_flags::none);
        for (std::size_t i = 0; i < enc.blobs.size(); ++i)
          pub.send(zmq::const_buffer(enc.blobs[i].data(), enc.blobs[i].size()),
                   i + 1 < enc.blobs.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
      }
    }
    python.join();
    INFO(r.out);
    REQUIRE(subscribed);
    REQUIRE(r.status == 0);
    std::map<std::string, json> got;
    std::istringstream lines(r.out);
    for (std::string line; std::getline(lines, line);) {
      const json j = json::parse(line);
      got[j.at("src").get<std::string>()] = j;
    }
    REQUIRE(got.size() == 3);
    CHECK(got.at("mic/audio").at("payload").at("samples") == json({0.25, -0.75, 0.125}));
    CHECK(got.at("mic/audio").at("blob_sizes") == json({12}));
    CHECK(got.at("asr/text").at("body").at("text") == "über den Wolken");
    CHECK(got.at("asr/text").at("seq") == 2);
    CHECK(got.at("prosody/features").at("payload").at("values") == json({211.5}));
  }

  SECTION("python publishes, C++ subscribes") {
    const std::string address = "ipc://" + (dir.path() / "py2c").string();
    zmq::socket_t sub(zctx, zmq::socket_type::sub);
    sub.set(zmq::sockopt::linger, 0);
    sub.set(zmq::sockopt::subscribe, "");
    sub.set(zmq::sockopt::rcvtimeo, 20000);
    sub.bind(address);
    Run r;
    std::thread python([&] { r = run_command(script + " pub " + address + " 2>&1"); });
    std::map<std::string, Message> got;
    std::string error;
    try {
      while (got.size() < 5) {
        std::vector<zmq::message_t> parts;
        if (!zmq::recv_multipart(sub, std::back_inserter(parts))) {
          error = "no message from python within 20 s";
          break;
        }
        std::vector<Blob> blobs;
        for (std::size_t i = 1; i < parts.size(); ++i) blobs.push_back(Blob::copy_of(parts[i].data(), parts[i].size()));
        Message m =
            decode(std::span(static_cast<const std::byte*>(parts[0].data()), parts[0].size()), std::move(blobs));
        got[m.type] = std::move(m);
      }
    } catch (const std::exception& e) {
      error = e.what();
    }
    python.join();
    INFO(r.out);
    REQUIRE(error.empty());
    REQUIRE(r.status == 0);
    CHECK(msg::Text::from_message(got.at("text")).text == "Mir geht's gut, danke 🙂");
    CHECK(msg::Event::from_message(got.at("event")).data.at("tags") == json({"a", "b"}));
    const auto audio = msg::AudioChunk::from_message(got.at("audio"));
    CHECK(audio.channels == 2);
    CHECK(audio.samples == std::vector<float>{0.0f, 0.5f, -0.5f, 1.0f, -1.0f, 0.25f});
    const auto features = msg::FeatureVector::from_message(got.at("features"));
    REQUIRE(features.values.size() == 3);
    CHECK(features.values[2] == 1e-300);
    CHECK(msg::Record::from_message(got.at("record")).fields.at("big").get<std::int64_t>() == 9007199254740993LL);
    CHECK(got.at("record").header.source == "py_logger/out");
  }
}
