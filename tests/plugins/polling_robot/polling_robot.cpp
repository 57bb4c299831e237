// test.polling_robot: a robot whose every command is a long call of its own (an HTTP request
// that the robot answers only when the motion ends), standing in for one that libcurl's
// progress callback would end. The call is a loop of short waits that polls ctx.stopping(),
// so a pipeline stopped at Ctrl-C ends it at once instead of abandoning the node at the stop
// deadline. `in` = "message" makes the call in on_message, "timer" in on_timer.
//
// It appends to `log_file` one line when a call begins ("calling <n>") and one when it ends
// ("ended <n>: pipeline stopping" or "ended <n>: answered").
#include <vita/vita.hpp>

#include <chrono>
#include <fstream>
#include <thread>

namespace {

class PollingRobot final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("test.polling_robot", vita::Kind::actuator,
                     "Blocks in a call polling ctx.stopping() (a test fixture)");
    c.optional_input("command", "any", "Each message starts a call (with in = \"message\")");
    c.param("in", vita::ParamType::string, "Where the call is made").def("message").one_of({"message", "timer"});
    c.param("call_ms", vita::ParamType::integer, "How long a call lasts unless the pipeline stops")
        .def(600000)
        .range(0, 3600000);
    c.param("log_file", vita::ParamType::path, "Where calls are logged");
    return c;
  }

  void configure(const vita::Params& p) override {
    on_timer_ = p.get<std::string>("in") == "timer";
    call_ = std::chrono::milliseconds(p.get<long long>("call_ms"));
    log_.open(p.get<std::string>("log_file"), std::ios::app);
    if (!log_) throw vita::ConfigError("log_file", "cannot write " + p.get<std::string>("log_file"));
  }
  void start(vita::Context& ctx) override {
    if (on_timer_) ctx.add_timer(std::chrono::milliseconds(10));
  }
  void on_message(vita::Context& ctx, const vita::Input&) override {
    if (!on_timer_) robot_call(ctx);
  }
  void on_timer(vita::Context& ctx, int) override { robot_call(ctx); }

 private:
  void robot_call(vita::Context& ctx) {
    const int n = ++calls_;
    log_ << "calling " << n << std::endl;
    const auto until = std::chrono::steady_clock::now() + call_;
    while (!ctx.stopping() && std::chrono::steady_clock::now() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    log_ << "ended " << n << ": " << (ctx.stopping() ? "pipeline stopping" : "answered") << std::endl;
  }

  bool on_timer_ = false;
  std::chrono::milliseconds call_{600000};
  std::ofstream log_;
  int calls_ = 0;
};

}  // namespace

VITA_PLUGIN(PollingRobot)
