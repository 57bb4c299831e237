#include "runtime/ports.hpp"

#include "bus/wire.hpp"

#include <cerrno>
#include <cstring>
#include <system_error>
#include <thread>

namespace vita::core::rt {

namespace {

zmq::message_t id_frame(std::uint64_t id) { return zmq::message_t(&id, sizeof id); }

std::uint64_t read_id(const zmq::message_t& frame) {
  std::uint64_t id = 0;
  if (frame.size() == sizeof id) std::memcpy(&id, frame.data(), sizeof id);
  return id;
}

std::string frame_text(const zmq::message_t& frame) {
  return std::string(static_cast<const char*>(frame.data()), frame.size());
}

void stamp(OutputPort& out, Message& m) {
  m.header.seq = ++out.seq;
  if (m.header.steady_ns == 0) m.header.steady_ns = steady_now_ns();
  if (m.header.wall_ns == 0) m.header.wall_ns = wall_now_ns();
  m.header.source = out.source;
}

// Sends to a NODROP publisher, waiting for room in the slowest consumer's queue.
void send_blocking(zmq::socket_t& socket, std::vector<zmq::message_t>& frames, const std::atomic<bool>& give_up) {
  while (!wire::send_frames(socket, frames, true)) {
    if (give_up.load()) return;
    zmq::pollitem_t item{socket.handle(), 0, ZMQ_POLLOUT, 0};
    zmq::poll(&item, 1, std::chrono::milliseconds(5));
  }
}

}  // namespace

OutputPort* Ports::find_output(std::string_view port) {
  for (auto& o : outputs)
    if (o.port == port) return &o;
  return nullptr;
}

ClientPort* Ports::find_client(std::string_view name) {
  for (auto& c : clients)
    if (c.name == name) return &c;
  return nullptr;
}

void Ports::publish(OutputPort& out, Message message, const std::atomic<bool>& give_up) {
  stamp(out, message);
  // Built once for both sockets: inproc, one frame that owns the message; else the envelope
  // and its blobs' frames.
  frames_.clear();
  if (out.in_process) frames_.push_back(wire::in_process_frame(std::move(message)));
  else wire::append_frames(frames_, message);
  const bool to_plain = out.expected_subscribers > 0 || !out.pub_block;
  if (out.pub_block) {
    // A second handle on the same frames for the block socket (the content is shared, not
    // copied), unless the plain socket has no consumer to take the first.
    std::vector<zmq::message_t> for_block;
    if (to_plain) {
      for_block.resize(frames_.size());
      for (std::size_t i = 0; i < frames_.size(); ++i) for_block[i].copy(frames_[i]);
      wire::send_frames(out.pub, frames_, true);
    }
    send_blocking(*out.pub_block, to_plain ? for_block : frames_, give_up);
  } else {
    // A plain PUB never blocks: at its high-water mark it drops, and the consumer sees the
    // gap in sequence numbers.
    wire::send_frames(out.pub, frames_, true);
  }
  frames_.clear();
  if (out.in_process) return;  // the frame owns the message: nothing is left to retire
  // The sender's buffers are free when publish returns, as a node expects; the rest waits
  // for the next wake-up (a burst beyond kMaxRetired is destroyed here).
  message.blobs.clear();
  if (retired_.size() >= kMaxRetired) retired_.clear();
  retired_.push_back(std::move(message));
}

void Ports::publish_end_of_stream(const std::atomic<bool>& give_up) {
  for (auto& out : outputs) {
    Message eos;
    eos.type = wire::kEndOfStream;
    publish(out, std::move(eos), give_up);
  }
}

std::size_t Ports::drain_inputs() {
  std::size_t arrived = 0;
  const bool requests_waiting = requests_ready();
  for (auto& in : inputs) {
    if (!in.open || in.readiness == Readiness::idle) continue;
    // The first message after a quiet spell is read alone and so reaches the node without
    // waiting for the read that would find the socket empty (system calls, a noticeable
    // share of a small message's hop). The next round reads on, before anything else is
    // delivered from this input: a node that was idle holds that one message beyond its
    // queue, the one it is handling. Not while a request may be waiting: it is answered
    // after every message that came before it (see NodeRunner::loop).
    const bool alone = in.readiness == Readiness::woken && in.queue.empty() && !requests_waiting;
    in.readiness = Readiness::unknown;
    while (in.policy == QueuePolicy::drop_oldest || in.queue.size() < in.capacity) {
      if (!wire::recv_frames(in.sub, frames_)) {
        in.readiness = Readiness::idle;
        break;
      }
      Message m = in.in_process ? wire::read_in_process(frames_) : wire::decode_frames(frames_);
      ++arrived;
      if (m.header.seq > in.last_seq + 1 && in.last_seq != 0) {
        const std::uint64_t lost = m.header.seq - in.last_seq - 1;
        in.dropped += lost;
        in.dropped_unreported += lost;
      }
      in.last_seq = m.header.seq;
      if (m.type == wire::kEndOfStream) {
        in.eos = true;
      } else {
        ++in.received;
        in.queue.push_back(std::move(m));
        if (in.queue.size() > in.capacity) {
          in.queue.pop_front();
          ++in.dropped;
          ++in.dropped_unreported;
        }
      }
      if (alone) break;
    }
  }
  return arrived;
}

std::optional<Ports::Delivery> Ports::next_delivery() {
  for (std::size_t k = 0; k < inputs.size(); ++k) {
    auto& in = inputs[(round_robin_ + k) % inputs.size()];
    if (in.queue.empty()) continue;
    round_robin_ = (round_robin_ + k + 1) % inputs.size();
    Delivery d{&in, std::move(in.queue.front()), in.dropped_unreported};
    in.queue.pop_front();
    in.dropped_unreported = 0;
    return d;
  }
  return std::nullopt;
}

bool Ports::has_queued() const {
  for (const auto& in : inputs)
    if (!in.queue.empty()) return true;
  return false;
}

bool Ports::requests_ready() const {
  for (const auto& s : services)
    if (s.readiness != Readiness::idle) return true;
  return false;
}

void Ports::close_inputs() {
  for (auto& in : inputs) {
    if (in.open) in.sub.close();
    in.open = false;
    in.queue.clear();
  }
}

std::uint64_t Ports::call(ClientPort& client, Message request, std::chrono::milliseconds deadline,
                          ReplyHandler handler) {
  const std::uint64_t id = next_call_id_++;
  request.header.seq = id;
  if (request.header.steady_ns == 0) request.header.steady_ns = steady_now_ns();
  if (request.header.wall_ns == 0) request.header.wall_ns = wall_now_ns();
  std::vector<zmq::message_t> frames;
  frames.push_back(id_frame(id));
  wire::append_frames(frames, request);
  const bool sent = wire::send_frames(client.dealer, frames, true);
  client.readiness = Readiness::unknown;  // a send may have taken the ZMQ_FD's signal
  if (!sent) {
    CallResult r;
    r.status = CallResult::Status::not_connected;
    r.error = "service '" + client.target + "' is not reachable (queue full)";
    handler(std::move(r));
    return id;
  }
  client.pending.emplace(id, PendingCall{Clock::now() + deadline, std::move(handler)});
  return id;
}

bool Ports::cancel(std::uint64_t call_id) {
  for (auto& client : clients)
    if (client.pending.erase(call_id)) return true;
  return false;
}

CallResult Ports::call_sync(ClientPort& client, Message request, std::chrono::milliseconds deadline) {
  std::optional<CallResult> result;
  const std::uint64_t id = call(client, std::move(request), deadline, [&](CallResult r) { result = std::move(r); });
  const auto until = Clock::now() + deadline;
  while (!result) {
    const auto now = Clock::now();
    if (now >= until) {
      auto it = client.pending.find(id);
      if (it != client.pending.end()) {
        auto handler = std::move(it->second.handler);
        client.pending.erase(it);
        CallResult r;
        r.status = CallResult::Status::timeout;
        r.error = "service '" + client.target + "' did not answer within " + std::to_string(deadline.count()) + " ms";
        handler(std::move(r));
      }
      break;
    }
    zmq::pollitem_t item{client.dealer.handle(), 0, ZMQ_POLLIN, 0};
    auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(until - now) + std::chrono::milliseconds(1);
    zmq::poll(&item, 1, wait);
    client.readiness = Readiness::unknown;
    handle_replies();
  }
  return result ? std::move(*result) : CallResult{CallResult::Status::timeout, {}, "no reply"};
}

std::size_t Ports::handle_replies() {
  std::size_t handled = 0;
  for (auto& client : clients) {
    if (client.readiness == Readiness::idle) continue;
    client.readiness = Readiness::unknown;
    while (wire::recv_frames(client.dealer, frames_)) {
      auto& frames = frames_;
      if (frames.size() < 2) continue;
      auto it = client.pending.find(read_id(frames[0]));
      if (it == client.pending.end()) continue;  // late reply after its deadline: dropped
      auto handler = std::move(it->second.handler);
      client.pending.erase(it);
      CallResult r;
      const std::string status = frame_text(frames[1]);
      try {
        if (status == "ok") {
          r.reply = wire::decode_frames(frames, 2);
        } else {
          r.status = CallResult::Status::remote_error;
          r.error = frames.size() > 2 ? frame_text(frames[2]) : "remote error";
        }
      } catch (const std::exception& e) {
        r.status = CallResult::Status::remote_error;
        r.error = std::string("malformed reply: ") + e.what();
      }
      handler(std::move(r));
      ++handled;
    }
    // The last operation was a read that found nothing (a handler's own calls came before).
    client.readiness = Readiness::idle;
  }
  return handled;
}

std::size_t Ports::expire_calls(Clock::time_point now) {
  std::size_t expired = 0;
  for (auto& client : clients) {
    for (auto it = client.pending.begin(); it != client.pending.end();) {
      if (it->second.deadline > now) {
        ++it;
        continue;
      }
      auto handler = std::move(it->second.handler);
      it = client.pending.erase(it);
      CallResult r;
      r.status = CallResult::Status::timeout;
      r.error = "service '" + client.target + "' did not answer before the deadline";
      handler(std::move(r));
      ++expired;
    }
  }
  return expired;
}

void Ports::cancel_all_calls() {
  for (auto& client : clients) {
    auto pending = std::move(client.pending);
    client.pending.clear();
    for (auto& [id, call] : pending) {
      CallResult r;
      r.status = CallResult::Status::cancelled;
      r.error = "pipeline stopping";
      call.handler(std::move(r));
    }
  }
}

std::optional<Clock::time_point> Ports::next_call_deadline() const {
  std::optional<Clock::time_point> earliest;
  for (const auto& client : clients)
    for (const auto& [id, call] : client.pending)
      if (!earliest || call.deadline < *earliest) earliest = call.deadline;
  return earliest;
}

void Ports::serve_requests(const Answer& answer) {
  for (auto& svc : services) {
    if (svc.readiness == Readiness::idle) continue;
    svc.readiness = Readiness::unknown;
    while (wire::recv_frames(svc.router, frames_)) {
      auto& frames = frames_;
      // [caller identity][call id][envelope][blobs...]
      if (frames.size() < 3) continue;
      std::vector<zmq::message_t> reply;
      reply.push_back(std::move(frames[0]));
      reply.push_back(std::move(frames[1]));
      try {
        Message request = wire::decode_frames(frames, 2);
        Message response = answer(svc.service, request);
        response.header.seq = request.header.seq;
        if (response.header.steady_ns == 0) response.header.steady_ns = steady_now_ns();
        if (response.header.wall_ns == 0) response.header.wall_ns = wall_now_ns();
        reply.emplace_back("ok", 2);
        wire::append_frames(reply, response);
      } catch (const std::exception& e) {
        reply.resize(2);
        reply.emplace_back("err", 3);
        const std::string what = e.what();
        reply.emplace_back(what.data(), what.size());
      }
      wire::send_frames(svc.router, reply, true);
    }
    svc.readiness = Readiness::idle;  // the last operation was a read that found nothing
  }
}

bool Ports::wait(std::optional<Clock::duration> timeout, zmq::socket_t* control) {
  pollfds_.clear();
  watched_.clear();
  bool pending = false;  // a socket not known to be empty: look, do not wait
  auto fd_of = [](zmq::socket_t& socket, zmq::fd_t& fd) {
    if (fd < 0) fd = socket.get(zmq::sockopt::fd);  // fixed for the socket's life
    return fd;
  };
  auto watch = [&](zmq::socket_t& socket, zmq::fd_t& fd, Readiness& state) {
    if (state != Readiness::idle) pending = true;
    pollfds_.push_back({fd_of(socket, fd), POLLIN, 0});
    watched_.push_back(&state);
  };
  for (auto& in : inputs)
    if (in.open && (in.policy == QueuePolicy::drop_oldest || in.queue.size() < in.capacity))
      watch(in.sub, in.fd, in.readiness);
  for (auto& svc : services) watch(svc.router, svc.fd, svc.readiness);
  for (auto& client : clients) watch(client.dealer, client.fd, client.readiness);
  if (control) {
    if (control != control_) control_fd_ = -1;
    control_ = control;
    pollfds_.push_back({fd_of(*control, control_fd_), POLLIN, 0});
  }

  timespec wait_for{0, 0};
  const timespec* limit = &wait_for;
  if (!pending) {
    if (!timeout) {
      limit = nullptr;
    } else if (*timeout > Clock::duration::zero()) {
      const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(*timeout).count();
      wait_for.tv_sec = static_cast<time_t>(ns / 1'000'000'000);
      wait_for.tv_nsec = static_cast<long>(ns % 1'000'000'000);
    }
  }
  const int polled = ::ppoll(pollfds_.data(), pollfds_.size(), limit, nullptr);
  const int poll_error = errno;
  retired_.clear();  // after the block: messages sent before it are no one's latency now
  if (polled < 0) {
    if (poll_error == EINTR) return false;
    throw std::system_error(poll_error, std::generic_category(), "ppoll");
  }
  for (std::size_t k = 0; k < watched_.size(); ++k)
    if ((pollfds_[k].revents & (POLLIN | POLLERR)) && *watched_[k] == Readiness::idle) *watched_[k] = Readiness::woken;
  return control && (pollfds_.back().revents & (POLLIN | POLLERR));
}

}  // namespace vita::core::rt
