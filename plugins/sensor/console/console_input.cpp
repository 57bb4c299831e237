// sensor.console: the coachee types their answers. Each line becomes a final transcript and
// an end-of-turn event; with no audio, the speech duration is estimated from the word count
// and the silence from the time the coachee took beyond their estimated typing time, and
// the event says so (measured = "typed").
//
// stdin is polled from a timer rather than read on a thread of the node's own: the
// scheduler owns the threads, and a poll with no timeout never blocks the node.
#include <vita/vita.hpp>

#include <poll.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cstring>

namespace {

class ConsoleInput final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.console", vita::Kind::sensor,
                     "Reads the coachee's typed lines from a terminal (or any file descriptor)");
    c.optional_input("spoken", "event", "The robot finished a line: the silence before an answer starts here");
    c.output("text", "text", "Each typed line, final");
    c.output("end_of_turn", "event",
             "label end_of_turn, data {text, speech_s, silence_s, measured: \"typed\"}; at the end of input "
             "one event labelled end_of_input, after every line");
    c.param("fd", vita::ParamType::integer, "File descriptor to read (0 = standard input)").def(0).at_least(0);
    c.param("poll_ms", vita::ParamType::integer, "How often to look for input").def(20).range(1, 1000);
    c.param("words_per_minute", vita::ParamType::number, "Speaking rate for the speech-duration estimate")
        .def(150.0)
        .range(30, 400);
    c.param("chars_per_second", vita::ParamType::number, "Typing speed taken off the silence estimate")
        .def(5.0)
        .range(0.5, 50);
    c.param("stop_at_eof", vita::ParamType::boolean,
            "Also ask the pipeline to stop at the end of input (false when a tree handles end_of_input)")
        .def(true);
    c.param("prompt", vita::ParamType::string, "Printed to stderr when an answer is expected (\"\" for none)")
        .def("> ");
    return c;
  }

  void configure(const vita::Params& p) override {
    fd_ = static_cast<int>(p.get<long long>("fd"));
    poll_ = std::chrono::milliseconds(p.get<long long>("poll_ms"));
    wpm_ = p.get<double>("words_per_minute");
    cps_ = p.get<double>("chars_per_second");
    stop_at_eof_ = p.get<bool>("stop_at_eof");
    prompt_ = p.get<std::string>("prompt");
  }

  void start(vita::Context& ctx) override {
    waiting_since_ = vita::steady_now_ns();
    ctx.add_timer(poll_);
  }

  void on_message(vita::Context&, const vita::Input&) override {
    waiting_since_ = vita::steady_now_ns();
    if (!prompt_.empty() && isatty(fd_)) {
      (void)!::write(STDERR_FILENO, prompt_.data(), prompt_.size());
    }
  }

  void on_timer(vita::Context& ctx, int) override {
    if (eof_) return;
    pollfd pfd{fd_, POLLIN, 0};
    while (::poll(&pfd, 1, 0) > 0 && (pfd.revents & (POLLIN | POLLHUP | POLLERR))) {
      char buf[4096];
      const ssize_t n = ::read(fd_, buf, sizeof buf);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        finish(ctx, n < 0 ? std::string("read failed: ") + std::strerror(errno) : "end of input");
        return;
      }
      // Only the new bytes are searched for the end of a line: searching a pasted line of
      // megabytes from its start again after each read of 4 KB cost its length squared.
      std::size_t from = pending_.size();
      pending_.append(buf, static_cast<std::size_t>(n));
      std::size_t begin = 0;
      for (std::size_t nl; (nl = pending_.find('\n', from)) != std::string::npos; from = begin) {
        std::string line = pending_.substr(begin, nl - begin);
        begin = nl + 1;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        emit(ctx, line);
      }
      pending_.erase(0, begin);
    }
  }

 private:
  void emit(vita::Context& ctx, const std::string& line) {
    if (line.find_first_not_of(" \t") == std::string::npos) return;  // an empty Enter is not an answer
    const std::int64_t now = vita::steady_now_ns();
    std::size_t words = 0;
    bool in_word = false;
    for (unsigned char ch : line) {
      const bool w = !std::isspace(ch);
      if (w && !in_word) ++words;
      in_word = w;
    }
    const double speech_s = static_cast<double>(words) * 60.0 / wpm_;
    const double waited_s = static_cast<double>(now - waiting_since_) / 1e9;
    const double silence_s = std::max(0.0, waited_s - static_cast<double>(line.size()) / cps_);

    vita::msg::Text text;
    text.text = line;
    text.start_ns = waiting_since_;
    text.end_ns = now;
    ctx.publish("text", text.to_message());
    vita::msg::Event eot;
    eot.label = "end_of_turn";
    eot.data = {{"text", line}, {"speech_s", speech_s}, {"silence_s", silence_s}, {"measured", "typed"}};
    ctx.publish("end_of_turn", eot.to_message());
    waiting_since_ = now;
  }

  // The end of input travels on end_of_turn, behind the last line, so a session tree sees
  // every answer typed (or piped) before it learns that no more will come.
  void finish(vita::Context& ctx, const std::string& why) {
    eof_ = true;
    if (!pending_.empty()) emit(ctx, pending_);  // a last line without a newline still counts
    pending_.clear();
    vita::msg::Event end;
    end.label = "end_of_input";
    end.data = {{"reason", why}};
    ctx.publish("end_of_turn", end.to_message());
    if (stop_at_eof_) ctx.request_stop(why);
  }

  int fd_ = 0;
  std::chrono::milliseconds poll_{20};
  double wpm_ = 150, cps_ = 5;
  bool stop_at_eof_ = true, eof_ = false;
  std::string prompt_, pending_;
  std::int64_t waiting_since_ = 0;
};

}  // namespace

VITA_PLUGIN(ConsoleInput)
