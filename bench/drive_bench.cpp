// drive_bench: the wheel driver's timing on the in-process virtual bus, against two fake drives
// (drive/master/testing/fake_node.hpp). Prints:
//   1. command-to-frame latency: WheelDriver::command() -> its RPDO2 delivered on the bus (p50/p99)
//   2. SYNC jitter: SYNC send times against the ideal 10 ms grid (p50/p99/max), idle and with a
//      busy thread loading another core
//   3. watchdog stop start: last command -> first RPDO2 with a lower target (the ramp starts)
//
//   drive_bench [--commands N] [--syncs N] [--watchdog-runs N]

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "drive/canopen_driver.hpp"
#include "testing/fake_node.hpp"

namespace {

using namespace drive;

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(std::clamp(p * static_cast<double>(v.size() - 1), 0.0, static_cast<double>(v.size() - 1)));
  return v[i];
}

/// Watches RPDO2 of node 1 on its own endpoint.
struct Observer {
  std::mutex m;
  std::condition_variable cv;
  std::int64_t last_ns = 0;
  std::int32_t last_value = 0;
  std::uint64_t count = 0;
  std::vector<std::pair<std::int64_t, std::int32_t>> log;
  bool logging = false;
  void on_frame(const can_frame& f) {
    if ((f.can_id & CAN_SFF_MASK) != protocol::kRpdo2Base + 1 || f.can_dlc < 4) return;
    const std::int64_t t = steady_now().ns();
    std::int32_t v;
    std::memcpy(&v, f.data, 4);
    {
      std::lock_guard<std::mutex> lock(m);
      last_ns = t;
      last_value = v;
      ++count;
      if (logging) log.emplace_back(t, v);
    }
    cv.notify_all();
  }
};

struct Rig {
  VirtualBus bus;
  std::unique_ptr<CanBus> master_ep = bus.open("master");
  std::unique_ptr<CanBus> observer_ep = bus.open("observer");
  testing::FakeNode left{bus, 1};
  testing::FakeNode right{bus, 2};
  Observer observer;
  std::unique_ptr<CanopenDriver> driver;

  explicit Rig(bool sync_thread) {
    observer_ep->set_handlers([this](const can_frame& f, api::Time) { observer.on_frame(f); }, nullptr);
    observer_ep->start();
    DriverConfig c;
    c.sync_thread = sync_thread;
    c.log = [](const std::string&) {};
    driver = std::make_unique<CanopenDriver>(*master_ep, c);
    left.power_on();
    right.power_on();
    const std::string why = driver->start();
    if (!why.empty()) {
      std::fprintf(stderr, "start-up failed: %s\n", why.c_str());
      std::exit(1);
    }
    for (int i = 0; i < 100 && !driver->state().enabled; ++i) {
      if (!sync_thread) driver->tick();
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    if (!driver->state().enabled) {
      std::fprintf(stderr, "drives not enabled\n");
      std::exit(1);
    }
  }
  ~Rig() { driver->stop(); }
};

void command_latency(int n, bool sync_thread) {
  Rig rig(sync_thread);
  std::vector<double> us;
  us.reserve(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    std::uint64_t before;
    {
      std::lock_guard<std::mutex> lock(rig.observer.m);
      before = rig.observer.count;
    }
    const std::int64_t t0 = steady_now().ns();
    rig.driver->command(0.2 + 0.001 * (i % 50), 0.0);
    std::unique_lock<std::mutex> lock(rig.observer.m);
    rig.observer.cv.wait(lock, [&] { return rig.observer.count > before && rig.observer.last_ns >= t0; });
    us.push_back(static_cast<double>(rig.observer.last_ns - t0) * 1e-3);
    lock.unlock();
    if (!sync_thread && i % 5 == 0) rig.driver->tick();  // keep heartbeats and TPDOs flowing
    std::this_thread::sleep_for(std::chrono::microseconds(500));
  }
  std::printf("command-to-frame latency (%s, %d commands): p50 %.1f us  p99 %.1f us  max %.1f us\n",
              sync_thread ? "SYNC thread running" : "no SYNC thread", n, percentile(us, 0.5), percentile(us, 0.99),
              percentile(us, 1.0));
}

void sync_jitter(int n, unsigned load) {
  VirtualBus bus;
  auto ep = bus.open("master");
  auto sink = bus.open("sink");
  sink->set_handlers([](const can_frame&, api::Time) {}, nullptr);
  sink->start();
  canopen::MasterConfig c;
  c.node_ids = {1};
  canopen::Master master(*ep, c);
  master.start();
  std::atomic<bool> stop{false};
  std::vector<std::thread> busy;
  {
    for (unsigned k = 0; k < load; ++k) {
      busy.emplace_back([&] {
        volatile double x = 1.0;
        while (!stop.load(std::memory_order_relaxed)) x = std::sqrt(x + 1.0);
      });
    }
  }
  std::mutex m;
  std::condition_variable cv;
  std::vector<std::int64_t> t;
  t.reserve(static_cast<std::size_t>(n));
  master.start_sync(std::chrono::milliseconds(10), [&](api::Time ts, std::uint64_t) {
    std::lock_guard<std::mutex> lock(m);
    if (t.size() < static_cast<std::size_t>(n)) t.push_back(ts.ns());
    cv.notify_all();
  });
  {
    std::unique_lock<std::mutex> lock(m);
    cv.wait(lock, [&] { return t.size() >= static_cast<std::size_t>(n); });
  }
  master.stop_sync();
  stop = true;
  for (auto& b : busy) b.join();
  std::vector<double> dev_us, period_dev_us;
  for (std::size_t k = 0; k < t.size(); ++k) {
    const double ideal = static_cast<double>(t[0]) + static_cast<double>(k) * 1e7;
    dev_us.push_back(std::abs(static_cast<double>(t[k]) - ideal) * 1e-3);
    if (k) period_dev_us.push_back(std::abs(static_cast<double>(t[k] - t[k - 1]) - 1e7) * 1e-3);
  }
  std::printf("SYNC jitter (%u busy threads, %d SYNCs at 10 ms): from grid p50 %.1f us  p99 %.1f us  max %.1f us; "
              "period error p50 %.1f us  p99 %.1f us; overruns %llu\n",
              load, n, percentile(dev_us, 0.5), percentile(dev_us, 0.99),
              percentile(dev_us, 1.0), percentile(period_dev_us, 0.5), percentile(period_dev_us, 0.99),
              static_cast<unsigned long long>(master.counters().sync_overruns));
  master.stop();
}

void watchdog_start(int runs) {
  Rig rig(true);
  std::vector<double> ms;
  for (int r = 0; r < runs; ++r) {
    for (int i = 0; i < 60; ++i) {  // reach speed
      rig.driver->command(0.5, 0.0);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    std::int32_t steady;
    {
      std::lock_guard<std::mutex> lock(rig.observer.m);
      steady = rig.observer.last_value;
      rig.observer.log.clear();
      rig.observer.logging = true;
    }
    const std::int64_t t_last = steady_now().ns();
    rig.driver->command(0.5, 0.0);
    std::this_thread::sleep_for(std::chrono::milliseconds(900));
    std::lock_guard<std::mutex> lock(rig.observer.m);
    rig.observer.logging = false;
    for (const auto& [t, v] : rig.observer.log) {
      if (t > t_last && v < steady) {
        ms.push_back(static_cast<double>(t - t_last) * 1e-6);
        break;
      }
    }
  }
  std::printf("watchdog stop start (%d runs, timeout 500 ms, SYNC 10 ms): min %.2f ms  p50 %.2f ms  max %.2f ms\n",
              static_cast<int>(ms.size()), percentile(ms, 0.0), percentile(ms, 0.5), percentile(ms, 1.0));
}

}  // namespace

int main(int argc, char** argv) {
  int commands = 5000, syncs = 1000, runs = 5;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--commands") commands = std::atoi(argv[i + 1]);
    else if (a == "--syncs") syncs = std::atoi(argv[i + 1]);
    else if (a == "--watchdog-runs") runs = std::atoi(argv[i + 1]);
  }
  command_latency(commands, false);
  command_latency(commands, true);
  // Idle; one busy thread per other core (the SLAM engine's load); every core busy (worst case).
  const unsigned cores = std::max(1u, std::thread::hardware_concurrency());
  sync_jitter(syncs, 0);
  sync_jitter(syncs, std::max(1u, cores - 1));
  sync_jitter(syncs, cores);
  watchdog_start(runs);
  return 0;
}
