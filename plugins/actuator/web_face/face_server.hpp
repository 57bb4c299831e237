// The web face's HTTP and WebSocket server (Boost.Beast), on a thread of its own: it serves
// the page's files from memory and keeps every connected page in step. The node hands it
// each message for the pages and the face's whole state; a page that connects (or reconnects)
// gets that state first, so every browser shows the same face.
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>

namespace vita_web_face {

struct PageFile {
  std::string content_type;
  std::string body;
};

class FaceServer {
 public:
  // Binds host:port (port 0: a free one) at once, so that a taken port or a bad address is
  // an error before the pipeline starts (std::invalid_argument for the address,
  // std::runtime_error for the rest). `files` maps a request path ("/", "/face.js") to
  // its file; every other path is a 404. `log` receives one line per page connected or lost.
  FaceServer(const std::string& host, unsigned short port, std::map<std::string, PageFile> files,
             std::function<void(const std::string&)> log);
  ~FaceServer();
  FaceServer(const FaceServer&) = delete;
  FaceServer& operator=(const FaceServer&) = delete;

  unsigned short port() const;
  // Serves until stop() (or destruction).
  void start();
  void stop();

  // From any thread: `state` becomes what a page gets on connecting, and `message` (unless
  // null) goes to every page connected now. A number at state["playing"]["started_steady_ns"]
  // is sent as state["playing"]["elapsed_s"], the time since then, so that a page that
  // connects mid-line moves its mouth in step with the others.
  void publish(nlohmann::json message, nlohmann::json state);
  // Pages connected now (for tests and logs).
  int connections() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vita_web_face
