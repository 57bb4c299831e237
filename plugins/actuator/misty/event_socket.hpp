// A WebSocket client for Misty's event server (ws://ROBOT/pubsub), on a thread of its own so
// that it reads (and answers pings) between lines too: it connects, sends one subscribe
// message, and queues every text message it receives for the node's thread to take.
#pragma once

#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stop_token>
#include <string>
#include <thread>

namespace vita_misty {

class EventSocket {
 public:
  enum class State { idle, connecting, open, down };

  EventSocket(std::string host, unsigned short port, std::string target, std::string subscribe,
              std::chrono::milliseconds connect_timeout);
  ~EventSocket();
  EventSocket(const EventSocket&) = delete;
  EventSocket& operator=(const EventSocket&) = delete;

  // Starts a connection when there is none (at start, and again after one was lost).
  void connect();
  // Waits until the subscription is sent (true) or the attempt failed (false).
  bool wait_open(std::chrono::milliseconds timeout, const std::stop_token& stop);
  State state() const;
  std::string error() const;  // why the last connection failed or ended

  // The next message received, waiting until `deadline`; none at the deadline, at a stop, or
  // as soon as the connection is down with nothing left to read.
  std::optional<std::string> next(std::chrono::steady_clock::time_point deadline, const std::stop_token& stop);
  void clear();  // drops messages not read yet

 private:
  std::unique_ptr<std::stop_callback<std::function<void()>>> waker(const std::stop_token& stop);

  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vita_misty
