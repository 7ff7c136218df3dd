#include "server/command_arbiter.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

namespace server {
namespace {

// Clamps v to [-limit, limit]; sets `clamped` when it had to.
double clamp_to(double v, double limit, bool& clamped) {
  if (v > limit) {
    clamped = true;
    return limit;
  }
  if (v < -limit) {
    clamped = true;
    return -limit;
  }
  return v;
}

}  // namespace

CommandArbiter::CommandArbiter(ArbiterOptions options, Sink sink, Clock clock)
    : options_(options), sink_(std::move(sink)), clock_(std::move(clock)) {
  if (!sink_ || !clock_) throw std::invalid_argument("CommandArbiter: sink and clock are required");
  if (!(options_.teleop_deadman_s > 0.0) || !(options_.goal_timeout_s > 0.0) ||
      !(options_.max_linear_mps >= 0.0) || !(options_.max_angular_radps >= 0.0)) {
    throw std::invalid_argument("CommandArbiter: time-outs must be > 0 and limits >= 0");
  }
}

ArbiterDecision CommandArbiter::decide_locked(api::Time now) {
  ArbiterDecision d;
  d.seq = last_.seq + 1;
  d.t = now;
  if (estop_) {
    d.source = api::CommandSource::kEstop;
  } else {
    const bool teleop_live = teleop_ && seconds_between(now, teleop_->t) < options_.teleop_deadman_s;
    const bool goal_live = goal_ && seconds_between(now, goal_->t) < options_.goal_timeout_s;
    if (teleop_in_control_ && !teleop_live) ++counters_.deadman_expiries;
    teleop_in_control_ = teleop_live;
    const Input* winner = nullptr;
    if (teleop_live) {
      winner = &*teleop_;
      d.source = api::CommandSource::kTeleop;
    } else if (goal_live) {
      winner = &*goal_;
      d.source = api::CommandSource::kGoal;
    }
    if (!teleop_live) teleop_.reset();
    if (!goal_live) goal_.reset();
    if (winner) {
      d.linear_mps = clamp_to(winner->linear_mps, options_.max_linear_mps, d.clamped);
      d.angular_radps = clamp_to(winner->angular_radps, options_.max_angular_radps, d.clamped);
      if (d.clamped) ++counters_.clamped;
    }
  }
  last_ = d;
  return d;
}

void CommandArbiter::hand_off(const ArbiterDecision& d) {
  std::lock_guard lock(sink_mutex_);
  // Two threads may decide in one order and arrive here in the other: never send an older one.
  if (d.seq <= delivered_seq_) return;
  delivered_seq_ = d.seq;
  sink_(d);
  std::lock_guard state_lock(mutex_);
  ++counters_.handoffs;
}

ArbiterDecision CommandArbiter::teleop(const api::TeleopCommand& c) {
  const api::Time now = clock_();
  ArbiterDecision d;
  {
    std::lock_guard lock(mutex_);
    if (!std::isfinite(c.linear_mps) || !std::isfinite(c.angular_radps)) {
      ++counters_.rejected_non_finite;
      return last_;
    }
    ++counters_.teleop_messages;
    if (estop_) {
      ++counters_.ignored_during_estop;
      return last_;
    }
    teleop_ = Input{now, c.linear_mps, c.angular_radps};
    d = decide_locked(now);
  }
  hand_off(d);
  return d;
}

void CommandArbiter::suggest_goal(double linear_mps, double angular_radps) {
  const api::Time now = clock_();
  std::lock_guard lock(mutex_);
  if (!std::isfinite(linear_mps) || !std::isfinite(angular_radps)) {
    ++counters_.rejected_non_finite;
    return;
  }
  ++counters_.goal_suggestions;
  if (estop_) {
    ++counters_.ignored_during_estop;
    return;
  }
  goal_ = Input{now, linear_mps, angular_radps};
}

void CommandArbiter::clear_goal() {
  std::lock_guard lock(mutex_);
  goal_.reset();
}

ArbiterDecision CommandArbiter::estop() {
  const api::Time now = clock_();
  ArbiterDecision d;
  {
    std::lock_guard lock(mutex_);
    if (!estop_) ++counters_.estops;
    estop_ = true;
    teleop_.reset();
    goal_.reset();
    teleop_in_control_ = false;
    d = decide_locked(now);
  }
  hand_off(d);
  return d;
}

void CommandArbiter::release() {
  std::lock_guard lock(mutex_);
  if (estop_) ++counters_.releases;
  estop_ = false;
}

ArbiterDecision CommandArbiter::tick() {
  const api::Time now = clock_();
  ArbiterDecision d;
  {
    std::lock_guard lock(mutex_);
    d = decide_locked(now);
  }
  hand_off(d);
  return d;
}

bool CommandArbiter::estopped() const {
  std::lock_guard lock(mutex_);
  return estop_;
}

ArbiterDecision CommandArbiter::last() const {
  std::lock_guard lock(mutex_);
  return last_;
}

ArbiterCounters CommandArbiter::counters() const {
  std::lock_guard lock(mutex_);
  return counters_;
}

}  // namespace server
