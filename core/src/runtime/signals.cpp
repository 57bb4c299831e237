#include <vita/core/signals.hpp>

#include <atomic>
#include <csignal>
#include <ctime>

namespace vita::core {

namespace {
std::atomic<int> first_stop_signal{0};

sigset_t stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGHUP);
  return set;
}
}  // namespace

void block_stop_signals() {
  const sigset_t set = stop_signals();
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::signal(SIGPIPE, SIG_IGN);
}

void unblock_stop_signals() {
  const sigset_t set = stop_signals();
  pthread_sigmask(SIG_UNBLOCK, &set, nullptr);
  std::signal(SIGPIPE, SIG_DFL);
}

int take_stop_signal(std::chrono::milliseconds wait) {
  if (const int seen = first_stop_signal.load()) return seen;
  const sigset_t set = stop_signals();
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(wait).count();
  const timespec timeout{static_cast<time_t>(ns / 1'000'000'000), static_cast<long>(ns % 1'000'000'000)};
  siginfo_t info{};
  // Only a signal blocked in this thread is taken here; an unblocked one has its default action.
  const int sig = sigtimedwait(&set, &info, &timeout);
  if (sig > 0) {
    int none = 0;
    first_stop_signal.compare_exchange_strong(none, sig);
  }
  return first_stop_signal.load();
}

std::string signal_name(int signal) {
  switch (signal) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
  }
  return "signal " + std::to_string(signal);
}

}  // namespace vita::core
