#include "face_server.hpp"

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>

#include <atomic>
#include <chrono>
#include <deque>
#include <set>
#include <stdexcept>
#include <thread>

#include <fcntl.h>

namespace vita_web_face {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

namespace {

// A page that does not read its messages (a frozen tab) is dropped rather than holding an
// ever-growing queue; it reconnects and gets the whole state when it wakes.
constexpr std::size_t kMaxQueuedMessages = 1000;

std::int64_t steady_now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// Whether a Host header ("127.0.0.1:8090", "localhost", "[::1]:8090") names this machine's
// loopback interface.
bool is_loopback_host(std::string host) {
  if (!host.empty() && host.front() == '[') {
    host = host.substr(1, host.find(']') == std::string::npos ? std::string::npos : host.find(']') - 1);
  } else if (const auto colon = host.rfind(':'); colon != std::string::npos) {
    host.resize(colon);
  }
  if (host == "localhost") return true;
  beast::error_code ec;
  const auto address = asio::ip::make_address(host, ec);
  return !ec && address.is_loopback();
}

}  // namespace

struct FaceServer::Impl {
  class Page;
  class HttpSession;

  // Declared first, destroyed last: the handlers it still holds own sessions, whose
  // destructors touch nothing here.
  asio::io_context ioc{1};
  tcp::acceptor acceptor{ioc};
  std::map<std::string, PageFile> files;
  std::function<void(const std::string&)> log;
  std::thread thread;
  std::atomic<int> connected{0};
  bool loopback = true;  // listening on a loopback address only
  // On the server's thread only.
  nlohmann::json state = nlohmann::json::object();
  std::set<std::shared_ptr<Page>> pages;

  void accept();
  std::string state_message() const;
  void broadcast(const std::shared_ptr<const std::string>& text);
};

class FaceServer::Impl::Page : public std::enable_shared_from_this<Page> {
 public:
  Page(tcp::socket socket, Impl& server) : ws_(std::move(socket)), server_(server) {}

  void accept(http::request<http::string_body> request) {
    ws_.set_option(websocket::stream_base::timeout::suggested(beast::role_type::server));
    ws_.async_accept(request, [self = shared_from_this()](beast::error_code ec) {
      if (ec) return;
      self->server_.pages.insert(self);
      const int n = ++self->server_.connected;
      self->server_.log("a page connected (" + std::to_string(n) + " now)");
      self->send(std::make_shared<const std::string>(self->server_.state_message()));
      self->read();
    });
  }

  void send(std::shared_ptr<const std::string> text) {
    if (closed_) return;
    if (queue_.size() >= kMaxQueuedMessages) {
      drop("it did not read " + std::to_string(kMaxQueuedMessages) + " messages");
      return;
    }
    queue_.push_back(std::move(text));
    if (queue_.size() == 1) write_next();
  }

  void close() {
    if (closed_) return;
    closed_ = true;
    beast::error_code ec;
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

 private:
  void read() {
    // The page sends nothing the server needs; reading keeps the close handshake and the
    // pings working, and tells when the page is gone.
    ws_.async_read(in_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->drop(ec == websocket::error::closed ? "" : ec.message());
        return;
      }
      self->in_.consume(self->in_.size());
      self->read();
    });
  }

  void write_next() {
    ws_.text(true);
    ws_.async_write(asio::buffer(*queue_.front()), [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) {
        self->drop(ec.message());
        return;
      }
      self->queue_.pop_front();
      if (!self->queue_.empty()) self->write_next();
    });
  }

  void drop(const std::string& why) {
    auto self = shared_from_this();
    if (server_.pages.erase(self) == 0) return;
    const int n = --server_.connected;
    server_.log("a page went away" + (why.empty() ? std::string() : " (" + why + ")") + " (" + std::to_string(n) +
                " now)");
    queue_.clear();
    close();
  }

  websocket::stream<beast::tcp_stream> ws_;
  Impl& server_;
  beast::flat_buffer in_;
  std::deque<std::shared_ptr<const std::string>> queue_;
  bool closed_ = false;
};

class FaceServer::Impl::HttpSession : public std::enable_shared_from_this<HttpSession> {
 public:
  HttpSession(tcp::socket socket, Impl& server) : stream_(std::move(socket)), server_(server) {}

  void read() {
    request_ = {};
    stream_.expires_after(std::chrono::seconds(30));
    http::async_read(stream_, buffer_, request_, [self = shared_from_this()](beast::error_code ec, std::size_t) {
      if (ec) return;  // closed, timed out or not HTTP: nothing to answer
      self->answer();
    });
  }

 private:
  void answer() {
    if (websocket::is_upgrade(request_) && request_.target() == "/ws") {
      // The lines quote what the coachee said: only the face's own page may read them. A page
      // of another site in the same browser sends its own Origin; one that reaches us by DNS
      // rebinding (its name pointed at 127.0.0.1) sends a Host that is not ours.
      const std::string host(request_[http::field::host]), origin(request_[http::field::origin]);
      std::string refused;
      if (!origin.empty() && origin != "http://" + host && origin != "https://" + host)
        refused = "a page of " + origin + " may not connect";
      else if (server_.loopback && !is_loopback_host(host))
        refused = "host " + host + " is not this machine's loopback address";
      if (refused.empty()) {
        stream_.expires_never();
        std::make_shared<Page>(stream_.release_socket(), server_)->accept(std::move(request_));
        return;
      }
      server_.log("refused a connection: " + refused);
      respond(http::status::forbidden, refused + "\n");
      return;
    }
    serve_file();
  }

  void respond(http::status status, std::string text) {
    auto response = std::make_shared<http::response<http::string_body>>(status, request_.version());
    response->set(http::field::server, "vita actuator.web_face");
    response->set(http::field::content_type, "text/plain");
    response->keep_alive(false);
    response->body() = std::move(text);
    response->prepare_payload();
    send(response);
  }

  void serve_file() {
    auto response = std::make_shared<http::response<http::string_body>>();
    response->version(request_.version());
    response->keep_alive(request_.keep_alive());
    response->set(http::field::server, "vita actuator.web_face");
    // The page must never come from a cache: after an update a browser would run an old
    // script against the new protocol.
    response->set(http::field::cache_control, "no-store");
    std::string target(request_.target());
    if (const auto q = target.find('?'); q != std::string::npos) target.resize(q);
    const auto file = server_.files.find(target);
    if (request_.method() != http::verb::get && request_.method() != http::verb::head) {
      response->result(http::status::method_not_allowed);
      response->set(http::field::allow, "GET, HEAD");
      response->set(http::field::content_type, "text/plain");
      response->body() = "only GET and HEAD\n";
    } else if (file == server_.files.end()) {
      response->result(http::status::not_found);
      response->set(http::field::content_type, "text/plain");
      response->body() = "no such file: " + target + "\n";
    } else {
      response->result(http::status::ok);
      response->set(http::field::content_type, file->second.content_type);
      if (request_.method() == http::verb::get) response->body() = file->second.body;
    }
    response->prepare_payload();
    if (request_.method() == http::verb::head)
      response->content_length(file == server_.files.end() ? 0 : file->second.body.size());
    send(response);
  }

  void send(const std::shared_ptr<http::response<http::string_body>>& response) {
    http::async_write(stream_, *response, [self = shared_from_this(), response](beast::error_code ec, std::size_t) {
      if (ec) return;
      if (response->keep_alive()) {
        self->read();
      } else {
        beast::error_code ignored;
        self->stream_.socket().shutdown(tcp::socket::shutdown_send, ignored);
      }
    });
  }

  beast::tcp_stream stream_;
  Impl& server_;
  beast::flat_buffer buffer_;
  http::request<http::string_body> request_;
};

void FaceServer::Impl::accept() {
  acceptor.async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (ec == asio::error::operation_aborted || !acceptor.is_open()) return;
    if (!ec) std::make_shared<HttpSession>(std::move(socket), *this)->read();
    accept();
  });
}

std::string FaceServer::Impl::state_message() const {
  nlohmann::json message = state;
  message["type"] = "state";
  if (auto speech = message.find("playing"); speech != message.end() && speech->is_object()) {
    if (auto started = speech->find("started_steady_ns"); started != speech->end()) {
      if (started->is_number()) (*speech)["elapsed_s"] = double(steady_now_ns() - started->get<std::int64_t>()) / 1e9;
      speech->erase("started_steady_ns");
    }
  }
  return message.dump();
}

void FaceServer::Impl::broadcast(const std::shared_ptr<const std::string>& text) {
  // A copy: a page that fails while being sent to leaves the set.
  const auto now = pages;
  for (const auto& page : now) page->send(text);
}

FaceServer::FaceServer(const std::string& host, unsigned short port, std::map<std::string, PageFile> files,
                       std::function<void(const std::string&)> log)
    : impl_(std::make_unique<Impl>()) {
  impl_->files = std::move(files);
  impl_->log = std::move(log);
  beast::error_code ec;
  const auto address = asio::ip::make_address(host, ec);
  if (ec) throw std::invalid_argument("\"" + host + "\" is not an IP address (" + ec.message() + ")");
  impl_->loopback = address.is_loopback();
  const tcp::endpoint endpoint(address, port);
  auto& a = impl_->acceptor;
  a.open(endpoint.protocol(), ec);
  // A restarted face takes its port back at once, so the pages find it again at their URL.
  if (!ec) a.set_option(asio::socket_base::reuse_address(true), ec);
  // Not inherited by programs the process starts (a node running a tool): a child holding
  // the socket would keep the port after the face has stopped.
  if (!ec && ::fcntl(a.native_handle(), F_SETFD, FD_CLOEXEC) != 0)
    ec = beast::error_code(errno, boost::system::generic_category());
  if (!ec) a.bind(endpoint, ec);
  if (!ec) a.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) throw std::runtime_error("cannot listen on " + host + ":" + std::to_string(port) + ": " + ec.message());
}

FaceServer::~FaceServer() { stop(); }

unsigned short FaceServer::port() const { return impl_->acceptor.local_endpoint().port(); }

void FaceServer::start() {
  if (impl_->thread.joinable()) return;
  impl_->accept();
  impl_->thread = std::thread([impl = impl_.get()] { impl->ioc.run(); });
}

void FaceServer::stop() {
  if (!impl_->thread.joinable()) return;
  // The pages see their connection close and begin reconnecting; what was in flight is
  // abandoned, so a handshake that never ends cannot hold the pipeline's stop.
  asio::post(impl_->ioc, [impl = impl_.get()] {
    beast::error_code ec;
    impl->acceptor.close(ec);
    for (const auto& page : impl->pages) page->close();
    impl->pages.clear();
    impl->connected = 0;
    impl->ioc.stop();
  });
  impl_->thread.join();
}

void FaceServer::publish(nlohmann::json message, nlohmann::json state) {
  auto text = message.is_null() ? nullptr : std::make_shared<const std::string>(message.dump());
  asio::post(impl_->ioc, [impl = impl_.get(), text = std::move(text), state = std::move(state)]() mutable {
    impl->state = std::move(state);
    if (text) impl->broadcast(text);
  });
}

int FaceServer::connections() const { return impl_->connected.load(); }

}  // namespace vita_web_face
