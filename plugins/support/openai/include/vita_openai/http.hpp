// A small blocking HTTP client over libcurl, enough for JSON and server-sent-event POSTs.
// One client per node: it keeps one curl handle, so the connection (and its TLS session)
// is reused between turns, which saves a round trip or two on every request.
#pragma once

#include <chrono>
#include <functional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace vita::openai {

struct HttpRequest {
  std::string url;
  std::vector<std::pair<std::string, std::string>> headers;
  std::string body;
  std::chrono::milliseconds timeout{10000};  // whole exchange, connection included
};

enum class HttpFailure {
  none,       // a reply arrived (any status)
  timeout,    // the deadline passed first
  network,    // could not connect, reset, TLS, bad URL ...
  aborted,    // the data handler asked to stop
  too_large,  // the body passed the size limit
};

struct HttpResponse {
  HttpFailure failure = HttpFailure::none;
  long status = 0;           // 0 when no status line arrived
  std::string content_type;  // lower case, as sent
  std::string body;          // the whole body, streamed or not (up to the limit)
  std::string error;         // what went wrong, when failure != none

  bool ok() const { return failure == HttpFailure::none && status >= 200 && status < 300; }
};

// Called with each piece of a 2xx body as it arrives; returning false aborts the transfer.
using DataHandler = std::function<bool(std::string_view)>;

class HttpClient {
 public:
  HttpClient();
  ~HttpClient();
  HttpClient(const HttpClient&) = delete;
  HttpClient& operator=(const HttpClient&) = delete;

  // Never throws for transport problems: they come back in HttpResponse::failure.
  HttpResponse post(const HttpRequest& request, const DataHandler& on_data = {});

  static constexpr std::size_t kMaxBody = 4 * 1024 * 1024;

 private:
  void* curl_ = nullptr;  // CURL*, kept opaque so users need no curl headers
};

}  // namespace vita::openai
