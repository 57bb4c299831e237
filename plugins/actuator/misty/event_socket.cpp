#include "event_socket.hpp"

#include <utility>  // before Boost.Asio, whose awaitable.hpp uses std::exchange without it

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/websocket.hpp>

#include <functional>
#include <stop_token>

namespace vita_misty {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace websocket = beast::websocket;
using tcp = asio::ip::tcp;

struct EventSocket::Impl {
  using Stream = websocket::stream<beast::tcp_stream>;

  std::string host, target, subscribe;
  unsigned short port;
  std::chrono::milliseconds connect_timeout;

  asio::io_context io;
  asio::executor_work_guard<asio::io_context::executor_type> work{io.get_executor()};
  tcp::resolver resolver{io};
  std::unique_ptr<Stream> ws;  // a new one per connection: a closed stream cannot be reused
  beast::flat_buffer buffer;
  std::thread thread;

  mutable std::mutex mutex;
  std::condition_variable changed;
  State state = State::idle;
  std::string error;
  std::deque<std::string> messages;
  static constexpr std::size_t kMaxQueued = 256;  // old events nobody waited for are dropped

  void set(State s, const std::string& why = {}) {
    {
      std::lock_guard<std::mutex> lock(mutex);
      state = s;
      if (!why.empty()) error = why;
    }
    changed.notify_all();
  }

  void fail(const char* what, const beast::error_code& ec) {
    set(State::down, std::string(what) + ": " + ec.message());
    if (ws) {
      beast::error_code ignored;
      beast::get_lowest_layer(*ws).socket().close(ignored);
    }
  }

  // Runs on the io thread.
  void start() {
    ws = std::make_unique<Stream>(io);
    buffer.clear();
    resolver.async_resolve(host, std::to_string(port), [this](beast::error_code ec, tcp::resolver::results_type r) {
      if (ec) return fail("resolve", ec);
      beast::get_lowest_layer(*ws).expires_after(connect_timeout);
      beast::get_lowest_layer(*ws).async_connect(r, [this](beast::error_code ec2, const tcp::endpoint&) {
        if (ec2) return fail("connect", ec2);
        // The handshake and the subscription are bounded by the same deadline; after them
        // the WebSocket's own timeouts apply (a dead peer is noticed by its idle timeout).
        ws->async_handshake(host + ":" + std::to_string(port), target, [this](beast::error_code ec3) {
          if (ec3) return fail("handshake", ec3);
          ws->text(true);
          ws->async_write(asio::buffer(subscribe), [this](beast::error_code ec4, std::size_t) {
            if (ec4) return fail("subscribe", ec4);
            beast::get_lowest_layer(*ws).expires_never();
            auto opt = websocket::stream_base::timeout::suggested(beast::role_type::client);
            opt.keep_alive_pings = true;
            opt.idle_timeout = std::chrono::seconds(30);
            ws->set_option(opt);
            set(State::open);
            read();
          });
        });
      });
    });
  }

  void read() {
    ws->async_read(buffer, [this](beast::error_code ec, std::size_t) {
      if (ec) return fail("read", ec);
      {
        std::lock_guard<std::mutex> lock(mutex);
        messages.push_back(beast::buffers_to_string(buffer.data()));
        if (messages.size() > kMaxQueued) messages.pop_front();
      }
      buffer.consume(buffer.size());
      changed.notify_all();
      read();
    });
  }
};

EventSocket::EventSocket(std::string host, unsigned short port, std::string target, std::string subscribe,
                         std::chrono::milliseconds connect_timeout)
    : impl_(std::make_unique<Impl>()) {
  impl_->host = std::move(host);
  impl_->port = port;
  impl_->target = std::move(target);
  impl_->subscribe = std::move(subscribe);
  impl_->connect_timeout = connect_timeout;
  impl_->thread = std::thread([this] { impl_->io.run(); });
}

EventSocket::~EventSocket() {
  // Stopped, not drained: the WebSocket's idle timer would keep run() going for its whole
  // period after the socket is closed. Abandoned handlers are destroyed with the io_context,
  // and the stream's destructor closes the socket.
  impl_->io.stop();
  impl_->thread.join();
}

// Wakes a wait of the node's thread when the pipeline stops. Made before the wait takes the
// lock, and taking it itself before notifying, so that a stop between the wait's check and
// its sleep is not missed.
std::unique_ptr<std::stop_callback<std::function<void()>>> EventSocket::waker(const std::stop_token& stop) {
  return std::make_unique<std::stop_callback<std::function<void()>>>(stop, std::function<void()>([this] {
                                                                       {
                                                                         std::lock_guard<std::mutex> lock(impl_->mutex);
                                                                       }
                                                                       impl_->changed.notify_all();
                                                                     }));
}

void EventSocket::connect() {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    if (impl_->state == State::connecting || impl_->state == State::open) return;
    impl_->state = State::connecting;
  }
  asio::post(impl_->io, [this] { impl_->start(); });
}

bool EventSocket::wait_open(std::chrono::milliseconds timeout, const std::stop_token& stop) {
  const auto wake = waker(stop);
  std::unique_lock<std::mutex> lock(impl_->mutex);
  impl_->changed.wait_for(lock, timeout, [&] { return impl_->state != State::connecting || stop.stop_requested(); });
  return impl_->state == State::open;
}

EventSocket::State EventSocket::state() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->state;
}

std::string EventSocket::error() const {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  return impl_->error;
}

std::optional<std::string> EventSocket::next(std::chrono::steady_clock::time_point deadline,
                                             const std::stop_token& stop) {
  const auto wake = waker(stop);
  std::unique_lock<std::mutex> lock(impl_->mutex);
  impl_->changed.wait_until(
      lock, deadline, [&] { return !impl_->messages.empty() || impl_->state != State::open || stop.stop_requested(); });
  if (impl_->messages.empty()) return std::nullopt;
  std::string m = std::move(impl_->messages.front());
  impl_->messages.pop_front();
  return m;
}

void EventSocket::clear() {
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->messages.clear();
}

}  // namespace vita_misty
