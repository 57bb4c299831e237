// test.sink: consumes anything, optionally slowly, and logs what it got (flushed per
// message) so tests can compare it with what was sent.
#include <vita/vita.hpp>

#include <fstream>
#include <thread>

namespace {

class Sink final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.sink", vita::Kind::utility, "Consumes and logs messages");
    c.input("in", "any", "Messages to log");
    c.offer("stats", "record", "record", "{received, last_n, dropped}");
    c.param("delay_ms", vita::ParamType::integer, "Time spent per message (a slow consumer)").def(0).range(0, 60000);
    c.param("log_file", vita::ParamType::string, "One line per message: n seq dropped_before type bytes").def("");
    c.param("stop_delay_ms", vita::ParamType::integer, "Time stop() takes (a node that hangs)").def(0).range(0, 600000);
    c.param("body_file", vita::ParamType::string, "One JSON line per message: its body").def("");
    return c;
  }

  void configure(const vita::Params& p) override {
    delay_ = std::chrono::milliseconds(p.get<long long>("delay_ms"));
    stop_delay_ = std::chrono::milliseconds(p.get<long long>("stop_delay_ms"));
    const auto file = p.get<std::string>("log_file");
    if (!file.empty()) {
      log_.open(file, std::ios::trunc);
      if (!log_) throw vita::ConfigError("log_file", "cannot write " + file);
    }
    const auto bodies = p.get<std::string>("body_file");
    if (!bodies.empty()) {
      bodies_.open(bodies, std::ios::trunc);
      if (!bodies_) throw vita::ConfigError("body_file", "cannot write " + bodies);
    }
  }

  void on_message(vita::Context&, const vita::Input& in) override {
    if (delay_.count()) std::this_thread::sleep_for(delay_);
    ++received_;
    dropped_ += in.dropped_before;
    const auto& body = in.message.body.json();
    last_n_ = body.contains("fields") && body["fields"].contains("n") ? body["fields"]["n"].get<long long>() : -1;
    if (log_.is_open())
      log_ << last_n_ << ' ' << in.message.header.seq << ' ' << in.dropped_before << ' ' << in.message.type << ' '
           << (in.message.blobs.empty() ? 0 : in.message.blobs[0].size()) << '\n'
           << std::flush;
    if (bodies_.is_open()) bodies_ << in.message.body.dump() << '\n' << std::flush;
  }

  vita::Message on_request(vita::Context&, std::string_view, const vita::Message&) override {
    vita::msg::Record r;
    r.fields = {{"received", received_}, {"last_n", last_n_}, {"dropped", dropped_}};
    return r.to_message();
  }

  void stop(vita::Context&) override {
    if (stop_delay_.count()) std::this_thread::sleep_for(stop_delay_);
    if (log_.is_open()) log_ << "stopped " << received_ << '\n' << std::flush;
  }

 private:
  std::chrono::milliseconds delay_{0};
  std::chrono::milliseconds stop_delay_{0};
  std::ofstream log_;
  std::ofstream bodies_;
  long long received_ = 0, last_n_ = -1, dropped_ = 0;
};

}  // namespace

VITA_PLUGIN(Sink)
