// In one process (inproc) a stream's message crosses as one frame that owns the Message
// itself: no envelope is written or read. What each subscriber gets, and who keeps what alive.
#include "bus/wire.hpp"
#include "bus_test_support.hpp"
#include "runtime/ports.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <memory>

using namespace vita;
namespace wire = vita::core::wire;
namespace rt = vita::core::rt;
using vita::bus_test::with_blob;

namespace {

// A PUB and two SUBs on one inproc address, subscriptions in place.
struct TwoSubscribers {
  zmq::context_t ctx{1};
  zmq::socket_t pub{ctx, zmq::socket_type::xpub};
  zmq::socket_t sub[2] = {{ctx, zmq::socket_type::sub}, {ctx, zmq::socket_type::sub}};
  TwoSubscribers() {
    pub.set(zmq::sockopt::xpub_verbose, 1);
    pub.bind("inproc://in-process-test");
    for (auto& s : sub) {
      s.set(zmq::sockopt::subscribe, "");
      s.connect("inproc://in-process-test");
      zmq::message_t subscription;
      REQUIRE(pub.recv(subscription, zmq::recv_flags::none));
    }
  }
  std::vector<zmq::message_t> receive(int i) {
    std::vector<zmq::message_t> frames;
    zmq::pollitem_t item{sub[i].handle(), 0, ZMQ_POLLIN, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(5000));
    REQUIRE(wire::recv_frames(sub[i], frames));
    return frames;
  }
};

}  // namespace

TEST_CASE("in one process every subscriber gets the whole message from one frame", "[bus][in_process]") {
  TwoSubscribers bus;
  Message m = with_blob(64);
  m.body.edit()["fields"]["n"] = 2;  // an edit the receivers must see
  auto frame = wire::in_process_frame(std::move(m));
  REQUIRE(bus.pub.send(frame, zmq::send_flags::none));
  for (int i = 0; i < 2; ++i) {
    INFO("subscriber " << i);
    auto frames = bus.receive(i);
    REQUIRE(frames.size() == 1);
    const Message got = wire::read_in_process(frames);
    CHECK(got.type == "record");
    CHECK(got.header.seq == 3);
    CHECK(got.header.steady_ns == 100);
    CHECK(got.header.wall_ns == 200);
    CHECK(got.header.source == "src/out");
    CHECK(got.body.json()["fields"]["n"] == 2);
    REQUIRE(got.blobs.size() == 1);
    REQUIRE(got.blobs[0].size() == 64);
    CHECK(std::to_integer<int>(got.blobs[0].data()[10]) == 71);
  }
}

TEST_CASE("in one process a small blob is copied and a large one shared until the last subscriber drops it",
          "[bus][in_process]") {
  for (const std::size_t bytes : {std::size_t{64}, wire::kCopiedBlobBytes, std::size_t{1} << 20}) {
    INFO(bytes << " bytes");
    const bool lent = bytes >= wire::kCopiedBlobBytes;
    TwoSubscribers bus;
    Message m = with_blob(bytes);
    const std::byte* sent = m.blobs[0].data();
    std::weak_ptr<const void> owner = m.blobs[0].owner();
    auto frame = wire::in_process_frame(std::move(m));
    // A small blob's owner is free once the frame is built, as after an envelope's.
    CHECK(owner.expired() == !lent);
    REQUIRE(bus.pub.send(frame, zmq::send_flags::none));
    Message first = wire::read_in_process(bus.receive(0));
    Message second = wire::read_in_process(bus.receive(1));
    CHECK((first.blobs[0].data() == sent) == lent);
    CHECK(first.blobs[0].data() == second.blobs[0].data());  // one copy or the sender's bytes, shared
    first = Message{};
    CHECK(std::to_integer<int>(second.blobs[0].data()[1]) == 8);
    if (lent) CHECK_FALSE(owner.expired());
    second = Message{};
    CHECK(owner.expired());
  }
}

TEST_CASE("a frame that is not an in-process message is refused by name", "[bus][in_process]") {
  std::vector<zmq::message_t> frames;
  frames.emplace_back("not a message", 13);
  CHECK_THROWS_WITH(wire::read_in_process(frames), Catch::Contains("not an in-process message"));
  frames.clear();
  CHECK_THROWS_WITH(wire::read_in_process(frames), Catch::Contains("not an in-process message"));
}

TEST_CASE("an in-process output keeps nothing of a sent message and its input queues it whole",
          "[bus][in_process][ports]") {
  zmq::context_t ctx(1);
  rt::Ports sender;
  sender.outputs.push_back(vita::bus_test::bound_output(ctx, "inproc://in-process-ports", true));
  rt::Ports receiver;
  rt::InputPort in;
  in.port = "in";
  in.from = "src/out";
  in.in_process = true;
  in.sub = zmq::socket_t(ctx, zmq::socket_type::sub);
  in.sub.set(zmq::sockopt::subscribe, "");
  in.sub.connect("inproc://in-process-ports");
  receiver.inputs.push_back(std::move(in));
  zmq::message_t subscription;
  REQUIRE(sender.outputs[0].pub.recv(subscription, zmq::recv_flags::none));
  const std::atomic<bool> give_up{false};

  Message m = with_blob(64);
  std::weak_ptr<const void> owner = m.blobs[0].owner();
  sender.publish(sender.outputs[0], std::move(m), give_up);
  CHECK(owner.expired());        // the sender's small buffer is free when publish returns
  CHECK(sender.retired() == 0);  // and the rest is the frame's, not the sender's
  sender.publish_end_of_stream(give_up);

  auto& input = receiver.inputs[0];
  for (int tries = 0; tries < 100 && !input.eos; ++tries) {
    receiver.wait(std::chrono::milliseconds(50), nullptr);
    receiver.drain_inputs();
  }
  CHECK(input.eos);
  REQUIRE(input.queue.size() == 1);
  const Message& got = input.queue.front();
  CHECK(got.header.seq == 1);  // stamped by publish
  CHECK(got.header.source == "src/out");
  CHECK(got.body.json()["fields"]["n"] == 1);
  CHECK(got.blobs.at(0).size() == 64);
  CHECK(input.received == 1);
  CHECK(input.dropped == 0);
}
