// SendSchedule: senders that share a start and a seed take turns without overlapping, each
// once per block, at the mean rate they were given.
#include "plugins/source/send_schedule.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <set>
#include <vector>

using vita_bench::SendSchedule;

namespace {

std::vector<std::int64_t> times(SendSchedule& s, int n) {
  std::vector<std::int64_t> t;
  for (int i = 0; i < n; ++i) t.push_back(s.next_ns());
  return t;
}

}  // namespace

TEST_CASE("senders on one timeline never send closer than the shortest gap", "[bench][schedule]") {
  const std::chrono::nanoseconds period(2'000'000);
  constexpr int kSenders = 3, kSends = 2000;
  constexpr std::int64_t kStart = 5'000'000'000;
  std::vector<std::pair<std::int64_t, int>> all;
  for (int who = 0; who < kSenders; ++who) {
    SendSchedule s(kStart, period, 0.5, kSenders, who, 42);
    for (auto t : times(s, kSends)) all.emplace_back(t, who);
  }
  std::sort(all.begin(), all.end());
  // Shortest gap: (period / senders) x (1 - jitter), less a nanosecond of rounding.
  const std::int64_t shortest = period.count() / kSenders / 2 - 1;
  std::int64_t closest = all[1].first - all[0].first;
  for (std::size_t i = 1; i < all.size(); ++i) closest = std::min(closest, all[i].first - all[i - 1].first);
  CHECK(closest >= shortest);
  CHECK(all.front().first > kStart);
  // Each block of three slots holds one send of each sender.
  for (std::size_t block = 0; block + kSenders <= all.size(); block += kSenders) {
    std::set<int> who;
    for (int k = 0; k < kSenders; ++k) who.insert(all[block + static_cast<std::size_t>(k)].second);
    REQUIRE(who.size() == static_cast<std::size_t>(kSenders));
  }
  // Mean gap per sender: the period, within 5% over 2000 sends.
  const double mean_gap = static_cast<double>(all.back().first - kStart) / kSends;
  CHECK(mean_gap == Approx(static_cast<double>(period.count())).epsilon(0.05));
}

TEST_CASE("the turns are dealt in a random order, not round robin", "[bench][schedule]") {
  SendSchedule first(0, std::chrono::nanoseconds(3'000'000), 0.5, 3, 0, 7);
  SendSchedule second(0, std::chrono::nanoseconds(3'000'000), 0.5, 3, 1, 7);
  int first_leads = 0;
  constexpr int kBlocks = 3000;
  for (int i = 0; i < kBlocks; ++i) first_leads += first.next_ns() < second.next_ns() ? 1 : 0;
  // Round robin would give 0 or 3000; a fair deal gives each the lead half the time.
  CHECK(first_leads > kBlocks * 4 / 10);
  CHECK(first_leads < kBlocks * 6 / 10);
}

TEST_CASE("another seed draws another timeline, the same seed the same one", "[bench][schedule]") {
  SendSchedule a(0, std::chrono::nanoseconds(2'000'000), 0.5, 1, 0, 1);
  SendSchedule b(0, std::chrono::nanoseconds(2'000'000), 0.5, 1, 0, 1);
  SendSchedule c(0, std::chrono::nanoseconds(2'000'000), 0.5, 1, 0, 2);
  const auto ta = times(a, 50), tb = times(b, 50), tc = times(c, 50);
  CHECK(ta == tb);
  CHECK(ta != tc);
}

TEST_CASE("jitter 0 with one sender is a fixed grid", "[bench][schedule]") {
  SendSchedule s(1000, std::chrono::nanoseconds(2'000'000), 0.0);
  CHECK(times(s, 3) == std::vector<std::int64_t>{2'001'000, 4'001'000, 6'001'000});
}

TEST_CASE("a late sender skips the slots it missed", "[bench][schedule]") {
  SendSchedule s(0, std::chrono::nanoseconds(1'000'000), 0.0);
  CHECK(s.next_after(3'500'000) == 4'000'000);
  CHECK(s.next_after(0) == 5'000'000);
}

TEST_CASE("a sender outside the senders is refused", "[bench][schedule]") {
  CHECK_THROWS_WITH(SendSchedule(0, std::chrono::nanoseconds(1), 0.5, 3, 3), Catch::Contains("sender 3 of 3"));
  CHECK_THROWS_WITH(SendSchedule(0, std::chrono::nanoseconds(1), 1.0), Catch::Contains("jitter"));
}
