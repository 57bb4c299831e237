// Who may talk to a pipeline's tcp sockets: only that pipeline's own participants.
//
// A tcp port on 127.0.0.1 is open to every local process, whichever its user. So with
// transport = "tcp" every bound socket is a CurveZMQ server and every connecting socket a
// CurveZMQ client, with two key pairs made for this run alone (zmq_curve_keypair) and held
// only in this process's memory. A ZAP handler on the run's context admits a client only if
// it proves it holds the run's client key; a peer without CURVE, or with other keys, fails
// the handshake before any message of its reaches a socket. Each refusal is counted and
// logged (rate-limited) with the peer's address, read from the refused socket's monitor.
//
// ipc and inproc need none of this (docs/architecture.md, "Who can reach the bus"): ipc
// sockets live in a directory only the run's user can enter, and inproc never leaves the
// process.
#pragma once

#include <zmq.hpp>

#include <atomic>
#include <chrono>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace spdlog {
class logger;
}

namespace vita::core::rt {

// One CURVE key pair, Z85 text (40 characters each), as libzmq's socket options take them.
struct CurveKeyPair {
  std::string public_key;
  std::string secret_key;
  static CurveKeyPair generate();
};

class BusGuard {
 public:
  // Binds the ZAP handler on `context` (before any socket here binds: a CURVE server with no
  // handler to ask would admit any client) and starts the thread that answers it.
  BusGuard(zmq::context_t& context, std::shared_ptr<spdlog::logger> log);
  ~BusGuard();
  BusGuard(const BusGuard&) = delete;
  BusGuard& operator=(const BusGuard&) = delete;

  // Before bind: makes `socket` a CURVE server with the run's server key, and watches its
  // failed handshakes (the refusals) from the guard's thread.
  void serve(zmq::socket_t& socket);
  // Before connect: makes `socket` a CURVE client with the run's client key.
  void join(zmq::socket_t& socket) const;

  // The run's server key is public by nature (a client needs it, and it proves nothing);
  // the secret keys never leave this object.
  const std::string& server_public_key() const { return server_.public_key; }

  // Handshakes refused so far: peers without CURVE, with another server key, or with a
  // client key that is not the run's.
  std::uint64_t refused() const { return refused_.load(); }
  // Stops the thread and closes its sockets (before the context is closed); idempotent.
  // What was refused until then is counted.
  void stop();

  // How often a refusal is logged at most: one line per interval, naming the peer and how
  // many refusals were not logged since the last line (a client that retries is refused
  // every ZMQ_RECONNECT_IVL, 100 ms by default).
  static constexpr std::chrono::seconds kLogInterval{1};

 private:
  void run();
  void answer_zap();
  void read_monitor(zmq::socket_t& monitor);
  void note_refusal(const std::string& peer, int event, int value);

  zmq::context_t& context_;
  std::shared_ptr<spdlog::logger> log_;
  CurveKeyPair server_;
  CurveKeyPair client_;
  std::uint8_t client_public_[32]{};  // what the ZAP request carries: the key's 32 bytes

  zmq::socket_t zap_;                    // REP on inproc://zeromq.zap.01, used by the thread
  zmq::socket_t wake_;                   // PAIR: the runtime's end, to wake the thread (new monitor, stop)
  zmq::socket_t woken_;                  // PAIR: the thread's end
  std::mutex mutex_;                     // guards added_
  std::vector<zmq::socket_t> added_;     // monitor readers made by serve(), not yet the thread's
  std::vector<zmq::socket_t> monitors_;  // the thread's
  int monitor_count_ = 0;
  std::thread thread_;
  bool stopped_ = false;

  std::atomic<std::uint64_t> refused_{0};
  std::chrono::steady_clock::time_point last_logged_{};
  std::uint64_t unlogged_ = 0;
};

}  // namespace vita::core::rt
