// sensor.text_script: plays scripted lines into a pipeline as `text` messages, one per
// interval or one per message on `next` (so a scripted coachee answers when asked).
#include <vita/vita.hpp>

#include <fstream>

namespace {

class TextScript final : public vita::Node {
 public:
  static vita::Contract contract() {
    vita::Contract c("sensor.text_script", vita::Kind::sensor,
                     "Plays scripted lines as text, on a timer or one per trigger");
    c.optional_input("next", "any", "When wired, each message here releases the next line (no timer)");
    c.output("text", "text", "One line of the script, final, confidence 1");
    c.param("lines", vita::ParamType::string_list, "The lines to play").def(nlohmann::json::array());
    c.param("file", vita::ParamType::path, "A UTF-8 text file, one line each (after `lines`)").def("");
    c.param("interval_ms", vita::ParamType::integer, "Time between lines without `next`").def(1000).range(1, 3600000);
    c.param("loop", vita::ParamType::boolean, "Start again after the last line").def(false);
    c.param("stop_at_end", vita::ParamType::boolean, "Ask the pipeline to stop after the last line").def(false);
    c.param("triggered", vita::ParamType::boolean, "Wait for `next` instead of the timer").def(false);
    return c;
  }

  void configure(const vita::Params& p) override {
    lines_ = p.get<std::vector<std::string>>("lines");
    const auto file = p.get<std::string>("file");
    if (!file.empty()) {
      std::ifstream in(file);
      if (!in) throw vita::ConfigError("file", "cannot read script file " + file);
      for (std::string line; std::getline(in, line);)
        if (!line.empty()) lines_.push_back(line);
    }
    if (lines_.empty()) throw vita::ConfigError("lines", "the script is empty: give `lines` or `file`");
    interval_ = std::chrono::milliseconds(p.get<long long>("interval_ms"));
    loop_ = p.get<bool>("loop");
    stop_at_end_ = p.get<bool>("stop_at_end");
    triggered_ = p.get<bool>("triggered");
  }

  void start(vita::Context& ctx) override {
    if (!triggered_) ctx.add_timer(interval_);
  }

  void on_timer(vita::Context& ctx, int) override { emit(ctx); }
  void on_message(vita::Context& ctx, const vita::Input&) override { emit(ctx); }

 private:
  void emit(vita::Context& ctx) {
    if (next_ >= lines_.size()) {
      if (!loop_) {
        if (stop_at_end_ && !stop_asked_) {
          stop_asked_ = true;
          ctx.request_stop("script finished");
        }
        return;
      }
      next_ = 0;
    }
    vita::msg::Text t;
    t.text = lines_[next_++];
    ctx.publish("text", t.to_message());
  }

  std::vector<std::string> lines_;
  std::chrono::milliseconds interval_{1000};
  bool loop_ = false, stop_at_end_ = false, triggered_ = false, stop_asked_ = false;
  std::size_t next_ = 0;
};

}  // namespace

VITA_PLUGIN(TextScript)
