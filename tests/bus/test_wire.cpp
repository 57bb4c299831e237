// The bus's frames on real ZeroMQ sockets: what a sender hands over and what a receiver gets
// back, for small blobs (copied into their frame) and large ones (lent without a copy).
#include "bus/wire.hpp"
#include "bus_test_support.hpp"

#include <catch2/catch.hpp>

#include <cstring>
#include <memory>
#include <numeric>

using namespace vita;
namespace wire = vita::core::wire;
using vita::bus_test::with_blob;

namespace {

bool same_bytes(const Blob& a, const Blob& b) {
  return a.size() == b.size() && (a.size() == 0 || std::memcmp(a.data(), b.data(), a.size()) == 0);
}

// One message over a PAIR of inproc sockets, sent and received with the bus's own functions.
Message over_inproc(const Message& m) {
  zmq::context_t ctx(1);
  zmq::socket_t a(ctx, zmq::socket_type::pair), b(ctx, zmq::socket_type::pair);
  a.bind("inproc://wire-test");
  b.connect("inproc://wire-test");
  std::vector<zmq::message_t> frames;
  wire::append_frames(frames, m);
  REQUIRE(wire::send_frames(a, frames, true));
  std::vector<zmq::message_t> got;
  zmq::pollitem_t item{b.handle(), 0, ZMQ_POLLIN, 0};
  zmq::poll(&item, 1, std::chrono::milliseconds(5000));
  REQUIRE(wire::recv_frames(b, got));
  return wire::decode_frames(got);
}

}  // namespace

TEST_CASE("a blob below kCopiedBlobBytes is copied into its frame and the sender's buffer is free at once",
          "[bus][wire]") {
  for (const std::size_t bytes :
       {std::size_t{0}, std::size_t{1}, std::size_t{33}, std::size_t{64}, wire::kCopiedBlobBytes - 1}) {
    INFO(bytes << " bytes");
    const Message m = with_blob(bytes);
    std::vector<zmq::message_t> frames;
    wire::append_frames(frames, m);
    REQUIRE(frames.size() == 2);
    // No reference to the sender's owner stays behind in the frame.
    CHECK(m.blobs[0].owner().use_count() == 1);
    CHECK(frames[1].size() == bytes);
    if (bytes > 0) CHECK(frames[1].data() != static_cast<const void*>(m.blobs[0].data()));
    CHECK(std::memcmp(frames[1].data(), m.blobs[0].data(), bytes) == 0);

    const Message back = over_inproc(m);
    REQUIRE(back.blobs.size() == 1);
    CHECK(same_bytes(back.blobs[0], m.blobs[0]));
    CHECK(back.header.source == "src/out");
  }
}

TEST_CASE("a blob of kCopiedBlobBytes or more is lent to ZeroMQ: inproc delivers the sender's own bytes",
          "[bus][wire]") {
  for (const std::size_t bytes : {wire::kCopiedBlobBytes, std::size_t{1} << 20}) {
    INFO(bytes << " bytes");
    Message m = with_blob(bytes);
    const std::byte* sent = m.blobs[0].data();
    std::weak_ptr<const void> owner = m.blobs[0].owner();
    Message back = over_inproc(m);
    REQUIRE(back.blobs.size() == 1);
    CHECK(back.blobs[0].data() == sent);  // the same bytes, not a copy
    CHECK(same_bytes(back.blobs[0], m.blobs[0]));
    // The receiver's blob keeps the sender's buffer alive after the sender let go of it.
    m.blobs.clear();
    CHECK_FALSE(owner.expired());
    back.blobs.clear();
    CHECK(owner.expired());
  }
}
