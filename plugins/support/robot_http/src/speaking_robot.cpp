#include <vita_robot_http/speaking_robot.hpp>

#include <spdlog/spdlog.h>

#include <cstdio>
#include <utility>

namespace vita::robot_http {

void SpeakingRobot::on_message(Context& ctx, const Input& in) {
  if (in.port == "control") return control(ctx, in.message);
  queue_.push_back(msg::Utterance::from_message(in.message));
  next(ctx);
}

void SpeakingRobot::on_timer(Context& ctx, int) {
  if (stop_call_ && stop_call_->done()) {
    if (const auto& r = stop_call_->response(); r.failure != http::Failure::cancelled) {
      if (const auto refused = refusal_of(r); !refused.empty()) {
        ctx.log().warn("{}: {}: {} may still be saying the stopped line", stop_request().url, refused, robot_);
        unconfirmed_stop_ = true;
      }
    }
    stop_call_.reset();
  }
  if (line_ && follow(ctx, *line_)) line_.reset();
  next(ctx);
  if (!line_ && !stop_call_ && queue_.empty() && timer_) {
    ctx.cancel_timer(timer_);
    timer_ = 0;
  }
}

void SpeakingRobot::stop(Context&) {
  if (line_) line_->stopped(extra());
  line_.reset();
  stop_call_.reset();
}

std::string SpeakingRobot::next_id(Context& ctx) {
  char id[32];
  std::snprintf(id, sizeof id, "-%04u", ++count_);
  return ctx.node_id() + id;
}

void SpeakingRobot::next(Context& ctx) {
  while (!line_ && !stop_call_ && !queue_.empty() && !ctx.stopping()) {
    const auto u = std::move(queue_.front());
    queue_.pop_front();
    auto line = std::make_unique<Line>(ctx, u, next_id(ctx));
    if (!begin(ctx, *line, u)) continue;
    line_ = std::move(line);
    if (!timer_) timer_ = ctx.add_timer(kPoll);
  }
}

void SpeakingRobot::control(Context& ctx, const Message& m) {
  if (!line_) return;  // nothing is being said
  const auto cause = stop_cause(m, common_);
  if (cause.is_null()) return;
  stop_call_ = std::make_unique<AsyncCall>(stop_request(), ctx.stop_token());
  ctx.log().info("line {} stopped: {}", line_->id(), cause["label"].get<std::string>());
  interrupted();
  line_->interrupted(cause, extra());
  line_.reset();
  while (!queue_.empty()) {
    Line(ctx, queue_.front(), next_id(ctx)).interrupted(cause);
    queue_.pop_front();
  }
}

}  // namespace vita::robot_http
