#include <vita_robot_http/http.hpp>

#include <curl/curl.h>

#include <algorithm>
#include <charconv>
#include <mutex>
#include <stdexcept>

namespace vita::robot_http {

namespace {

struct Transfer {
  Response* response = nullptr;
  std::stop_token stop;
  bool too_large = false;
};

std::size_t on_body(char* data, std::size_t size, std::size_t count, void* user) {
  auto& t = *static_cast<Transfer*>(user);
  const std::size_t n = size * count;
  if (t.response->body.size() + n > Client::kMaxBody) {
    t.too_large = true;
    return 0;
  }
  t.response->body.append(data, n);
  return n;
}

// Called by curl at least once a second while a transfer waits: a non-zero return aborts it.
int on_progress(void* user, curl_off_t, curl_off_t, curl_off_t, curl_off_t) {
  return static_cast<Transfer*>(user)->stop.stop_requested() ? 1 : 0;
}

void global_init() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (curl_global_init(CURL_GLOBAL_DEFAULT) != CURLE_OK) throw std::runtime_error("curl_global_init failed");
  });
}

}  // namespace

std::string Url::text() const { return "http://" + host + ":" + std::to_string(port) + path; }

Url parse_url(std::string_view text, unsigned short default_port) {
  const auto bad = [&](const std::string& why) {
    return std::invalid_argument("\"" + std::string(text) + "\": " + why + " (expected http://HOST[:PORT][/PATH])");
  };
  constexpr std::string_view scheme = "http://";
  if (text.substr(0, scheme.size()) != scheme) throw bad("not an http:// URL");
  std::string_view rest = text.substr(scheme.size());
  const auto slash = rest.find('/');
  std::string_view authority = rest.substr(0, slash);
  std::string_view path = slash == std::string_view::npos ? std::string_view() : rest.substr(slash);
  if (path.find_first_of("?#") != std::string_view::npos) throw bad("a query or fragment has no place here");
  while (!path.empty() && path.back() == '/') path.remove_suffix(1);
  if (authority.find('@') != std::string_view::npos) throw bad("user names are not supported");
  Url url;
  url.port = default_port;
  const auto colon = authority.rfind(':');
  if (colon != std::string_view::npos && authority.find(']') == std::string_view::npos) {
    const std::string_view port = authority.substr(colon + 1);
    unsigned value = 0;
    const auto [end, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
    if (port.empty() || ec != std::errc() || end != port.data() + port.size() || value == 0 || value > 65535)
      throw bad("the port must be a number from 1 to 65535");
    url.port = static_cast<unsigned short>(value);
    authority = authority.substr(0, colon);
  }
  if (authority.empty()) throw bad("no host");
  url.host = std::string(authority);
  url.path = std::string(path);
  return url;
}

std::string query_escape(std::string_view text) {
  static constexpr char hex[] = "0123456789ABCDEF";
  std::string out;
  out.reserve(text.size() * 3);
  for (const unsigned char c : text) {
    if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' || c == '.' ||
        c == '_' || c == '~') {
      out += static_cast<char>(c);
    } else {
      out += '%';
      out += hex[c >> 4];
      out += hex[c & 0xF];
    }
  }
  return out;
}

std::string Response::describe() const {
  if (ok()) return {};
  if (failure != Failure::none) return error;
  std::string text = body.substr(0, 200);
  std::replace(text.begin(), text.end(), '\n', ' ');
  return "HTTP " + std::to_string(status) + (text.empty() ? "" : ": " + text);
}

Client::Client() {
  global_init();
  curl_ = curl_easy_init();
  if (!curl_) throw std::runtime_error("curl_easy_init failed");
}

Client::~Client() { curl_easy_cleanup(static_cast<CURL*>(curl_)); }

Response Client::send(const Request& request, std::stop_token stop) {
  CURL* curl = static_cast<CURL*>(curl_);
  curl_easy_reset(curl);  // keeps the connection cache

  Response response;
  Transfer t{&response, std::move(stop)};
  curl_slist* headers = nullptr;
  if (!request.content_type.empty())
    headers = curl_slist_append(headers, ("Content-Type: " + request.content_type).c_str());
  // No "Expect: 100-continue" wait: a robot's server may never answer it.
  headers = curl_slist_append(headers, "Expect:");

  char errbuf[CURL_ERROR_SIZE] = {0};
  const long timeout_ms = std::max<long>(1, static_cast<long>(request.timeout.count()));
  curl_easy_setopt(curl, CURLOPT_URL, request.url.c_str());
  curl_easy_setopt(curl, CURLOPT_CUSTOMREQUEST, request.method.c_str());
  if (request.method == "GET") {
    curl_easy_setopt(curl, CURLOPT_HTTPGET, 1L);
  } else {
    // POST with a body, which may be empty: Furhat's calls carry their values in the query.
    curl_easy_setopt(curl, CURLOPT_POSTFIELDS, request.body.data());
    curl_easy_setopt(curl, CURLOPT_POSTFIELDSIZE_LARGE, static_cast<curl_off_t>(request.body.size()));
  }
  curl_easy_setopt(curl, CURLOPT_HTTPHEADER, headers);
  curl_easy_setopt(curl, CURLOPT_TIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_CONNECTTIMEOUT_MS, timeout_ms);
  curl_easy_setopt(curl, CURLOPT_NOSIGNAL, 1L);  // nodes are threads: no SIGALRM
  curl_easy_setopt(curl, CURLOPT_TCP_NODELAY, 1L);
  curl_easy_setopt(curl, CURLOPT_USERAGENT, "vita-robot-http/0.1");
  curl_easy_setopt(curl, CURLOPT_WRITEFUNCTION, &on_body);
  curl_easy_setopt(curl, CURLOPT_WRITEDATA, &t);
  curl_easy_setopt(curl, CURLOPT_NOPROGRESS, 0L);
  curl_easy_setopt(curl, CURLOPT_XFERINFOFUNCTION, &on_progress);
  curl_easy_setopt(curl, CURLOPT_XFERINFODATA, &t);
  curl_easy_setopt(curl, CURLOPT_ERRORBUFFER, errbuf);
  curl_easy_setopt(curl, CURLOPT_PROTOCOLS_STR, "http");
  // A robot is on the lab's own network: never through the proxy that http_proxy names.
  curl_easy_setopt(curl, CURLOPT_NOPROXY, "*");

  const CURLcode rc = curl_easy_perform(curl);
  curl_slist_free_all(headers);
  curl_easy_getinfo(curl, CURLINFO_RESPONSE_CODE, &response.status);
  if (rc == CURLE_OK) return response;
  if (rc == CURLE_ABORTED_BY_CALLBACK) {
    response.failure = Failure::cancelled;
    response.error = "stopped while waiting for the robot";
  } else if (rc == CURLE_OPERATION_TIMEDOUT) {
    response.failure = Failure::timeout;
    response.error = "no answer within " + std::to_string(timeout_ms) + " ms";
  } else {
    response.failure = Failure::network;
    response.error = t.too_large ? "reply larger than " + std::to_string(kMaxBody) + " bytes"
                     : errbuf[0] ? std::string(errbuf)
                                 : std::string(curl_easy_strerror(rc));
  }
  return response;
}

}  // namespace vita::robot_http
