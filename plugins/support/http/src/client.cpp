#include <vita_http/client.hpp>

#include <curl/curl.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <mutex>
#include <stdexcept>

namespace vita::http {

namespace {

struct Transfer {
  CURL* curl = nullptr;
  const DataHandler* on_data = nullptr;
  Response* response = nullptr;
  std::size_t max_body = 0;
  std::stop_token stop;
  bool status_checked = false;
  bool stream_to_handler = false;
  bool handler_stopped = false;
  bool too_large = false;
};

std::size_t on_body(char* data, std::size_t size, std::size_t count, void* user) {
  auto& t = *static_cast<Transfer*>(user);
  const std::size_t n = size * count;
  if (!t.status_checked) {
    // The status line has been read by the time the first body byte arrives; only a 2xx
    // body is the stream the handler wants (an error body is JSON, kept for the message).
    long status = 0;
    curl_easy_getinfo(t.curl, CURLINFO_RESPONSE_CODE, &status);
    t.stream_to_handler = t.on_data && *t.on_data && status >= 200 && status < 300;
    t.status_checked = true;
  }
  if (t.response->body.size() + n > t.max_body) {
    t.too_large = true;
    return 0;
  }
  t.response->body.append(data, n);
  if (t.stream_to_handler && !(*t.on_data)(std::string_view(data, n))) {
    t.handler_stopped = true;
    return 0;  // makes curl stop with CURLE_WRITE_ERROR
  }
  return n;
}

// Called by curl at least once a second while a transfer waits: a non-zero return aborts it.
int on_progress(void* user, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
  return static_cast<Transfer*>(user)->stop.stop_requested() ? 1 : 0;
}

// A server on this machine is never reached through the proxy that http_proxy/https_proxy
// name for a cloud API; the lab's own no_proxy is kept.
const std::string& local_no_proxy() {
  static const std::string list = [] {
    std::string l = "localhost,127.0.0.1,::1";
    for (const char* name : {"no_proxy", "NO_PROXY"}) {
      if (const char* v = std::getenv(name); v && *v) {
        l = std::string(v) + "," + l;
        break;
      }
    }
    return l;
  }();
  return list;
}

void global_init() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK) throw std::runtime_error("curl_global_init failed");
  });
}

}  // namespace

std::string Response::describe() const {
  if (ok()) return {};
  if (failure != Failure::none) return error;
  std::string text = body.substr(0, 200);
  std::replace(text.begin(), text.end(), '\n', ' ');
  return "HTTP " + std::to_string(status) + (text.empty() ? "" : ": " + text);
}

Client::Client(Options options) : options_(std::move(options)) {
  global_init();
  curl_ = curl_easy_init();
  if (!curl_) throw std::runtime_error("curl_easy_init failed");
}

Client::~Client() { curl_easy_cleanup(static_cast<CURL*>(curl_)); }

Response Client::send(const Request& request, const DataHandler& on_data, std::stop_token stop) {
  CURL* curl = static_cast<CURL*>(curl_);
  // reset() clears options but keeps the connection cache, so keep-alive survives.
  curl_easy_reset(curl);

  Response response;
  Transfer t;
  t.curl = curl;
  t.on_data = &on_data;
  t.response = &response;
  t.max_body = options_.max_body;
  t.stop = std::move(stop);

  curl_slist* headers = nullptr;
  for (const auto& [name, value] : request.headers) headers = curl_slist_append(headers, (name + ": " + value).c_str());
  // Without this curl announces "Expect: 100-continue" for larger bodies and then waits up
  // to a second for a server that may never answer it (a robot's does not): pure latency.
  headers = curl_slist_append(headers, "Expect:");

  char errbuf[CURL_ERROR_SIZE] = {0};
  const long timeout_ms = std::max<long>(1, static_cast<long>(request.timeout.count()));
  curl_easy_setopt(curl, CURLOPT_URL, request.url.c_str());
  if (request.method == "GET") {
    curl_easy_setopt(curl, CURLOPT_HTTPGET, 1L);
  } else {
    // A body, which may be empty: Furhat's calls carry their values in the query.
    curl_easy_setopt(curl, CURLOPT_POSTFIELDS, request.body.data());
    curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(request.body.size()));
    if (request.method != "POST") curl_easy_setopt(curl, CURLOPT_CUSTOMREQUEST, request.method.c_str());
  }
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);  // timeouts without SIGALRM: nodes are threads
  curl_easy_setopt(curl, CURLOPT_TCP_NODELAY, 1L);
  // No Accept-Encoding: a compressed event stream may be buffered by the server or a proxy,
  // which would hold back the first sentence; the bodies are small anyway.
  curl_easy_setopt(curl, CURLOPT_USERAGENT, options_.user_agent.c_str());
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, &on_body);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &t);
  if (t.stop.stop_possible()) {
    curl_easy_setopt(curl, CURLOPT_NOPROGRESS, 0L);
    curl_easy_setopt(curl, CURLOPT_XFERINFOFUNCTION, &on_progress);
    curl_easy_setopt(curl, CURLOPT_XFERINFODATA, &t);
  }
  curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, errbuf);
  curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(curl, CURLOPT_NOPROXY, options_.proxy == Proxy::never ? "*" : local_no_proxy().c_str());

  const CURLcode rc = curl_easy_perform(curl);
  curl_slist_free_all(headers);

  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &response.status);
  if (char* ct = nullptr; curl_easy_getinfo(curl, CURLINFO_CONTENT_TYPE, &ct) == CURLE_OK && ct) {
    response.content_type = ct;
    std::transform(response.content_type.begin(), response.content_type.end(), response.content_type.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  }

  if (rc == CURLE_OK) return response;
  if (t.too_large) {
    response.failure = Failure::too_large;
    response.error = "reply larger than " + std::to_string(options_.max_body) + " bytes";
  } else if (t.handler_stopped) {
    response.failure = Failure::aborted;
    response.error = "stopped reading the reply";
  } else if (rc == CURLE_ABORTED_BY_CALLBACK) {
    response.failure = Failure::cancelled;
    response.error = "stopped while waiting for the answer";
  } else if (rc == CURLE_OPERATION_TIMEDOUT) {
    response.failure = Failure::timeout;
    // A reply that began (a stream) and did not finish is not "no answer".
    response.error =
        (response.status > 0 ? "answer incomplete after " : "no answer within ") + std::to_string(timeout_ms) + " ms";
  } else {
    response.failure = Failure::network;
    response.error = errbuf[0] ? std::string(errbuf) : std::string(curl_easy_strerror(rc));
  }
  return response;
}

}  // namespace vita::http
