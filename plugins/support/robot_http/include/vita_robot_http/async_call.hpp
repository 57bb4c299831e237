// One HTTP call to a robot on a thread of its own, with a client (a connection) of its own, so
// that the node's thread stays free for its inputs while the robot takes its time: a blocking
// say that lasts the whole line, a stop call to a robot that may not answer. The node polls
// done() from a timer and reads the response on its own thread.
#pragma once

#include <vita_http/client.hpp>

#include <atomic>
#include <stop_token>
#include <thread>

namespace vita::robot_http {

class AsyncCall {
 public:
  // Starts the call; `outer` (the pipeline's stop token) cancels it too.
  AsyncCall(http::Request request, std::stop_token outer);
  // Cancels the call if it still runs and waits for its thread (at most about a second: the
  // client notices a cancel within a second).
  ~AsyncCall();
  AsyncCall(const AsyncCall&) = delete;
  AsyncCall& operator=(const AsyncCall&) = delete;

  bool done() const { return done_.load(std::memory_order_acquire); }
  // The answer, once done(): Failure::cancelled when cancel() or the outer token ended it.
  const http::Response& response() const { return response_; }
  // Ends the call without waiting for it.
  void cancel() { worker_.request_stop(); }

 private:
  http::Response response_;
  std::atomic<bool> done_{false};
  std::jthread worker_;  // last: it starts once the members it writes exist
};

}  // namespace vita::robot_http
