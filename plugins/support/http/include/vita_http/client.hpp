// The one HTTP client of VITA's plugins, over libcurl: the OpenAI-compatible back-ends (JSON
// and server-sent-event POSTs to a cloud API or a server on this machine) and the robots with
// an HTTP API (Misty's REST API, Furhat's Remote API) all call through it. Blocking, one call
// at a time per client; a client keeps one curl handle, so its connection (and a TLS session)
// is reused between calls. Transport problems are values, never exceptions.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <stop_token>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vita::http {

struct Request {
  std::string method = "POST";  // a POST's body may be empty; GET sends none
  std::string url;
  std::vector<std::pair<std::string, std::string>> headers;  // "Content-Type", "Authorization", ...
  std::string body;
  std::chrono::milliseconds timeout{5000};  // the whole exchange, connection included
};

enum class Failure {
  none,       // a reply arrived (any status)
  timeout,    // the deadline passed first
  network,    // could not connect, refused, reset, TLS, a bad URL or reply ...
  aborted,    // the data handler asked to stop
  too_large,  // the body passed the client's limit
  cancelled,  // the stop token was requested
};

struct Response {
  Failure failure = Failure::none;
  long status = 0;           // 0 when no status line arrived
  std::string content_type;  // lower case, as sent
  std::string body;          // the whole body, streamed or not (up to the limit)
  std::string error;         // what went wrong, when failure != none

  bool ok() const { return failure == Failure::none && status >= 200 && status < 300; }
  // "" when ok; otherwise one line for a log and a record: "no answer within 5000 ms",
  // "Connection refused ...", "HTTP 500: <the first 200 bytes of the body>".
  std::string describe() const;
};

// Called with each piece of a 2xx body as it arrives; returning false aborts the transfer.
using DataHandler = std::function<bool(std::string_view)>;

// Whether calls may go through the proxy that http_proxy / https_proxy name.
enum class Proxy {
  environment,  // yes, except to this machine (Ollama, llama.cpp, a test server) and no_proxy's hosts
  never,        // never: a robot is on the lab's own network
};

struct Options {
  std::string user_agent = "vita/0.1";
  Proxy proxy = Proxy::environment;
  std::size_t max_body = 4 * 1024 * 1024;
};

class Client {
 public:
  explicit Client(Options options = {});
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // `on_data` gets a 2xx body as it streams in; `stop` ends a call that waits (a pipeline
  // stopping, a line interrupted) within about a second, as Failure::cancelled.
  Response send(const Request& request, const DataHandler& on_data = {}, std::stop_token stop = {});

  const Options& options() const { return options_; }

 private:
  Options options_;
  void* curl_ = nullptr;  // CURL*, opaque so that users need no curl headers
};

}  // namespace vita::http
