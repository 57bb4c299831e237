#include "runtime/bus_guard.hpp"

#include <vita/core/diagnostics.hpp>

#include <spdlog/spdlog.h>

#include <cstring>

namespace vita::core::rt {

namespace {

// RFC 27: the handler's fixed address on a context.
constexpr const char* kZapAddress = "inproc://zeromq.zap.01";
constexpr const char* kZapDomain = "vita";
constexpr int kRefusalEvents =
    ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH;

std::string text(const zmq::message_t& frame) {
  return std::string(static_cast<const char*>(frame.data()), frame.size());
}

std::string why_refused(int event, int value) {
  if (event == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH) return "its client key is not this run's";
  if (event == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) {
    if (value == ZMQ_PROTOCOL_ERROR_ZMTP_MECHANISM_MISMATCH) return "it does not use CURVE";
    if (value == ZMQ_PROTOCOL_ERROR_ZMTP_CRYPTOGRAPHIC) return "it does not hold this run's server key";
    return "protocol error " + std::to_string(value);
  }
  return std::string("handshake failed: ") + zmq_strerror(value);
}

}  // namespace

CurveKeyPair CurveKeyPair::generate() {
  char public_key[41];
  char secret_key[41];
  if (zmq_curve_keypair(public_key, secret_key) != 0)
    throw Error(std::string("transport = \"tcp\" needs CurveZMQ to keep other processes off the bus, and this "
                            "libzmq has none: ") +
                zmq_strerror(zmq_errno()));
  return {public_key, secret_key};
}

BusGuard::BusGuard(zmq::context_t& context, std::shared_ptr<spdlog::logger> log)
    : context_(context),
      log_(std::move(log)),
      server_(CurveKeyPair::generate()),
      client_(CurveKeyPair::generate()),
      zap_(context, zmq::socket_type::rep),
      wake_(context, zmq::socket_type::pair),
      woken_(context, zmq::socket_type::pair) {
  zmq_z85_decode(client_public_, client_.public_key.c_str());
  zap_.set(zmq::sockopt::linger, 0);
  try {
    zap_.bind(kZapAddress);
  } catch (const zmq::error_t& e) {
    // Only one handler per context: the runtime's context is its own, so this is a bug.
    throw Error(std::string("bus: cannot bind the ZAP handler: ") + e.what());
  }
  const std::string wake_address = "inproc://vita-guard/wake";
  woken_.set(zmq::sockopt::linger, 0);
  wake_.set(zmq::sockopt::linger, 0);
  woken_.bind(wake_address);
  wake_.connect(wake_address);
  thread_ = std::thread([this] { run(); });
}

BusGuard::~BusGuard() { stop(); }

void BusGuard::serve(zmq::socket_t& socket) {
  socket.set(zmq::sockopt::curve_server, 1);
  socket.set(zmq::sockopt::curve_secretkey, server_.secret_key);
  socket.set(zmq::sockopt::zap_domain, kZapDomain);  // names the bus in the handler's requests
  // inproc names are per context, and the context is the run's own.
  const std::string address = "inproc://vita-guard/monitor/" + std::to_string(monitor_count_++);
  if (zmq_socket_monitor(socket.handle(), address.c_str(), kRefusalEvents) != 0)
    throw Error(std::string("bus: cannot watch a tcp socket's handshakes: ") + zmq_strerror(zmq_errno()));
  zmq::socket_t reader(context_, zmq::socket_type::pair);
  reader.set(zmq::sockopt::linger, 0);
  reader.connect(address);
  {
    // Handed to the guard's thread, which takes it when woken (the mutex orders the handover).
    std::lock_guard lock(mutex_);
    added_.push_back(std::move(reader));
  }
  wake_.send(zmq::str_buffer("add"), zmq::send_flags::none);
}

void BusGuard::join(zmq::socket_t& socket) const {
  socket.set(zmq::sockopt::curve_serverkey, server_.public_key);
  socket.set(zmq::sockopt::curve_publickey, client_.public_key);
  socket.set(zmq::sockopt::curve_secretkey, client_.secret_key);
}

void BusGuard::stop() {
  if (stopped_) return;
  stopped_ = true;
  if (thread_.joinable()) {
    wake_.send(zmq::str_buffer("stop"), zmq::send_flags::none);
    thread_.join();
  }
  wake_.close();
}

void BusGuard::run() {
  std::vector<zmq::pollitem_t> items;
  bool stopping = false;
  while (!stopping) {
    items.clear();
    items.push_back({woken_.handle(), 0, ZMQ_POLLIN, 0});
    items.push_back({zap_.handle(), 0, ZMQ_POLLIN, 0});
    for (auto& m : monitors_) items.push_back({m.handle(), 0, ZMQ_POLLIN, 0});
    zmq::poll(items.data(), items.size(), std::chrono::milliseconds(-1));
    if (items[0].revents & ZMQ_POLLIN) {
      zmq::message_t command;
      while (woken_.recv(command, zmq::recv_flags::dontwait))
        if (text(command) == "stop") stopping = true;
      std::lock_guard lock(mutex_);
      for (auto& s : added_) monitors_.push_back(std::move(s));
      added_.clear();
    }
    if (items[1].revents & ZMQ_POLLIN) answer_zap();
    for (std::size_t i = 2; i < items.size(); ++i)
      if (items[i].revents & ZMQ_POLLIN) read_monitor(monitors_[i - 2]);
  }
  // Refusals that came in just before the stop still count.
  for (auto& m : monitors_) read_monitor(m);
  for (auto& m : monitors_) m.close();
  monitors_.clear();
  zap_.close();
  woken_.close();
  if (unlogged_ > 0 && log_) log_->warn("bus: {} more connections refused since the last report", unlogged_);
}

void BusGuard::answer_zap() {
  // RFC 27 request: version, request id, domain, address, routing id, mechanism, credentials.
  std::vector<zmq::message_t> request;
  zmq::message_t part;
  do {
    if (!zap_.recv(part, zmq::recv_flags::dontwait)) break;
    request.push_back(std::move(part));
  } while (request.back().more());
  if (request.empty()) return;
  const bool admitted = request.size() >= 7 && text(request[5]) == "CURVE" && request[6].size() == 32 &&
                        std::memcmp(request[6].data(), client_public_, 32) == 0;
  // The refusal is counted and logged from the socket's monitor, which sees every kind.
  std::vector<zmq::message_t> reply;
  reply.emplace_back("1.0", 3);
  if (request.size() > 1) reply.push_back(std::move(request[1]));
  else reply.emplace_back();
  reply.emplace_back(admitted ? "200" : "400", 3);
  const std::string status = admitted ? "OK" : "not a participant of this pipeline";
  reply.emplace_back(status.data(), status.size());
  reply.emplace_back();  // user id
  reply.emplace_back();  // metadata
  for (std::size_t i = 0; i < reply.size(); ++i)
    (void)zap_.send(reply[i], i + 1 < reply.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
}

void BusGuard::read_monitor(zmq::socket_t& monitor) {
  // Each event: a frame of event (16 bits) and value (32 bits), then one of the address.
  zmq::message_t head;
  while (monitor.recv(head, zmq::recv_flags::dontwait)) {
    zmq::message_t address;
    if (head.more()) (void)monitor.recv(address, zmq::recv_flags::none);
    if (head.size() < 6) continue;
    std::uint16_t event = 0;
    std::int32_t value = 0;
    std::memcpy(&event, head.data(), sizeof event);
    std::memcpy(&value, static_cast<const char*>(head.data()) + 2, sizeof value);
    if (event & kRefusalEvents) note_refusal(text(address), event, value);
  }
}

void BusGuard::note_refusal(const std::string& peer, int event, int value) {
  refused_.fetch_add(1);
  const auto now = std::chrono::steady_clock::now();
  if (last_logged_ != std::chrono::steady_clock::time_point{} && now - last_logged_ < kLogInterval) {
    ++unlogged_;
    return;
  }
  if (log_) {
    if (unlogged_ > 0)
      log_->warn(
          "bus: refused a connection from {} to a tcp socket of this pipeline: {} ({} more refused since "
          "the last report)",
          peer, why_refused(event, value), unlogged_);
    else
      log_->warn("bus: refused a connection from {} to a tcp socket of this pipeline: {}", peer,
                 why_refused(event, value));
  }
  last_logged_ = now;
  unlogged_ = 0;
}

}  // namespace vita::core::rt
