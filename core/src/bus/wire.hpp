// Moving Messages through ZeroMQ sockets: one multipart message per Message (envelope, then
// one frame per blob). A blob of kCopiedBlobBytes or more is lent to ZeroMQ on the way out
// and a received frame becomes the blob as it is, so VITA copies none of its bytes (over
// ipc and tcp the socket itself still carries them through the kernel); a smaller blob is
// copied into its frame, and on an inproc stream into a buffer of its own, because that
// costs less than lending it.
#pragma once

#include <vita/message.hpp>

#include <zmq.hpp>

#include <optional>
#include <string>
#include <vector>

namespace vita::core::wire {

// The envelope type that marks the end of a stream; never handed to node code.
inline constexpr const char* kEndOfStream = "vita.eos";

// Blobs smaller than this are copied into their frame; larger ones are lent to ZeroMQ (no
// copy; the frame keeps the blob's owner alive until it is sent or, inproc, until the
// receiver drops it). Lending costs a second allocation (ZeroMQ's record of the lent
// buffer), a heap-held reference to the owner, an atomic count on the owner shared by both
// threads, and on the receiver a call back and two frees of memory the sender allocated;
// copying a kilobyte costs less than that (callgrind, 2026-12-16: bench/results/HISTORY.md).
inline constexpr std::size_t kCopiedBlobBytes = 1024;

// Appends the frames of `message` to `frames`.
void append_frames(std::vector<zmq::message_t>& frames, const Message& message);

// Sends frames as one multipart message. Returns false if the socket would block (only with
// dontwait) — the caller decides whether to retry.
bool send_frames(zmq::socket_t& socket, std::vector<zmq::message_t>& frames, bool dontwait);

// Receives one multipart message without waiting into `frames` (cleared first; a caller
// that reuses one vector allocates nothing for it); false when none is queued.
bool recv_frames(zmq::socket_t& socket, std::vector<zmq::message_t>& frames);

// Decodes frames[first..] as a Message; blob frames are adopted without copying.
Message decode_frames(std::vector<zmq::message_t>& frames, std::size_t first = 0);

// Streams between nodes of one process (inproc) need no envelope: the Message itself crosses,
// moved into one heap object that a single zero-copy frame owns. ZeroMQ shares that frame's
// content among the subscribers (and the block socket), so each reads it as const and copies
// the Message out; the object goes when the last of them drops its frame. Encoding and
// decoding the envelope and a second frame each way were most of the bus's own work on an
// inproc hop (callgrind: without them a 64 B hop runs about 2,400 fewer instructions). As
// with the envelope, blobs below kCopiedBlobBytes are copied so that the sender's buffers are
// free when this returns.
zmq::message_t in_process_frame(Message message);

// The Message that in_process_frame put in frames (one frame), copied for this receiver.
// Throws std::runtime_error for frames that are not one in-process message.
Message read_in_process(const std::vector<zmq::message_t>& frames);

}  // namespace vita::core::wire
