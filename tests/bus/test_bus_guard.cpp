// Who may connect to a pipeline's sockets: CurveZMQ with the run's keys over tcp (BusGuard,
// and a Runtime's own publishers), a directory only the run's user can enter over ipc.
#include "runtime/bus_guard.hpp"
#include "runtime/endpoints.hpp"

#include "../runtime/runtime_helpers.hpp"

#include <spdlog/sinks/ostream_sink.h>
#include <spdlog/spdlog.h>

#include <sys/stat.h>

#include <cstring>
#include <sstream>

namespace rt = vita::core::rt;
using namespace vita_test;
using Catch::Contains;

namespace {

// A monitor on a client socket, read until its one connection attempt has ended.
class Attempt {
 public:
  Attempt(zmq::context_t& ctx, zmq::socket_t& socket, const std::string& name) : monitor_(ctx, zmq::socket_type::pair) {
    const std::string address = "inproc://attempt-" + name;
    REQUIRE(zmq_socket_monitor(socket.handle(), address.c_str(),
                               ZMQ_EVENT_HANDSHAKE_SUCCEEDED | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                                   ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH |
                                   ZMQ_EVENT_DISCONNECTED) == 0);
    monitor_.connect(address);
  }
  // The first event: ZMQ_EVENT_HANDSHAKE_SUCCEEDED or one of the failures (0: none within
  // the bound, which only a hang reaches).
  int outcome() {
    zmq::pollitem_t item{monitor_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::seconds(20)) == 0) return 0;
    zmq::message_t head, address;
    (void)monitor_.recv(head, zmq::recv_flags::none);
    if (head.more()) (void)monitor_.recv(address, zmq::recv_flags::none);
    std::uint16_t event = 0;
    std::memcpy(&event, head.data(), sizeof event);
    return event;
  }

 private:
  zmq::socket_t monitor_;
};

zmq::socket_t client(zmq::context_t& ctx, zmq::socket_type type) {
  zmq::socket_t s(ctx, type);
  s.set(zmq::sockopt::linger, 0);
  s.set(zmq::sockopt::reconnect_ivl, -1);  // one attempt
  return s;
}

}  // namespace

TEST_CASE("the bus guard admits the run's own clients and refuses a client with another key", "[bus][security]") {
  zmq::context_t ctx(1);
  std::ostringstream logged;
  auto log = std::make_shared<spdlog::logger>("vita", std::make_shared<spdlog::sinks::ostream_sink_mt>(logged));
  {
    rt::BusGuard guard(ctx, log);
    zmq::socket_t server(ctx, zmq::socket_type::router);
    server.set(zmq::sockopt::linger, 0);
    guard.serve(server);
    server.bind("tcp://127.0.0.1:*");
    const std::string address = server.get(zmq::sockopt::last_endpoint);

    // The run's own client: a request arrives.
    zmq::socket_t own = client(ctx, zmq::socket_type::dealer);
    Attempt own_attempt(ctx, own, "own");
    guard.join(own);
    own.connect(address);
    CHECK(own_attempt.outcome() == ZMQ_EVENT_HANDSHAKE_SUCCEEDED);
    REQUIRE(own.send(zmq::str_buffer("hello"), zmq::send_flags::none));
    zmq::message_t identity, body;
    REQUIRE(server.recv(identity, zmq::recv_flags::none));
    REQUIRE(server.recv(body, zmq::recv_flags::none));
    CHECK(body.to_string() == "hello");

    // Knows the server's key (it is public) but holds a key pair of its own: the ZAP handler
    // refuses it, and nothing of its reaches the server.
    zmq::socket_t other = client(ctx, zmq::socket_type::dealer);
    Attempt other_attempt(ctx, other, "other");
    const rt::CurveKeyPair stranger = rt::CurveKeyPair::generate();
    other.set(zmq::sockopt::curve_serverkey, guard.server_public_key());
    other.set(zmq::sockopt::curve_publickey, stranger.public_key);
    other.set(zmq::sockopt::curve_secretkey, stranger.secret_key);
    other.connect(address);
    CHECK(other_attempt.outcome() == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH);
    (void)other.send(zmq::str_buffer("let me in"), zmq::send_flags::dontwait);

    // Without CURVE at all.
    zmq::socket_t plain = client(ctx, zmq::socket_type::dealer);
    Attempt plain_attempt(ctx, plain, "plain");
    plain.connect(address);
    CHECK(plain_attempt.outcome() != ZMQ_EVENT_HANDSHAKE_SUCCEEDED);

    // The run's client is still served, and it is the only one heard from.
    REQUIRE(own.send(zmq::str_buffer("again"), zmq::send_flags::none));
    REQUIRE(server.recv(identity, zmq::recv_flags::none));
    REQUIRE(server.recv(body, zmq::recv_flags::none));
    CHECK(body.to_string() == "again");
    CHECK_FALSE(server.recv(identity, zmq::recv_flags::dontwait));

    own.close();
    other.close();
    plain.close();
    server.close();
    guard.stop();
    CHECK(guard.refused() == 2);
  }
  CHECK_THAT(logged.str(),
             Contains("refused a connection from tcp://127.0.0.1:") && Contains("its client key is not this run's"));
}

TEST_CASE("a tcp pipeline's publishers refuse subscribers from outside it and count them", "[bus][security]") {
  TempDir dir;
  const auto log = dir / "sink.log";
  const auto file = dir.write("p.toml", counter_to_sink(pipeline_header("outside", "tcp"), "rate_hz = 200.0", log));
  auto runtime = make_runtime(file);
  runtime->start();
  const auto endpoints = runtime->output_endpoints();
  REQUIRE(endpoints.size() == 1);

  zmq::context_t outside(1);
  zmq::socket_t plain = client(outside, zmq::socket_type::sub);
  zmq::socket_t keyed = client(outside, zmq::socket_type::sub);
  Attempt plain_attempt(outside, plain, "plain-sub");
  Attempt keyed_attempt(outside, keyed, "keyed-sub");
  const rt::CurveKeyPair server = rt::CurveKeyPair::generate(), mine = rt::CurveKeyPair::generate();
  keyed.set(zmq::sockopt::curve_serverkey, server.public_key);
  keyed.set(zmq::sockopt::curve_publickey, mine.public_key);
  keyed.set(zmq::sockopt::curve_secretkey, mine.secret_key);
  for (auto* s : {&plain, &keyed}) {
    s->set(zmq::sockopt::subscribe, "");
    s->connect(endpoints[0].second);
  }
  const int plain_outcome = plain_attempt.outcome();
  const int keyed_outcome = keyed_attempt.outcome();
  CHECK(plain_outcome != 0);
  CHECK(plain_outcome != ZMQ_EVENT_HANDSHAKE_SUCCEEDED);
  CHECK(keyed_outcome != 0);
  CHECK(keyed_outcome != ZMQ_EVENT_HANDSHAKE_SUCCEEDED);
  // The pipeline's own subscriber goes on receiving meanwhile.
  while (read_lines(log).size() < 20) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  runtime->request_stop("test done");
  runtime->wait();

  zmq::message_t m;
  CHECK_FALSE(plain.recv(m, zmq::recv_flags::dontwait));
  CHECK_FALSE(keyed.recv(m, zmq::recv_flags::dontwait));
  CHECK(runtime->refused_connections() == 2);
  const auto stats = runtime->input_stats();
  REQUIRE(stats.size() == 1);
  CHECK(stats[0].received >= 20);
}

TEST_CASE("ipc sockets live in a directory only the run's user can enter", "[bus][security]") {
  const mode_t before = ::umask(022);  // the usual umask, which would leave it readable to all
  rt::Endpoints endpoints(vita::core::Transport::ipc, "");
  ::umask(before);
  zmq::context_t ctx(1);
  zmq::socket_t s(ctx, zmq::socket_type::pub);
  s.set(zmq::sockopt::linger, 0);
  const std::string address = endpoints.bind(s, "node", "out");
  REQUIRE(address.rfind("ipc://", 0) == 0);
  const std::filesystem::path socket_dir = std::filesystem::path(address.substr(6)).parent_path();
  struct stat st {};
  REQUIRE(::stat(socket_dir.c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0700);
  CHECK(st.st_uid == ::geteuid());
}
