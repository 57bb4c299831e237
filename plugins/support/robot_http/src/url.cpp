#include <vita_robot_http/url.hpp>

#include <charconv>
#include <stdexcept>

namespace vita::robot_http {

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

http::Options http_options() {
  http::Options o;
  o.user_agent = "vita-robot-http/0.1";
  o.proxy = http::Proxy::never;
  o.max_body = 1024 * 1024;  // a robot's answers are small
  return o;
}

}  // namespace vita::robot_http
