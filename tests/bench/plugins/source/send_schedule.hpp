// When a benchmark sender sends: shared by bench.source and the raw cppzmq senders of
// vita_bench so that every mode draws its send times from one distribution.
//
// `senders` senders share one timeline of slots. The gap between two slots is drawn
// uniformly from (period / senders) x [1 - jitter, 1 + jitter], and each block of `senders`
// consecutive slots is dealt to the senders in a random order, so each sender sends once per
// block, at a mean of one message per period. Every sender builds the same timeline from
// the same seed and start and keeps its own slots, so senders in different threads (or
// processes) interleave without talking to each other, and no two of them send closer
// together than (period / senders) x (1 - jitter). With one sender this is a plain sequence
// of irregular intervals; with jitter 0 and one sender, a fixed grid.
#pragma once

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace vita_bench {

class SendSchedule {
 public:
  SendSchedule(std::int64_t start_ns, std::chrono::nanoseconds period, double jitter, int senders = 1, int sender = 0,
               std::uint64_t seed = 1)
      : slot_ns_(static_cast<double>(period.count()) / senders),
        gap_(1.0 - jitter, 1.0 + jitter),
        gaps_(seed),
        deals_(seed ^ 0x9e3779b97f4a7c15ull),
        order_(static_cast<std::size_t>(senders)),
        sender_(sender),
        slot_time_ns_(static_cast<double>(start_ns)) {
    if (senders < 1 || sender < 0 || sender >= senders)
      throw std::invalid_argument("SendSchedule: sender " + std::to_string(sender) + " of " + std::to_string(senders));
    if (!(jitter >= 0.0 && jitter < 1.0)) throw std::invalid_argument("SendSchedule: jitter must be in [0, 1)");
    std::iota(order_.begin(), order_.end(), 0);
  }

  // The steady-clock time, in ns, of this sender's next send; the first lies one slot gap
  // or more after start_ns.
  std::int64_t next_ns() {
    // One block per call: walk its slots, keep the one dealt to this sender, and end at the
    // block's last slot so the next call starts from the same place for every sender.
    std::shuffle(order_.begin(), order_.end(), deals_);
    std::int64_t mine = 0;
    for (int who : order_) {
      slot_time_ns_ += slot_ns_ * gap_(gaps_);
      if (who == sender_) mine = static_cast<std::int64_t>(slot_time_ns_);
    }
    return mine;
  }

  // This sender's first slot after now_ns: slots a late sender has missed are skipped, not
  // sent in a burst that would run into the other senders' slots.
  std::int64_t next_after(std::int64_t now_ns) {
    std::int64_t t = next_ns();
    while (t <= now_ns) t = next_ns();
    return t;
  }

 private:
  double slot_ns_;
  std::uniform_real_distribution<double> gap_;
  std::mt19937_64 gaps_, deals_;
  std::vector<int> order_;
  int sender_;
  double slot_time_ns_;
};

}  // namespace vita_bench
