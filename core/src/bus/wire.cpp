#include "bus/wire.hpp"

#include <memory>
#include <stdexcept>
#include <string>

namespace vita::core::wire {

namespace {
// ZeroMQ frees a zero-copy frame through this; the hint keeps the blob's owner alive until
// the frame is sent (or, inproc, until the receiver drops it).
void release_owner(void*, void* hint) { delete static_cast<std::shared_ptr<const void>*>(hint); }
}  // namespace

void append_frames(std::vector<zmq::message_t>& frames, const Message& message) {
  // The envelope is written into this thread's buffer and copied into its frame: one
  // allocation per message (the frame's), not two.
  thread_local std::vector<std::uint8_t> envelope;
  envelope.clear();
  encode_envelope(message, envelope);
  frames.reserve(frames.size() + 1 + message.blobs.size());
  frames.emplace_back(envelope.data(), envelope.size());
  for (const Blob& blob : message.blobs) {
    if (blob.size() < kCopiedBlobBytes) {
      // Copied: cheaper than lending it (see kCopiedBlobBytes), and the sender's buffer is
      // free again at once. ZeroMQ keeps up to 33 bytes inside the frame, allocating nothing.
      frames.emplace_back(blob.data(), blob.size());
      continue;
    }
    auto* keep = new std::shared_ptr<const void>(blob.owner());
    // ZeroMQ takes a non-const pointer but never writes through it.
    frames.emplace_back(const_cast<std::byte*>(blob.data()), blob.size(), &release_owner, keep);
  }
}

bool send_frames(zmq::socket_t& socket, std::vector<zmq::message_t>& frames, bool dontwait) {
  for (std::size_t i = 0; i < frames.size(); ++i) {
    zmq::send_flags flags = i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none;
    if (dontwait) flags = flags | zmq::send_flags::dontwait;
    auto sent = socket.send(frames[i], flags);
    // ZeroMQ sends multipart messages atomically: only the first frame can be refused.
    if (!sent) return false;
  }
  return true;
}

bool recv_frames(zmq::socket_t& socket, std::vector<zmq::message_t>& frames) {
  frames.clear();
  zmq::message_t first;
  if (!socket.recv(first, zmq::recv_flags::dontwait)) return false;
  bool more = first.more();
  frames.push_back(std::move(first));
  while (more) {
    zmq::message_t part;
    (void)socket.recv(part, zmq::recv_flags::none);  // the rest of an atomic multipart is already here
    more = part.more();
    frames.push_back(std::move(part));
  }
  return true;
}

Message decode_frames(std::vector<zmq::message_t>& frames, std::size_t first) {
  if (first >= frames.size()) throw std::runtime_error("message has no envelope frame");
  std::vector<Blob> blobs;
  blobs.reserve(frames.size() - first - 1);
  for (std::size_t i = first + 1; i < frames.size(); ++i) {
    auto owned = std::make_shared<zmq::message_t>(std::move(frames[i]));
    const auto* data = static_cast<const std::byte*>(owned->data());
    const std::size_t size = owned->size();
    blobs.emplace_back(std::shared_ptr<const void>(owned, owned.get()), data, size);
  }
  const zmq::message_t& env = frames[first];
  return decode({static_cast<const std::byte*>(env.data()), env.size()}, std::move(blobs));
}

zmq::message_t in_process_frame(Message message) {
  // The bytes stand for the body from here on: a copy of a Body that is not edited copies
  // only its bytes, never its tree.
  (void)message.body.msgpack();
  for (Blob& blob : message.blobs)
    if (blob.size() < kCopiedBlobBytes)
      blob = Blob::from_vector(std::vector<std::byte>(blob.data(), blob.data() + blob.size()));
  auto* held = new Message(std::move(message));
  return zmq::message_t(
      held, sizeof(Message), [](void* data, void*) { delete static_cast<Message*>(data); }, nullptr);
}

Message read_in_process(const std::vector<zmq::message_t>& frames) {
  if (frames.size() != 1 || frames[0].size() != sizeof(Message))
    throw std::runtime_error("a frame on an inproc stream is not an in-process message (" +
                             std::to_string(frames.size()) + " frames, " +
                             std::to_string(frames.empty() ? 0 : frames[0].size()) + " bytes)");
  return *static_cast<const Message*>(frames[0].data());
}

}  // namespace vita::core::wire
