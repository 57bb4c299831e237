// The signals that stop a pipeline the way Ctrl-C does (SIGINT, SIGTERM, SIGHUP), taken
// synchronously rather than by a handler, so that they can end a run cleanly at any point:
// while the pipeline file loads, while nodes start, or mid-session.
#pragma once

#include <chrono>
#include <stdexcept>
#include <string>

namespace vita::core {

// Blocks the stop signals in the calling thread, and so in every thread it starts later, and
// ignores SIGPIPE, so that a closed stdout is a failed write (EPIPE) rather than death. Call
// it first in main, before any thread exists.
void block_stop_signals();
// Undoes block_stop_signals for a program part that runs no pipeline (the default actions
// end it at once, as any command-line tool).
void unblock_stop_signals();

// Takes a stop signal that is pending, waiting up to `wait` for one, and returns the first
// stop signal this process has taken (0 while there is none). Every runtime of the process
// sees the signal, whichever of them took it.
int take_stop_signal(std::chrono::milliseconds wait = std::chrono::milliseconds(0));

// "SIGINT", "SIGTERM", "SIGHUP" (the number for any other).
std::string signal_name(int signal);

// A stop signal arrived before the pipeline ran (Runtime::start refuses to go on).
class Interrupted : public std::runtime_error {
 public:
  explicit Interrupted(int signal)
      : std::runtime_error(signal_name(signal) + " arrived before the pipeline started; nothing ran"),
        signal_(signal) {}
  int signal() const { return signal_; }
  // What a command exits with: 128 + the signal number, as the shell reports a signal.
  int exit_code() const { return 128 + signal_; }

 private:
  int signal_;
};

}  // namespace vita::core
