#include "drive/canopen_driver.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <thread>

namespace drive {

using namespace protocol;
using canopen::Master;

const char* to_string(StopReason reason) {
  switch (reason) {
    case StopReason::kNone: return "none";
    case StopReason::kNotStarted: return "not started";
    case StopReason::kStartupFailed: return "start-up failed";
    case StopReason::kEstop: return "e-stop";
    case StopReason::kHeartbeatLost: return "heartbeat lost";
    case StopReason::kNodeRebooted: return "node rebooted";
    case StopReason::kDriveFault: return "drive fault";
    case StopReason::kDriveDisabled: return "drive left operation enabled";
    case StopReason::kBusOff: return "bus-off";
    case StopReason::kBusError: return "bus error";
    case StopReason::kStatusStale: return "statusword stale";
    case StopReason::kNodeNotOperational: return "node not operational";
    case StopReason::kStopped: return "stopped";
  }
  return "?";
}

namespace {
std::string hex4(std::uint32_t v) {
  char b[8];
  std::snprintf(b, sizeof b, "0x%04X", v);
  return b;
}
canopen::MasterConfig master_config(const DriverConfig& c) {
  if (c.left_node == c.right_node) throw std::invalid_argument("left_node and right_node must differ");
  canopen::MasterConfig m;
  m.node_ids = {c.left_node, c.right_node};
  m.heartbeat_consumer_time = c.heartbeat_consumer_time;
  m.sdo_timeout = c.sdo_timeout;
  m.clock = c.clock ? c.clock : Clock(steady_now);
  return m;
}
std::int32_t to_i32(double x) {
  if (!std::isfinite(x)) return 0;
  return static_cast<std::int32_t>(std::clamp(std::llround(x), static_cast<long long>(std::numeric_limits<std::int32_t>::min()),
                                              static_cast<long long>(std::numeric_limits<std::int32_t>::max())));
}
}  // namespace

CanopenDriver::CanopenDriver(CanBus& bus, DriverConfig config)
    : config_(std::move(config)),
      kinematics_(config_.kinematics),
      codec_(config_.pdo_layout),
      master_(bus, master_config(config_)),
      node_{config_.left_node, config_.right_node},
      axis_{Cia402Axis(config_.cia402), Cia402Axis(config_.cia402)},
      limiter_{RateLimiter(config_.limits), RateLimiter(config_.limits)} {
  if (!config_.clock) config_.clock = steady_now;
  if (config_.sync_period.count() <= 0) throw std::invalid_argument("sync_period must be > 0");
  const AxisLimits& l = config_.limits;
  if (!(l.max_velocity_radps > 0) || !(l.max_accel_radps2 > 0) || !(l.max_decel_radps2 > 0) || l.max_jerk_radps3 < 0) {
    throw std::invalid_argument("axis limits must be > 0 (jerk >= 0)");
  }
  if (config_.cia402.mode != kModeProfileVelocity && config_.cia402.mode != kModeCyclicSyncVelocity) {
    throw std::invalid_argument("mode of operation must be 3 (profile velocity) or 9 (cyclic synchronous velocity)");
  }
  for (int i = 0; i < 2; ++i) wheel_[i].node_id = node_[i];
  master_.set_handlers([this](std::uint8_t n, Master::NodeEvent e, const canopen::NodeStatus& s) { on_node_event(n, e, s); },
                       [this](std::uint8_t n, std::uint16_t c, std::uint8_t r, api::Time t) { on_emcy(n, c, r, t); },
                       [this](const can_frame& f, api::Time t) { return on_pdo(f, t); },
                       [this](const BusEvent& e) { on_bus_event(e); });
}

CanopenDriver::~CanopenDriver() { stop(); }

void CanopenDriver::log(const std::string& line) const {
  if (config_.log) config_.log(line);
  else std::fprintf(stderr, "drive: %s\n", line.c_str());
}

// ---- start-up ----

std::string CanopenDriver::bring_up_node(std::uint8_t node) {
  // A node that is already talking in pre-operational is left alone; any other (silent, stopped,
  // operational from an earlier run) is reset to a known state and must answer with a boot-up.
  const bool seen = master_.wait_seen(node, config_.heartbeat_consumer_time);
  const canopen::NodeStatus s = master_.node_status(node);
  if (seen && s.nmt == NmtState::kPreOperational && !s.lost) return {};
  log("node " + std::to_string(node) + (seen ? " not pre-operational" : " silent") + ": NMT reset communication");
  if (auto ec = master_.nmt(NmtCommand::kResetCommunication, node)) return "NMT reset communication not sent: " + ec.message();
  if (!master_.wait_boot_up(node, s.boot_ups, config_.boot_timeout)) {
    return "node " + std::to_string(node) + ": no boot-up within " + std::to_string(config_.boot_timeout.count()) + " ms";
  }
  return {};
}

std::string CanopenDriver::configure_node(std::uint8_t node, int axis) {
  canopen::SdoResult r = master_.write<std::uint16_t>(node, kProducerHeartbeatTime, 0,
                                                      static_cast<std::uint16_t>(config_.heartbeat_producer_time.count()));
  if (!r.ok()) return r.error->message;
  for (const auto& p : config_.pdo_layout.rpdos) {
    if (!(r = master_.configure_pdo(node, false, p)).ok()) return r.error->message;
  }
  for (const auto& p : config_.pdo_layout.tpdos) {
    if (!(r = master_.configure_pdo(node, true, p)).ok()) return r.error->message;
  }
  if (!(r = master_.write<std::int8_t>(node, kModesOfOperation, 0, config_.cia402.mode)).ok()) return r.error->message;
  if (config_.write_profile_parameters) {
    auto counts = [&](double wheel) { return static_cast<std::uint32_t>(std::abs(kinematics_.wheel_to_counts_per_s(axis, wheel))); };
    if (!(r = master_.write<std::uint32_t>(node, kProfileAcceleration, 0, counts(config_.limits.max_accel_radps2))).ok()) return r.error->message;
    if (!(r = master_.write<std::uint32_t>(node, kProfileDeceleration, 0, counts(config_.limits.max_decel_radps2))).ok()) return r.error->message;
    if (!(r = master_.write<std::uint32_t>(node, kQuickStopDeceleration, 0, counts(config_.limits.max_decel_radps2))).ok()) return r.error->message;
  }
  std::uint32_t sw = 0;
  if (!(r = master_.read(node, kStatusword, 0, 2, sw)).ok()) return r.error->message;
  std::uint32_t code = 0;
  const bool have_code = master_.read(node, kErrorCode, 0, 2, code).ok();  // optional object
  std::lock_guard<std::mutex> lock(mutex_);
  axis_[axis].on_statusword(static_cast<std::uint16_t>(sw), 0, config_.clock());
  if (have_code) axis_[axis].on_error_code(static_cast<std::uint16_t>(code));
  return {};
}

std::string CanopenDriver::start() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (started_) return "already started";
    started_ = true;
  }
  auto fail = [&](const std::string& why) {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_reason_ = StopReason::kNone;  // let trip() record the start-up failure
    trip(StopReason::kStartupFailed, why);
    return why;
  };
  if (auto ec = master_.start()) return fail("bus " + master_.bus().name() + " did not start: " + ec.message());
  for (int i = 0; i < 2; ++i) {
    if (auto why = bring_up_node(node_[i]); !why.empty()) return fail(why);
    if (auto why = configure_node(node_[i], i); !why.empty()) return fail(why);
  }
  for (int i = 0; i < 2; ++i) {
    if (auto ec = master_.nmt(NmtCommand::kStart, node_[i])) return fail("NMT start not sent: " + ec.message());
    master_.expect_heartbeat(node_[i]);
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const api::Time now = config_.clock();
    running_ = true;
    running_since_ = now;
    last_command_ = now;
    stop_reason_ = StopReason::kNone;
    stop_detail_.clear();
    for (int i = 0; i < 2; ++i) {
      axis_[i].set_goal(Cia402Axis::Goal::kEnabled);
      limiter_[i].reset(0.0);
      wheel_[i].command_radps = 0.0;
    }
    limiter_started_ = false;
  }
  log("started on " + master_.bus().name() + ": nodes " + std::to_string(node_[0]) + " (left), " + std::to_string(node_[1]) +
      " (right), mode " + std::to_string(config_.cia402.mode) + ", SYNC " +
      std::to_string(std::chrono::duration_cast<std::chrono::microseconds>(config_.sync_period).count()) + " us");
  if (!config_.sync_thread) return {};
  master_.start_periodic(config_.sync_period, [this] { tick(); });
  const auto deadline = std::chrono::steady_clock::now() + config_.enable_timeout;
  while (std::chrono::steady_clock::now() < deadline) {
    if (state().enabled) return {};
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  const DriverState s = state();
  return fail("drives not in operation enabled within " + std::to_string(config_.enable_timeout.count()) + " ms: left " +
              to_string(s.wheels[0].axis.state) + ", right " + to_string(s.wheels[1].axis.state));
}

void CanopenDriver::stop() {
  bool was_running = false;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!started_) return;
    was_running = running_;
    if (running_) {
      trip(StopReason::kStopped, "stop() called");
      send_rpdos(true);  // quick stop and zero target before PDOs end
    }
    running_ = false;
    started_ = false;
  }
  master_.stop_sync();
  if (was_running) {
    for (std::uint8_t n : node_) master_.nmt(NmtCommand::kPreOperational, n);
  }
  master_.stop();
}

// ---- the cycle ----

void CanopenDriver::tick() {
  const api::Time now = config_.clock();
  master_.check_heartbeats(now);  // may trip (through on_node_event): outside our lock
  std::lock_guard<std::mutex> lock(mutex_);
  // SYNC under our lock: TPDOs answering it are handled after this cycle's bookkeeping.
  api::Time t_sync{};
  ++sync_count_;
  master_.send_sync(&t_sync);
  last_sync_ = t_sync;
  ++counters_.cycles;
  if (!running_) return;

  // A drive that stopped sending its statusword is not trusted.
  const auto stale_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(config_.status_timeout).count();
  for (int i = 0; i < 2 && !stopped(); ++i) {
    const api::Time last = std::max(axis_[i].state().last_update, running_since_);
    if (config_.status_timeout.count() > 0 && t_sync.ns() - last.ns() > stale_ns) {
      trip(StopReason::kStatusStale, "node " + std::to_string(node_[i]) + ": no statusword for " +
                                         std::to_string((t_sync.ns() - last.ns()) / 1'000'000) + " ms");
    }
  }
  // Watchdog: no command within the timeout -> ramp to zero within the deceleration limit.
  const auto wd_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(config_.command_timeout).count();
  if (!stopped() && !watchdog_tripped_ && t_sync.ns() - last_command_.ns() > wd_ns) {
    watchdog_tripped_ = true;
    ++counters_.watchdog_trips;
    const bool moving = wheel_[0].command_radps != 0.0 || wheel_[1].command_radps != 0.0;
    for (auto& w : wheel_) w.command_radps = 0.0;
    commanded_ = {};
    if (moving) log("watchdog: no command for " + std::to_string(config_.command_timeout.count()) + " ms, ramping to zero");
  }
  advance_limiters(t_sync);
  send_rpdos(true);
}

void CanopenDriver::advance_limiters(api::Time now) {
  const bool both_enabled = axis_[0].enabled() && axis_[1].enabled();
  double dt = std::chrono::duration<double>(config_.sync_period).count();
  if (limiter_started_) dt = std::clamp(seconds_between(now, last_limiter_), 0.0, 5.0 * dt);
  last_limiter_ = now;
  limiter_started_ = true;
  for (int i = 0; i < 2; ++i) {
    if (stopped() || !both_enabled) {
      // Not driving: nothing but zero leaves the master (the drives' quick stop ramps them).
      limiter_[i].reset(0.0);
    } else {
      limiter_[i].step(wheel_[i].command_radps, dt);
    }
    wheel_[i].target_radps = limiter_[i].velocity();
  }
}

void CanopenDriver::send_rpdos(bool include_controlword) {
  for (int i = 0; i < 2; ++i) {
    if (include_controlword) controlword_[i] = axis_[i].next_controlword();
    const auto& rpdos = config_.pdo_layout.rpdos;
    for (std::size_t p = 0; p < rpdos.size(); ++p) {
      const auto cw = codec_.find(kControlword), mode = codec_.find(kModesOfOperation), tv = codec_.find(kTargetVelocity);
      const bool has_cw = cw->pdo == p, has_tv = tv->pdo == p;
      if (!include_controlword && !has_tv) continue;
      can_frame f{};
      f.can_id = rpdos[p].cob_id_base + node_[i];
      f.can_dlc = codec_.length(false, p);
      if (has_cw) canopen::put_le(f.data + cw->offset, controlword_[i], cw->bytes);
      if (mode->pdo == p) f.data[mode->offset] = static_cast<std::uint8_t>(axis_[i].mode());
      if (has_tv) {
        const double counts = kinematics_.wheel_to_counts_per_s(i, wheel_[i].target_radps);
        canopen::put_le(f.data + tv->offset, static_cast<std::uint32_t>(to_i32(counts)), tv->bytes);
      }
      if (auto ec = master_.bus().send(f)) {
        ++counters_.rpdo_send_errors;
        if (!stopped()) {
          trip(ec == std::errc::network_down ? StopReason::kBusOff : StopReason::kBusError,
               "RPDO to node " + std::to_string(node_[i]) + " not sent: " + ec.message());
        }
      }
    }
  }
}

void CanopenDriver::trip(StopReason reason, std::string detail) {
  if (reason == StopReason::kEstop) estop_latched_ = true;
  for (int i = 0; i < 2; ++i) {
    axis_[i].set_goal(Cia402Axis::Goal::kQuickStop);
    wheel_[i].command_radps = 0.0;
    limiter_[i].reset(0.0);
    wheel_[i].target_radps = 0.0;
  }
  commanded_ = {};
  if (stopped() && stop_reason_ != StopReason::kNotStarted) return;  // the first cause stays
  stop_reason_ = reason;
  stop_detail_ = detail;
  log(std::string("stop: ") + to_string(reason) + ": " + detail);
}

// ---- commands ----

CommandResult CanopenDriver::command(double v, double omega) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++counters_.commands;
  const double r = config_.kinematics.wheel_radius_m;
  const double v_max = config_.limits.max_velocity_radps * r;
  const double w_max = 2.0 * v_max / config_.kinematics.track_width_m;
  const bool garbage = !std::isfinite(v) || !std::isfinite(omega) || std::abs(v) > config_.reject_factor * v_max ||
                       std::abs(omega) > config_.reject_factor * w_max;
  if (garbage) {
    // Never passed on, never kept: the wheels are told to stop and the watchdog is not fed.
    ++counters_.commands_rejected;
    for (auto& w : wheel_) w.command_radps = 0.0;
    commanded_ = {};
    log("command rejected (v " + std::to_string(v) + " m/s, omega " + std::to_string(omega) + " rad/s): stopping");
    return CommandResult::kRejected;
  }
  if (!running_ || stopped()) {
    ++counters_.commands_refused;
    return CommandResult::kRefused;
  }
  WheelSpeeds ws = kinematics_.to_wheels({v, omega});
  const double m = config_.limits.max_velocity_radps;
  const double scale = std::max(std::abs(ws.left_radps), std::abs(ws.right_radps)) / m;
  CommandResult result = CommandResult::kAccepted;
  if (scale > 1.0) {  // keep the curvature, slow both wheels
    ws.left_radps /= scale;
    ws.right_radps /= scale;
    ++counters_.commands_clamped;
    result = CommandResult::kClamped;
  }
  wheel_[0].command_radps = ws.left_radps;
  wheel_[1].command_radps = ws.right_radps;
  commanded_ = kinematics_.to_body(ws);
  last_command_ = config_.clock();
  watchdog_tripped_ = false;
  if (config_.send_on_command) {
    advance_limiters(last_command_);
    send_rpdos(false);
  }
  return result;
}

void CanopenDriver::estop() {
  std::lock_guard<std::mutex> lock(mutex_);
  trip(StopReason::kEstop, "estop() called");
  if (running_) send_rpdos(true);  // the quick stop leaves now, not at the next SYNC
}

std::string CanopenDriver::release() {
  std::array<bool, 2> reconfigure{};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!started_) return "not started";
    if (master_.bus().stats().bus_off) return "bus is off";
    for (int i = 0; i < 2; ++i) {
      const canopen::NodeStatus s = master_.node_status(node_[i]);
      if (s.lost) return "node " + std::to_string(node_[i]) + " heartbeat still lost";
      if (axis_[i].faulted()) return "node " + std::to_string(node_[i]) + " in fault: reset faults first";
      reconfigure[i] = s.nmt != NmtState::kOperational;
    }
  }
  // A node that rebooted lost its PDO mapping: configure it again and start it.
  for (int i = 0; i < 2; ++i) {
    if (!reconfigure[i]) continue;
    log("release: node " + std::to_string(node_[i]) + " not operational, configuring it again");
    if (auto why = configure_node(node_[i], i); !why.empty()) return why;
    if (auto ec = master_.nmt(NmtCommand::kStart, node_[i])) return "NMT start not sent: " + ec.message();
    master_.expect_heartbeat(node_[i]);
  }
  std::lock_guard<std::mutex> lock(mutex_);
  const api::Time now = config_.clock();
  stop_reason_ = StopReason::kNone;
  stop_detail_.clear();
  estop_latched_ = false;
  watchdog_tripped_ = false;
  running_ = true;
  running_since_ = now;
  last_command_ = now;
  for (int i = 0; i < 2; ++i) {
    axis_[i].set_goal(Cia402Axis::Goal::kEnabled);
    was_enabled_[i] = false;
    wheel_[i].command_radps = 0.0;
    limiter_[i].reset(0.0);
  }
  log("released: enabling the drives");
  return {};
}

void CanopenDriver::reset_faults() {
  std::array<bool, 2> faulted{};
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (int i = 0; i < 2; ++i) faulted[i] = axis_[i].faulted();
  }
  for (int i = 0; i < 2; ++i) {
    if (!faulted[i]) continue;
    std::uint32_t code = 0;
    const bool have_code = master_.read(node_[i], kErrorCode, 0, 2, code).ok();
    std::lock_guard<std::mutex> lock(mutex_);
    if (have_code) axis_[i].on_error_code(static_cast<std::uint16_t>(code));
    log("fault reset on node " + std::to_string(node_[i]) + " (error code " + hex4(axis_[i].state().error_code) + ")");
    axis_[i].request_fault_reset();
  }
}

DriverState CanopenDriver::state() const {
  std::lock_guard<std::mutex> lock(mutex_);
  DriverState s;
  s.started = started_;
  s.estop_latched = estop_latched_;
  s.watchdog_tripped = watchdog_tripped_;
  s.stop_reason = stop_reason_;
  s.stop_detail = stop_detail_;
  s.commanded = commanded_;
  s.last_sync = last_sync_;
  s.counters = counters_;
  s.counters.unknown_frames = master_.counters().unknown_frames;
  for (int i = 0; i < 2; ++i) {
    s.wheels[i] = wheel_[i];
    s.wheels[i].axis = axis_[i].state();
    const canopen::NodeStatus ns = master_.node_status(node_[i]);
    s.wheels[i].nmt = ns.nmt;
    s.wheels[i].node_lost = ns.lost;
  }
  s.actual = kinematics_.to_body({wheel_[0].actual_radps, wheel_[1].actual_radps});
  s.enabled = running_ && !stopped() && axis_[0].enabled() && axis_[1].enabled();
  return s;
}

void CanopenDriver::set_encoder_callback(EncoderCallback callback) {
  std::lock_guard<std::mutex> lock(mutex_);
  on_encoder_ = std::move(callback);
}

// ---- what the bus tells us ----

void CanopenDriver::on_node_event(std::uint8_t node, Master::NodeEvent event, const canopen::NodeStatus& status) {
  std::lock_guard<std::mutex> lock(mutex_);
  const std::string who = "node " + std::to_string(node);
  switch (event) {
    case Master::NodeEvent::kLost:
      ++counters_.heartbeat_losses;
      trip(StopReason::kHeartbeatLost, who + ": no heartbeat within " +
                                           std::to_string(config_.heartbeat_consumer_time.count()) + " ms");
      break;
    case Master::NodeEvent::kBootUp:
      if (running_) trip(StopReason::kNodeRebooted, who + " sent a boot-up while running (it reset)");
      break;
    case Master::NodeEvent::kStateChanged:
      if (running_ && status.nmt != NmtState::kOperational) {
        trip(StopReason::kNodeNotOperational, who + " NMT state " + std::to_string(static_cast<int>(status.nmt)));
      }
      break;
    case Master::NodeEvent::kRecovered:
      log(who + ": heartbeat back (release() to drive again)");
      break;
  }
}

void CanopenDriver::on_emcy(std::uint8_t node, std::uint16_t code, std::uint8_t reg, api::Time) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (int i = 0; i < 2; ++i) {
    if (node_[i] != node) continue;
    ++wheel_[i].emcy;
    if (code != 0) axis_[i].on_error_code(code);
    char b[96];
    std::snprintf(b, sizeof b, "EMCY from node %u: error code 0x%04X, register 0x%02X", node, code, reg);
    log(b);
  }
}

bool CanopenDriver::on_pdo(const can_frame& frame, api::Time t) {
  const std::uint32_t id = frame.can_id & CAN_SFF_MASK;
  const auto& tpdos = config_.pdo_layout.tpdos;
  int axis = -1;
  std::size_t pdo = 0;
  for (std::size_t p = 0; p < tpdos.size() && axis < 0; ++p) {
    for (int i = 0; i < 2; ++i) {
      if (id == tpdos[p].cob_id_base + node_[i]) {
        axis = i;
        pdo = p;
      }
    }
  }
  if (axis < 0) return false;
  EncoderCallback callback;
  api::WheelSample sample;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (frame.can_dlc < codec_.length(true, pdo)) {
      ++counters_.short_pdos;
      log("short TPDO ignored: " + to_string(frame));
      return true;
    }
    ++counters_.tpdos;
    WheelState& w = wheel_[axis];
    const auto sw = codec_.find(kStatusword), md = codec_.find(kModesDisplay), pos = codec_.find(kPositionActual),
               vel = codec_.find(kVelocityActual);
    if (sw->pdo == pdo) {
      const std::int8_t mode = md && md->pdo == pdo ? static_cast<std::int8_t>(frame.data[md->offset]) : axis_[axis].state().mode_display;
      const bool was_faulted = axis_[axis].faulted();
      axis_[axis].on_statusword(static_cast<std::uint16_t>(canopen::get_le(frame.data + sw->offset, 2)), mode, t);
      if (axis_[axis].faulted() && !was_faulted) {
        ++counters_.faults;
        trip(StopReason::kDriveFault, "node " + std::to_string(node_[axis]) + " in " + to_string(axis_[axis].state().state) +
                                          ", error code " + hex4(axis_[axis].state().error_code));
      } else if (running_ && !stopped() && was_enabled_[axis] && !axis_[axis].enabled() && !axis_[axis].faulted()) {
        trip(StopReason::kDriveDisabled, "node " + std::to_string(node_[axis]) + " went to " + to_string(axis_[axis].state().state));
      }
      was_enabled_[axis] = axis_[axis].enabled();
    }
    if (vel->pdo == pdo) {
      const auto raw = static_cast<std::int32_t>(canopen::get_le(frame.data + vel->offset, 4));
      w.actual_radps = kinematics_.counts_per_s_to_wheel(axis, raw);
    }
    if (pos->pdo == pdo) {
      const auto raw = static_cast<std::int32_t>(canopen::get_le(frame.data + pos->offset, 4));
      w.position_raw = raw;
      w.angle_rad = kinematics_.counts_to_wheel_rad(axis, static_cast<double>(encoder_[axis].update(raw)));
      position_sync_[axis] = sync_count_;
      // One sample per SYNC, once both wheels have reported, stamped with that SYNC's time.
      if (position_sync_[0] == sync_count_ && position_sync_[1] == sync_count_ && published_sync_ != sync_count_) {
        published_sync_ = sync_count_;
        sample = {last_sync_, wheel_[0].angle_rad, wheel_[1].angle_rad};
        callback = on_encoder_;
        ++counters_.encoder_samples;
      }
    }
  }
  if (callback) callback(sample);
  return true;
}

void CanopenDriver::on_bus_event(const BusEvent& event) {
  std::lock_guard<std::mutex> lock(mutex_);
  switch (event.kind) {
    case BusEvent::Kind::kBusOff: trip(StopReason::kBusOff, master_.bus().name() + ": " + event.detail); break;
    case BusEvent::Kind::kIoError: trip(StopReason::kBusError, master_.bus().name() + ": " + event.detail); break;
    case BusEvent::Kind::kRestarted: log(master_.bus().name() + " restarted (release() to drive again)"); break;
    default: break;  // error frames, lost datagrams, malformed frames: counted by the bus
  }
}

std::unique_ptr<WheelDriver> make_canopen_driver(CanBus& bus, const DriverConfig& config) {
  return std::make_unique<CanopenDriver>(bus, config);
}

}  // namespace drive
