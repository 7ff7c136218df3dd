#pragma once
// A settable clock for the tests: the bus, the master and the driver all read it.

#include <atomic>
#include <cstdint>

#include "api/time.hpp"
#include "drive/can/can_bus.hpp"

namespace drive::testing {

struct FakeClock {
  std::atomic<std::int64_t> ns{1'000'000'000};
  api::Time now() const { return api::Time::from_ns(ns.load()); }
  void advance(double seconds) { ns += static_cast<std::int64_t>(seconds * 1e9); }
  Clock clock() { return [this] { return now(); }; }
};

}  // namespace drive::testing
