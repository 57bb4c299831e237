// A robot's HTTP API on the lab's network (Misty's REST API, Furhat's Remote API): its
// address, its query values, and the settings of the client (vita_http) that calls it.
#pragma once

#include <vita_http/client.hpp>

#include <string>
#include <string_view>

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

// Never through a proxy (a robot is on the lab's own network), and small answers only.
http::Options http_options();

}  // namespace vita::robot_http
