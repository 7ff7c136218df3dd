#pragma once
/// @file
/// server::CommandArbiter: every motion command (REST, WebSocket, DDS, nav) meets here and one
/// (v, omega) leaves for the wheels. Priorities: e-stop > teleop > goal. Thread-safe.

#include <cstdint>
#include <functional>
#include <mutex>
#include <optional>

#include "api/messages.hpp"
#include "api/time.hpp"

namespace server {

/// Construction options (units in the names; defaults on the fields).
struct ArbiterOptions {
  /// Teleop stops mattering this long after its last message (s). (default: 0.5)
  double teleop_deadman_s = 0.5;
  /// A goal (nav) suggestion stops mattering this long after it was given (s), so a stalled
  /// navigator stops the robot. (default: 0.5)
  double goal_timeout_s = 0.5;
  /// |v| limit handed to the wheels (m/s); larger commands are clamped and counted. (default: 1.0)
  double max_linear_mps = 1.0;
  /// |omega| limit handed to the wheels (rad/s). (default: 2.0)
  double max_angular_radps = 2.0;
};

/// One hand-off to the wheels.
struct ArbiterDecision {
  std::uint64_t seq = 0;  ///< 1, 2, ... in the order decisions were made
  api::Time t;            ///< clock at the decision
  double linear_mps = 0.0;
  double angular_radps = 0.0;
  api::CommandSource source = api::CommandSource::kNone;  ///< who won; kNone -> (0, 0)
  bool clamped = false;   ///< the winner's command exceeded a limit
};

/// Counters for /metrics.
struct ArbiterCounters {
  std::uint64_t teleop_messages = 0;
  std::uint64_t goal_suggestions = 0;
  std::uint64_t clamped = 0;             ///< decisions whose command was clamped
  std::uint64_t deadman_expiries = 0;    ///< times teleop went stale while it was in control
  std::uint64_t ignored_during_estop = 0;///< teleop / goal inputs dropped while latched
  std::uint64_t rejected_non_finite = 0; ///< inputs with NaN/inf, dropped
  std::uint64_t estops = 0;
  std::uint64_t releases = 0;
  std::uint64_t handoffs = 0;            ///< sink calls
};

class CommandArbiter {
 public:
  /// Receives each decision. Called with the arbiter's hand-off lock held (so decisions arrive in
  /// order, never two at once), but not its state lock: it may read the arbiter (last(),
  /// estopped()) but must not call teleop/estop/release/tick. E.g. a lambda calling
  /// drive::WheelDriver::command(d.linear_mps, d.angular_radps), and estop() when source is kEstop.
  using Sink = std::function<void(const ArbiterDecision&)>;
  using Clock = std::function<api::Time()>;

  CommandArbiter(ArbiterOptions options, Sink sink, Clock clock);
  CommandArbiter(const CommandArbiter&) = delete;
  CommandArbiter& operator=(const CommandArbiter&) = delete;

  /// A teleop message from any interface (already decoded and range-checked by the api codec).
  /// Hands the resulting decision to the sink at once (teleop-in to wheels-out latency).
  /// Ignored (counted) while the e-stop is latched.
  ArbiterDecision teleop(const api::TeleopCommand& command);
  /// A velocity suggestion of the navigator for the active goal; applies from the next tick.
  void suggest_goal(double linear_mps, double angular_radps);
  /// The navigator has no goal any more (reached, canceled): goal suggestions stop at once.
  void clear_goal();
  /// Latches the e-stop (idempotent) and hands (0, 0, kEstop) to the sink at once. Forgets the
  /// current teleop and goal suggestions, so nothing resumes by itself on release.
  ArbiterDecision estop();
  /// Releases the latch; the wheels stay at zero until a new teleop message or goal suggestion.
  void release();
  /// The periodic decision (call at a fixed rate, e.g. 50 Hz): applies the deadman and goal
  /// time-out and hands the result to the sink.
  ArbiterDecision tick();

  bool estopped() const;
  /// The last decision made (seq 0 before the first).
  ArbiterDecision last() const;
  ArbiterCounters counters() const;
  const ArbiterOptions& options() const { return options_; }

 private:
  struct Input {
    api::Time t;
    double linear_mps = 0.0;
    double angular_radps = 0.0;
  };

  // Decides under mutex_ (caller holds it).
  ArbiterDecision decide_locked(api::Time now);
  void hand_off(const ArbiterDecision& d);

  const ArbiterOptions options_;
  const Sink sink_;
  const Clock clock_;

  mutable std::mutex mutex_;
  bool estop_ = false;
  std::optional<Input> teleop_;
  std::optional<Input> goal_;
  bool teleop_in_control_ = false;
  ArbiterDecision last_;
  ArbiterCounters counters_;

  std::mutex sink_mutex_;
  std::uint64_t delivered_seq_ = 0;  // guarded by sink_mutex_
};

}  // namespace server
