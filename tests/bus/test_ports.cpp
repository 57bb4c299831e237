// A participant's publishing side on real ZeroMQ sockets: what stays alive after publish()
// returns, and when the rest of a sent message is destroyed.
#include "bus/wire.hpp"
#include "bus_test_support.hpp"
#include "runtime/ports.hpp"

#include <catch2/catch.hpp>

#include <atomic>
#include <memory>

using namespace vita;
namespace rt = vita::core::rt;

TEST_CASE("publish releases the blobs at once and destroys the rest of a message at the next wait", "[bus][ports]") {
  zmq::context_t ctx(1);
  rt::Ports ports;
  ports.outputs.push_back(vita::bus_test::bound_output(ctx, "inproc://ports-test", false));
  zmq::socket_t sub(ctx, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "");
  sub.connect("inproc://ports-test");
  zmq::message_t subscription;  // the XPUB sees the subscription once it is in place
  REQUIRE(ports.outputs[0].pub.recv(subscription, zmq::recv_flags::none));
  const std::atomic<bool> give_up{false};

  auto message = [](const std::shared_ptr<const void>& keep_alive, std::size_t bytes) {
    Message m;
    m.type = "record";
    m.body = {{"fields", {{"n", 1}}}, {"payload", {{"blob", 0}}}};  // an edited JSON tree
    m.blobs.emplace_back(keep_alive, static_cast<const std::byte*>(keep_alive.get()), bytes);
    return m;
  };
  for (const std::size_t bytes : {std::size_t{64}, std::size_t{4096}}) {
    INFO(bytes << " byte blob");
    auto buffer = std::make_shared<std::vector<std::byte>>(bytes, std::byte{0x5a});
    std::shared_ptr<const void> owner(buffer, buffer->data());
    const long held_here = owner.use_count();  // this test's own two references
    ports.publish(ports.outputs[0], message(owner, bytes), give_up);
    // Small blobs are copied, large ones lent to ZeroMQ until the receiver drops them; the
    // retired message holds none of them.
    CHECK(ports.retired() == 1);
    std::vector<zmq::message_t> frames;
    zmq::pollitem_t item{sub.handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(5000));
    REQUIRE(core::wire::recv_frames(sub, frames));
    {
      const Message got = core::wire::decode_frames(frames);
      CHECK(got.header.source == "src/out");
      CHECK(got.body.json()["fields"]["n"] == 1);
      REQUIRE(got.blobs.size() == 1);
      CHECK(got.blobs[0].size() == bytes);
    }
    frames.clear();
    CHECK(owner.use_count() == held_here);
    ports.wait(std::chrono::milliseconds(0), nullptr);
    CHECK(ports.retired() == 0);
  }

  SECTION("a burst is bounded") {
    auto buffer = std::make_shared<std::vector<std::byte>>(8, std::byte{1});
    std::shared_ptr<const void> owner(buffer, buffer->data());
    const long held_here = owner.use_count();
    for (int i = 0; i < 40; ++i) ports.publish(ports.outputs[0], message(owner, 8), give_up);
    CHECK(ports.retired() >= 1);
    CHECK(ports.retired() <= rt::Ports::kMaxRetired);
    CHECK(owner.use_count() == held_here);  // copied (8 bytes), and none kept by the retired
  }
}
