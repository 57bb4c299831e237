#include <vita_robot_http/async_call.hpp>
#include <vita_robot_http/url.hpp>

#include <functional>
#include <utility>

namespace vita::robot_http {

AsyncCall::AsyncCall(http::Request request, std::stop_token outer)
    : worker_([this, request = std::move(request), outer = std::move(outer)](std::stop_token own) {
        // Either token ends the call: the pipeline stopping, or cancel().
        std::stop_source either;
        std::stop_callback on_outer(outer, [&either] { either.request_stop(); });
        std::stop_callback on_own(own, [&either] { either.request_stop(); });
        try {
          http::Client client(http_options());
          response_ = client.send(request, {}, either.get_token());
        } catch (const std::exception& e) {  // curl could not start: no client, no call
          response_.failure = http::Failure::network;
          response_.error = e.what();
        }
        done_.store(true, std::memory_order_release);
      }) {}

AsyncCall::~AsyncCall() {
  worker_.request_stop();
  // std::jthread joins here.
}

}  // namespace vita::robot_http
