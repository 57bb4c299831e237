// The sockets one participant (a node, or the behaviour tree) owns, and the operations both
// kinds of participant share: publishing with sequence numbers, bounded input queues with
// their drop policy, service requests with deadlines, and answering offered services.
// Created on the runtime's thread, then used only by the participant's own thread.
#pragma once

#include <vita/core/pipeline_spec.hpp>
#include <vita/node.hpp>

#include <zmq.hpp>

#include <poll.h>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

namespace vita::core::rt {

using Clock = std::chrono::steady_clock;

// What a runner knows about the incoming side of one of its sockets. A non-blocking read of
// an empty ZeroMQ socket, and every socket zmq::poll looks at, cost system calls (libzmq
// checks the socket's mailbox), a large share of a small message's bus hop. So a runner
// remembers which sockets it has seen empty and leaves them alone until their ZMQ_FD
// signals (Ports::wait). libzmq's rule for ZMQ_FD: it signals only after an operation on the
// socket found nothing more to do, so any read or send makes the state unknown again.
enum class Readiness {
  idle,     // a read found it empty; its ZMQ_FD becomes readable when that may change
  woken,    // was idle and its ZMQ_FD signalled: the first traffic after a quiet spell
  unknown,  // read from or sent on since: read it before blocking
};

struct OutputPort {
  std::string port;
  std::string source;       // "owner/port", stamped into headers
  bool in_process = false;  // inproc: the Message itself crosses (wire::in_process_frame)
  // drop_oldest consumers share `pub`; block consumers share `pub_block`, which refuses to
  // drop (ZMQ_XPUB_NODROP) so a full consumer queue holds the publisher back.
  zmq::socket_t pub;
  std::string endpoint;
  int expected_subscribers = 0;
  std::optional<zmq::socket_t> pub_block;
  std::string endpoint_block;
  int expected_block_subscribers = 0;
  std::uint64_t seq = 0;
};

struct InputPort {
  std::string port;
  std::string from;         // "node/port"
  bool in_process = false;  // the producer sends wire::in_process_frame, not an envelope
  int producer = -1;        // index of the producing participant, for the stop protocol
  QueuePolicy policy = QueuePolicy::drop_oldest;
  std::size_t capacity = 16;
  zmq::socket_t sub;
  std::deque<Message> queue;
  std::uint64_t last_seq = 0;
  std::uint64_t received = 0;
  std::uint64_t dropped = 0;
  std::uint64_t dropped_unreported = 0;  // since the last delivery, for Input::dropped_before
  bool eos = false;
  bool open = true;
  Readiness readiness = Readiness::unknown;
  zmq::fd_t fd = -1;  // ZMQ_FD, read once (Ports::wait)
};

struct ServicePort {
  std::string service;
  zmq::socket_t router;
  std::string endpoint;
  Readiness readiness = Readiness::unknown;
  zmq::fd_t fd = -1;
};

struct PendingCall {
  Clock::time_point deadline;
  ReplyHandler handler;
};

struct ClientPort {
  std::string name;    // the caller's name for the service
  std::string target;  // "node/service"
  zmq::socket_t dealer;
  std::map<std::uint64_t, PendingCall> pending;
  Readiness readiness = Readiness::unknown;
  zmq::fd_t fd = -1;
};

class Ports {
 public:
  std::vector<OutputPort> outputs;
  std::vector<InputPort> inputs;
  std::vector<ServicePort> services;
  std::vector<ClientPort> clients;

  OutputPort* find_output(std::string_view port);
  ClientPort* find_client(std::string_view name);

  // Stamps and sends. Waits while a block consumer is full, unless `give_up` becomes true.
  // The message's blobs are released before it returns; the rest of the message (its body,
  // a JSON tree if the node edited one) is destroyed when this participant next wakes up in
  // wait(), not before it blocks: a consumer woken on this CPU runs only once the sender
  // blocks, so what the sender does after the send is on the hop's latency path (on a
  // 2-vCPU VM the receiver woke only after its sender had blocked for 95 to 99% of messages).
  void publish(OutputPort& out, Message message, const std::atomic<bool>& give_up);
  // How many sent messages wait to be destroyed (at most kMaxRetired).
  std::size_t retired() const { return retired_.size(); }
  static constexpr std::size_t kMaxRetired = 16;
  void publish_end_of_stream(const std::atomic<bool>& give_up);

  // Moves what arrived on input sockets into their queues, applying each queue's policy.
  // The first message after a quiet spell is read alone (see drain_inputs in ports.cpp).
  // Returns how many messages (end-of-stream markers included) arrived.
  std::size_t drain_inputs();
  // Pops the next message, round-robin over inputs; nullopt when all queues are empty.
  struct Delivery {
    InputPort* input;
    Message message;
    std::uint64_t dropped_before;
  };
  std::optional<Delivery> next_delivery();
  bool has_queued() const;
  // Whether a service socket may hold a request (not seen empty since).
  bool requests_ready() const;
  void close_inputs();

  // Sends a request and returns its id; `handler` runs from handle_replies()/expire_calls()
  // exactly once, unless cancel(id) comes first.
  std::uint64_t call(ClientPort& client, Message request, std::chrono::milliseconds deadline, ReplyHandler handler);
  // Blocks until the reply or the deadline, serving nothing else meanwhile.
  CallResult call_sync(ClientPort& client, Message request, std::chrono::milliseconds deadline);
  std::size_t handle_replies();                     // returns how many calls got their result
  std::size_t expire_calls(Clock::time_point now);  // returns how many calls timed out
  bool cancel(std::uint64_t call_id);
  void cancel_all_calls();
  std::optional<Clock::time_point> next_call_deadline() const;

  // Answers queued requests on offered services with `answer` (exceptions become remote errors).
  using Answer = std::function<Message(std::string_view service, const Message& request)>;
  void serve_requests(const Answer& answer);

  // Waits, in one ppoll over the sockets' ZMQ_FDs, until a socket may have something to
  // read or `timeout` has passed (nullopt: no limit). Returns at once while a socket's state
  // is unknown. Queued messages do not count: the tree takes them only when a leaf asks, so
  // a node runner passes a zero timeout itself while it has messages to deliver. Idle sockets whose ZMQ_FD signalled
  // become woken, for the next drain/serve/handle calls; the others are not touched. `control`, if given, is watched
  // too (the caller reads it until empty before the first wait and whenever this returns true).
  bool wait(std::optional<Clock::duration> timeout, zmq::socket_t* control);

 private:
  // The frames of one message, reused by every send and receive here (one vector, not one
  // per message). A handler that calls or publishes reuses it too, so each use is done with
  // it before it runs node code.
  std::vector<zmq::message_t> frames_;
  std::vector<Message> retired_;     // sent, destroyed by the next wait()
  std::vector<pollfd> pollfds_;      // reused by wait()
  std::vector<Readiness*> watched_;  // the state behind each of pollfds_
  zmq::socket_t* control_ = nullptr;
  zmq::fd_t control_fd_ = -1;
  std::uint64_t next_call_id_ = 1;
  std::size_t round_robin_ = 0;
};

}  // namespace vita::core::rt
