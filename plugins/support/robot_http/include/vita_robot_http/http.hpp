// A small blocking HTTP client over libcurl for robots on the lab's network (Misty's REST API,
// Furhat's Remote API): any method, a deadline for the whole exchange, and a stop token that
// ends a call at Ctrl-C instead of leaving the node blocked until its deadline. Failures
// (no answer, connection refused, a reset) are values, never exceptions.
#pragma once

#include <chrono>
#include <stop_token>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vita::robot_http {

// An http:// URL taken apart; `path` is "" or starts with '/', without a trailing '/'.
struct Url {
  std::string host;
  unsigned short port = 80;
  std::string path;
  std::string text() const;  // http://host:port/path, as it is called
};
// Throws std::invalid_argument saying what is wrong ("expected http://HOST[:PORT][/PATH]").
// `default_port` is taken when the URL names none.
Url parse_url(std::string_view text, unsigned short default_port = 80);

// Percent-encodes `text` for a query value (RFC 3986 unreserved characters stay).
std::string query_escape(std::string_view text);

struct Request {
  std::string method = "POST";
  std::string url;
  std::string content_type;  // sent when set (a JSON body: application/json)
  std::string body;
  std::chrono::milliseconds timeout{5000};  // the whole exchange, connection included
};

enum class Failure {
  none,       // a reply arrived (any status)
  timeout,    // the deadline passed first
  network,    // refused, reset, unreachable, a bad reply
  cancelled,  // the stop token was requested
};

struct Response {
  Failure failure = Failure::none;
  long status = 0;  // 0 when no status line arrived
  std::string body;
  std::string error;  // what went wrong, when failure != none

  bool ok() const { return failure == Failure::none && status >= 200 && status < 300; }
  // "" when ok; otherwise one line for a log and a record: "no answer within 5000 ms",
  // "Connection refused ...", "HTTP 500: <the first 200 bytes of the body>".
  std::string describe() const;
};

class Client {
 public:
  Client();
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Keeps its connection between calls (a robot's API is called several times per line).
  Response send(const Request& request, std::stop_token stop = {});

  static constexpr std::size_t kMaxBody = 1024 * 1024;  // a robot's answers are small

 private:
  void* curl_ = nullptr;  // CURL*, opaque so that users need no curl headers
};

}  // namespace vita::robot_http
