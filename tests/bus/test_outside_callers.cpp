// Processes outside a pipeline against its tcp sockets: a whole session runs in a child
// `vita run` while this test, with ZeroMQ contexts of its own, calls every service and
// subscribes to every publisher it can find listening in the child (as `ss` would).
#include <vita/message.hpp>
#include <vita/messages.hpp>

#include <vita_test/records.hpp>
#include <vita_test/temp_dir.hpp>

#include <nlohmann/json.hpp>
#include <zmq.hpp>

#include <catch2/catch.hpp>

#include <fcntl.h>
#include <poll.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

using Catch::Contains;
using nlohmann::json;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

const fs::path kPipeline = fs::path(VITA_SOURCE_DIR) / "configs" / "pipelines" / "vita-prescripted.toml";

// A child process with its stdin and its stdout+stderr on pipes.
struct Child {
  pid_t pid = -1;
  int in = -1;
  int out = -1;
  std::string output;

  explicit Child(const std::vector<std::string>& argv) {
    int to_child[2], from_child[2];
    REQUIRE(::pipe(to_child) == 0);
    REQUIRE(::pipe(from_child) == 0);
    pid = ::fork();
    REQUIRE(pid >= 0);
    if (pid == 0) {
      ::dup2(to_child[0], 0);
      ::dup2(from_child[1], 1);
      ::dup2(from_child[1], 2);
      ::close(to_child[1]);
      ::close(from_child[0]);
      ::setenv("VITA_PLUGIN_PATH", "", 1);
      std::vector<char*> args;
      for (const auto& a : argv) args.push_back(const_cast<char*>(a.c_str()));
      args.push_back(nullptr);
      ::execv(args[0], args.data());
      ::_exit(127);
    }
    ::close(to_child[0]);
    ::close(from_child[1]);
    in = to_child[1];
    out = from_child[0];
    ::fcntl(out, F_SETFL, O_NONBLOCK);
  }
  ~Child() {
    if (in >= 0) ::close(in);
    if (out >= 0) ::close(out);
    if (pid > 0) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
  // Reads what the child wrote, waiting up to `wait` for more. False at end of output.
  bool read_some(std::chrono::milliseconds wait) {
    pollfd p{out, POLLIN, 0};
    ::poll(&p, 1, static_cast<int>(wait.count()));
    char buf[4096];
    const ssize_t n = ::read(out, buf, sizeof buf);
    if (n > 0) output.append(buf, static_cast<std::size_t>(n));
    return n != 0;
  }
  bool wait_for_output(const std::string& text, std::chrono::seconds limit) {
    const auto until = Clock::now() + limit;
    while (output.find(text) == std::string::npos) {
      if (Clock::now() > until || !read_some(std::chrono::milliseconds(100))) return false;
    }
    return true;
  }
  void write_all(const std::string& text) {
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(in, text.data() + done, text.size() - done);
      REQUIRE(n > 0);
      done += static_cast<std::size_t>(n);
    }
  }
  // Ends its input and waits for it to exit; a child still running after `limit` is killed
  // (a bound on a hang, not a timing): -1 then, or when a signal ended it.
  int finish(std::chrono::seconds limit) {
    ::close(in);
    in = -1;
    const auto until = Clock::now() + limit;
    while (Clock::now() < until && read_some(std::chrono::milliseconds(200))) {
    }
    int status = 0;
    if (::waitpid(pid, &status, WNOHANG) == 0) {
      output += "\n(test: still running after " + std::to_string(limit.count()) + " s, killed)\n";
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
    }
    pid = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
};

// The TCP ports process `pid` listens on: its socket inodes matched in /proc/<pid>/net/tcp.
std::vector<int> listening_ports(pid_t pid) {
  std::set<unsigned long> inodes;
  const fs::path fds = fs::path("/proc") / std::to_string(pid) / "fd";
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(fds, ec)) {
    const std::string target = fs::read_symlink(e.path(), ec).string();
    if (target.rfind("socket:[", 0) == 0) inodes.insert(std::stoul(target.substr(8)));
  }
  std::vector<int> ports;
  std::ifstream table(fs::path("/proc") / std::to_string(pid) / "net" / "tcp");
  std::string line;
  std::getline(table, line);  // the column names
  while (std::getline(table, line)) {
    std::istringstream s(line);
    std::string slot, local, remote, state, queues, timer, retransmits, uid, timeout;
    unsigned long inode = 0;
    s >> slot >> local >> remote >> state >> queues >> timer >> retransmits >> uid >> timeout >> inode;
    if (state == "0A" && inodes.count(inode))  // 0A: LISTEN
      ports.push_back(std::stoi(local.substr(local.find(':') + 1), nullptr, 16));
  }
  return ports;
}

// One socket of an outsider, with a monitor that says how its connection attempt ended.
struct Outsider {
  std::string what;
  zmq::socket_t socket;
  zmq::socket_t monitor;
  bool settled = false;   // its handshake succeeded or failed
  bool admitted = false;  // it succeeded
  int received = 0;       // messages (replies or published ones) that reached it
  bool sent = false;      // a REQ's request was queued: only then may it read
};

// A valid request of the kind every service of the session reads: an envelope with a
// record body, as the bus's own callers frame it (call id, envelope).
std::vector<zmq::message_t> valid_request() {
  vita::msg::Record r;
  r.fields = {{"text", "I am not part of this session"}};
  const vita::Message m = r.to_message();
  std::vector<std::uint8_t> envelope;
  vita::encode_envelope(m, envelope);
  std::vector<zmq::message_t> frames;
  const std::uint64_t id = 1;
  frames.emplace_back(&id, sizeof id);
  frames.emplace_back(envelope.data(), envelope.size());
  return frames;
}

void make_outsiders(zmq::context_t& ctx, int port, const char* keys, std::vector<Outsider>& out) {
  const std::string address = "tcp://127.0.0.1:" + std::to_string(port);
  for (const auto type : {zmq::socket_type::dealer, zmq::socket_type::req, zmq::socket_type::sub}) {
    Outsider o;
    o.what = std::string(type == zmq::socket_type::sub   ? "SUB"
                         : type == zmq::socket_type::req ? "REQ"
                                                         : "DEALER") +
             " with " + keys + " to " + address;
    o.socket = zmq::socket_t(ctx, type);
    o.socket.set(zmq::sockopt::linger, 0);
    o.socket.set(zmq::sockopt::reconnect_ivl, -1);  // one attempt each: refusals are countable
    if (std::string(keys) == "wrong keys") {
      char server_public[41], server_secret[41], public_key[41], secret_key[41];
      REQUIRE(zmq_curve_keypair(server_public, server_secret) == 0);
      REQUIRE(zmq_curve_keypair(public_key, secret_key) == 0);
      o.socket.set(zmq::sockopt::curve_serverkey, std::string(server_public));
      o.socket.set(zmq::sockopt::curve_publickey, std::string(public_key));
      o.socket.set(zmq::sockopt::curve_secretkey, std::string(secret_key));
    }
    const std::string monitor_address = "inproc://outsider-" + std::to_string(out.size());
    REQUIRE(zmq_socket_monitor(o.socket.handle(), monitor_address.c_str(),
                               ZMQ_EVENT_HANDSHAKE_SUCCEEDED | ZMQ_EVENT_HANDSHAKE_FAILED_NO_DETAIL |
                                   ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL | ZMQ_EVENT_HANDSHAKE_FAILED_AUTH |
                                   ZMQ_EVENT_DISCONNECTED) == 0);
    o.monitor = zmq::socket_t(ctx, zmq::socket_type::pair);
    o.monitor.connect(monitor_address);
    if (type == zmq::socket_type::sub) o.socket.set(zmq::sockopt::subscribe, "");
    o.socket.connect(address);
    // Queued on the connection as it is made; not waiting: a refused one has no peer to take it.
    if (type == zmq::socket_type::dealer) {
      auto frames = valid_request();
      if (o.socket.send(frames[0], zmq::send_flags::sndmore | zmq::send_flags::dontwait))
        (void)o.socket.send(frames[1], zmq::send_flags::dontwait);
    } else if (type == zmq::socket_type::req) {
      auto frames = valid_request();
      // With no connection yet the REQ has no pipe to queue on (EAGAIN), and a REQ that has
      // not sent must not read.
      o.sent = o.socket.send(frames[1], zmq::send_flags::dontwait).has_value();
    }
    out.push_back(std::move(o));
  }
}

// Reads what reached the outsiders and how their handshakes ended.
void poll_outsiders(std::vector<Outsider>& outsiders) {
  for (auto& o : outsiders) {
    zmq::message_t m;
    while (o.monitor.recv(m, zmq::recv_flags::dontwait)) {
      std::uint16_t event = 0;
      if (m.size() >= 2) std::memcpy(&event, m.data(), sizeof event);
      if (m.more()) (void)o.monitor.recv(m, zmq::recv_flags::none);
      o.settled = true;
      if (event == ZMQ_EVENT_HANDSHAKE_SUCCEEDED) o.admitted = true;
    }
    // A REQ takes one reply, then refuses to read until it sends again.
    const bool req = o.socket.get(zmq::sockopt::type) == ZMQ_REQ;
    if (req && !o.sent) continue;
    while ((!req || o.received == 0) && o.socket.recv(m, zmq::recv_flags::dontwait))
      if (!m.more()) ++o.received;
  }
}

std::uint64_t refused_at_stop(const std::string& output) {
  const std::regex line(R"(bus: refused (\d+) connection)");
  std::smatch found;
  if (!std::regex_search(output, found, line)) return 0;
  return std::stoull(found[1]);
}

}  // namespace

TEST_CASE("processes outside a tcp session can neither call its services nor read its streams", "[bus][security]") {
  vita::test::TempDir dir;
  Child session({VITA_EXE, "run", kPipeline.string(), "--coachee", "P01", "--week", "1", "--set",
                 "session.records=\"" + (dir.path() / "records").string() + "\"", "--set",
                 "pipeline.transport=\"tcp\""});
  // The coach's first line: every socket is bound and the session waits for an answer.
  REQUIRE(session.wait_for_output("coach:", std::chrono::seconds(60)));
  const std::vector<int> ports = listening_ports(session.pid);
  INFO(session.output);
  REQUIRE(ports.size() >= 4);  // the session's services and publishers

  zmq::context_t no_keys(1), wrong_keys(1);  // before the sockets: they close first
  std::vector<Outsider> outsiders;
  for (const int port : ports) {
    make_outsiders(no_keys, port, "no keys", outsiders);
    make_outsiders(wrong_keys, port, "wrong keys", outsiders);
  }
  // Each outsider's one attempt ends one way or the other (a bound on the wait, not a timing).
  const auto until = Clock::now() + std::chrono::seconds(30);
  auto all_settled = [&] {
    for (const auto& o : outsiders)
      if (!o.settled) return false;
    return true;
  };
  while (!all_settled() && Clock::now() < until) {
    poll_outsiders(outsiders);
    session.read_some(std::chrono::milliseconds(20));
  }
  // The session goes on to its end; the outsiders stay connected as far as they got.
  session.write_all(vita::test::kEightAnswers);
  const int status = session.finish(std::chrono::seconds(60));
  poll_outsiders(outsiders);

  INFO(session.output);
  for (const auto& o : outsiders) {
    INFO(o.what);
    CHECK(o.settled);
    CHECK_FALSE(o.admitted);
    CHECK(o.received == 0);
  }
  CHECK(status == 0);
  CHECK_THAT(session.output, Contains("see you next week"));

  std::vector<fs::path> records;
  for (const auto& e : fs::directory_iterator(dir.path() / "records" / "P01")) records.push_back(e.path());
  REQUIRE(records.size() == 1);
  const json meta = vita::test::read_json(records[0] / "session.json");
  CHECK(meta["end_reason"] == "completed");
  const auto turns = vita::test::turns_of(records[0]);
  CHECK(turns.size() == 8);  // the coachee's eight answers, nothing of the outsiders'
  for (std::size_t i = 0; i < turns.size(); ++i) {
    INFO("turn " << i);
    CHECK(turns[i]["turn"] == i);
    CHECK_THAT(turns[i].dump(), !Contains("not part of this session"));
  }
  // Every attempt was counted (each outsider tried once) and the count reported at stop.
  CHECK(refused_at_stop(session.output) >= outsiders.size());
  CHECK_THAT(session.output, Contains("bus: refused a connection from tcp://127.0.0.1:"));
}
