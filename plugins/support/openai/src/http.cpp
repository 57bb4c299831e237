#include <vita_openai/http.hpp>

#include <curl/curl.h>

#include <algorithm>
#include <cctype>
#include <cstdlib>
#include <mutex>
#include <stdexcept>
#include <string>

namespace vita::openai {

namespace {

struct Transfer {
  CURL* curl = nullptr;
  const DataHandler* on_data = nullptr;
  HttpResponse* response = nullptr;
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
  if (t.response->body.size() + n > HttpClient::kMaxBody) {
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

// A server on this machine (Ollama, llama.cpp, a test server) is never reached through the
// proxy that http_proxy/https_proxy name for the cloud API; the lab's own no_proxy is kept.
const std::string& no_proxy_list() {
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

HttpClient::HttpClient() {
  global_init();
  curl_ = curl_easy_init();
  if (!curl_) throw std::runtime_error("curl_easy_init failed");
}

HttpClient::~HttpClient() { curl_easy_cleanup(static_cast<CURL*>(curl_)); }

HttpResponse HttpClient::post(const HttpRequest& request, const DataHandler& on_data) {
  CURL* curl = static_cast<CURL*>(curl_);
  // reset() clears options but keeps the connection cache, so keep-alive survives.
  curl_easy_reset(curl);

  HttpResponse response;
  Transfer t;
  t.curl = curl;
  t.on_data = &on_data;
  t.response = &response;

  curl_slist* headers = nullptr;
  for (const auto& [name, value] : request.headers) {
    const std::string line = name + ": " + value;
    headers = curl_slist_append(headers, line.c_str());
  }
  // Without this curl announces "Expect: 100-continue" for larger bodies and then waits up
  // to a second for a server that never answers it: pure latency.
  headers = curl_slist_append(headers, "Expect:");

  char errbuf[CURL_ERROR_SIZE] = {0};
  const long timeout_ms = std::max<long>(1, static_cast<long>(request.timeout.count()));
  curl_easy_setopt(curl, CURLOPT_URL, request.url.c_str());
  curl_easy_setopt(curl, CURLOPT_POST, 1L);
  curl_easy_setopt(curl, CURLOPT_POSTFIELDS, request.body.data());
  curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(request.body.size()));
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);  // timeouts without SIGALRM: nodes are threads
  curl_easy_setopt(curl, CURLOPT_TCP_NODELAY, 1L);
  // No Accept-Encoding: a compressed event stream may be buffered by the server or a proxy,
  // which would hold back the first sentence; the bodies are small anyway.
  curl_easy_setopt(curl, CURLOPT_USERAGENT, "vita-openai/0.1");
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, &on_body);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &t);
  curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, errbuf);
  curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http,https");
  curl_easy_setopt(curl, CURLOPT_NOPROXY, no_proxy_list().c_str());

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
    response.failure = HttpFailure::too_large;
    response.error = "reply body larger than " + std::to_string(kMaxBody) + " bytes";
  } else if (t.handler_stopped) {
    response.failure = HttpFailure::aborted;
    response.error = "stopped reading the reply";
  } else if (rc == CURLE_OPERATION_TIMEDOUT) {
    response.failure = HttpFailure::timeout;
    response.error = "no complete reply within " + std::to_string(timeout_ms) + " ms";
  } else {
    response.failure = HttpFailure::network;
    response.error = errbuf[0] ? std::string(errbuf) : std::string(curl_easy_strerror(rc));
  }
  return response;
}

}  // namespace vita::openai
