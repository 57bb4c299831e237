// Shared by the bus tests: a message with one patterned blob, and an output port bound to an
// inproc address.
#pragma once

#include "runtime/ports.hpp"

#include <vita/message.hpp>

#include <zmq.hpp>

#include <string>
#include <vector>

namespace vita::bus_test {

// Blob byte i is i * 7 + 1 (mod 256), so a test can tell a copy made from the wrong place.
inline Message with_blob(std::size_t bytes) {
  std::vector<std::byte> payload(bytes);
  for (std::size_t i = 0; i < bytes; ++i) payload[i] = static_cast<std::byte>(i * 7 + 1);
  Message m;
  m.type = "record";
  m.header = {3, 100, 200, "src/out"};
  m.body = {{"fields", {{"n", 1}}}, {"payload", {{"blob", 0}}}};
  m.blobs.push_back(Blob::from_vector(std::move(payload)));
  return m;
}

// An XPUB output "src/out" bound to `address`, expecting one drop_oldest subscriber.
inline core::rt::OutputPort bound_output(zmq::context_t& ctx, const std::string& address, bool in_process) {
  core::rt::OutputPort out;
  out.port = "out";
  out.source = "src/out";
  out.in_process = in_process;
  out.pub = zmq::socket_t(ctx, zmq::socket_type::xpub);
  out.pub.bind(address);
  out.expected_subscribers = 1;
  return out;
}

}  // namespace vita::bus_test
