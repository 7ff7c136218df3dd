#include "drive/sim/cia402_node.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include "object_dictionary.hpp"

namespace drive::sim {

namespace p = drive::protocol;
using detail::Access;
using detail::Entry;
using detail::ObjectDictionary;
using detail::Type;
using p::DriveState;
using p::NmtState;
using p::SdoAbort;

namespace {

constexpr std::int64_t kStepNs = 1'000'000;  // the model's 1 ms grid
constexpr double kTwoPi = 6.283185307179586;
constexpr std::uint16_t kStatusInternalLimit = 0x0800;  // bit 11: the current limit is active
constexpr std::uint16_t kDeviceTypeIndex = 0x1000;
constexpr std::uint16_t kDeviceNameIndex = 0x1008;
constexpr std::uint16_t kIdentityIndex = 0x1018;
constexpr std::uint16_t kSupportedModesIndex = 0x6502;
constexpr std::uint32_t kDeviceType = 0x00020192;  // CiA 402, servo drive
constexpr int kPdoCount = 2;
constexpr int kMaxMapped = 8;

Entry ro(Type t, std::int64_t v, bool map_tx = false) {
  Entry e;
  e.type = t;
  e.access = Access::kRo;
  e.value = v;
  e.map_tx = map_tx;
  return e;
}
Entry constant(Type t, std::int64_t v) {
  Entry e = ro(t, v);
  e.access = Access::kConst;
  return e;
}
Entry rw(Type t, std::int64_t v, bool map_rx = false, std::int64_t min = 0, std::int64_t max = 0) {
  Entry e;
  e.type = t;
  e.access = Access::kRw;
  e.value = v;
  e.map_rx = map_rx;
  e.min = min;
  e.max = max;
  return e;
}

std::uint32_t cob_of(std::uint32_t entry) { return entry & 0x7FF; }
bool valid(std::uint32_t cob_entry) { return (cob_entry & p::kPdoInvalid) == 0; }

// CiA 301 restricted COB-IDs a PDO may not use.
bool restricted_cob(std::uint32_t id) {
  return id == 0x000 || (id >= 0x001 && id <= 0x07F) || id == 0x080 || (id >= 0x101 && id <= 0x180) ||
         (id >= 0x581 && id <= 0x5FF) || (id >= 0x601 && id <= 0x67F) || (id >= 0x6E0 && id <= 0x6FF) ||
         id >= 0x701;
}

double ramp(double d, double target, double acc, double dec, double dt) {
  if (d == target) return d;
  const bool away_from_zero = (target > d && d >= 0.0) || (target < d && d <= 0.0);
  const double step = (away_from_zero ? acc : dec) * dt;
  double next;
  if (target > d) {
    next = std::min(d + step, target);
    if (d < 0.0 && next > 0.0) next = 0.0;  // stop at zero: the rate changes there
  } else {
    next = std::max(d - step, target);
    if (d > 0.0 && next < 0.0) next = 0.0;
  }
  return next;
}

}  // namespace

struct Cia402Node::Impl {
  Cia402NodeOptions opt;
  SendFn send;
  double counts_per_rad;

  mutable std::mutex m;
  bool running = false;
  ObjectDictionary od;
  NodeCounters counters;
  std::vector<can_frame> outbox;  // sent after the lock is released

  // NMT
  NmtState nmt = NmtState::kBootUp;
  api::Time next_heartbeat;

  // CiA 402
  DriveState state = DriveState::kNotReadyToSwitchOn;
  std::uint16_t controlword = 0;
  std::uint16_t error_code = 0;
  std::uint8_t error_register = 0;
  double csv_target_counts_s = 0.0;  // mode 9: the target latched at the last SYNC

  // motor model
  double demand_counts_s = 0.0;
  double v_radps = 0.0;
  double current_a = 0.0;
  bool current_limited = false;
  double position_counts = 0.0;  // since construction (external: since the first reading)
  std::optional<double> ext_origin_rad;
  double ext_last_rad = 0.0;
  double ext_velocity_counts_s = 0.0;
  api::Time ext_last_t;
  api::Time model_t;
  bool model_started = false;

  // PDOs
  std::uint32_t tpdo_sync_count[kPdoCount] = {0, 0};
  std::deque<std::pair<api::Time, can_frame>> delayed;

  // SDO server
  enum class Xfer : std::uint8_t { kNone, kUpload, kDownload };
  Xfer xfer = Xfer::kNone;
  std::uint16_t xfer_index = 0;
  std::uint8_t xfer_sub = 0;
  std::vector<std::uint8_t> xfer_data;
  std::size_t xfer_offset = 0;
  std::optional<std::size_t> xfer_size;
  bool xfer_toggle = false;

  // fault injection
  bool heartbeat_paused = false;
  std::chrono::milliseconds tpdo_delay{0};
  bool ignore_controlword = false;
  bool ignore_nmt = false;
  bool over_current_persistent = false;

  // stepping thread
  std::thread thread;
  std::condition_variable wake;
  bool stop_thread = false;

  explicit Impl(Cia402NodeOptions o, SendFn s) : opt(std::move(o)), send(std::move(s)) {
    counts_per_rad = opt.encoder_counts_per_rev / kTwoPi;
    load_communication_defaults();
    load_application_defaults();
  }

  std::uint8_t id() const { return opt.node_id; }

  // ---------------------------------------------------------------- object dictionary
  void load_communication_defaults() {
    od.erase_range(0x1000, 0x1FFF);
    od.add(kDeviceTypeIndex, 0, constant(Type::kU32, kDeviceType));
    od.add(p::kErrorRegister, 0, ro(Type::kU8, 0));
    Entry name;
    name.type = Type::kString;
    name.access = Access::kConst;
    name.text = opt.device_name;
    od.add(kDeviceNameIndex, 0, name);
    od.add(p::kProducerHeartbeatTime, 0, rw(Type::kU16, opt.heartbeat_period.count()));
    od.add(kIdentityIndex, 0, constant(Type::kU8, 4));
    od.add(kIdentityIndex, 1, constant(Type::kU32, 0));       // vendor id: none
    od.add(kIdentityIndex, 2, constant(Type::kU32, 0x402));   // product code
    od.add(kIdentityIndex, 3, constant(Type::kU32, 1));       // revision
    od.add(kIdentityIndex, 4, constant(Type::kU32, id()));    // serial: the node id
    const bool proj = opt.project_pdo_defaults;
    const std::uint32_t rpdo_cob[kPdoCount] = {p::kRpdo1Base + id(), p::kRpdo2Base + id()};
    const std::uint32_t tpdo_cob[kPdoCount] = {p::kTpdo1Base + id(), p::kTpdo2Base + id()};
    std::vector<std::uint32_t> rmap[kPdoCount], tmap[kPdoCount];
    if (proj) {
      rmap[0] = {p::mapping_entry(p::kControlword, 0, 16), p::mapping_entry(p::kModesOfOperation, 0, 8)};
      rmap[1] = {p::mapping_entry(p::kTargetVelocity, 0, 32)};
      tmap[0] = {p::mapping_entry(p::kStatusword, 0, 16), p::mapping_entry(p::kModesDisplay, 0, 8)};
      tmap[1] = {p::mapping_entry(p::kPositionActual, 0, 32), p::mapping_entry(p::kVelocityActual, 0, 32)};
    } else {
      rmap[0] = {p::mapping_entry(p::kControlword, 0, 16)};
      tmap[0] = {p::mapping_entry(p::kStatusword, 0, 16)};
    }
    for (int n = 0; n < kPdoCount; ++n) {
      const bool on = proj || n == 0;
      const auto r = static_cast<std::uint16_t>(p::kRpdoCommunicationBase + n);
      const auto t = static_cast<std::uint16_t>(p::kTpdoCommunicationBase + n);
      od.add(r, 0, constant(Type::kU8, 2));
      od.add(r, 1, rw(Type::kU32, rpdo_cob[n] | (on ? 0u : p::kPdoInvalid)));
      od.add(r, 2, rw(Type::kU8, 255));
      od.add(t, 0, constant(Type::kU8, 2));
      od.add(t, 1, rw(Type::kU32, tpdo_cob[n] | (on ? 0u : p::kPdoInvalid)));
      od.add(t, 2, rw(Type::kU8, p::kTransmissionEverySync));
      const auto rm = static_cast<std::uint16_t>(p::kRpdoMappingBase + n);
      const auto tm = static_cast<std::uint16_t>(p::kTpdoMappingBase + n);
      od.add(rm, 0, rw(Type::kU8, static_cast<std::int64_t>(rmap[n].size()), false, 0, kMaxMapped));
      od.add(tm, 0, rw(Type::kU8, static_cast<std::int64_t>(tmap[n].size()), false, 0, kMaxMapped));
      for (int s = 1; s <= kMaxMapped; ++s) {
        const auto i = static_cast<std::size_t>(s - 1);
        od.add(rm, static_cast<std::uint8_t>(s), rw(Type::kU32, i < rmap[n].size() ? rmap[n][i] : 0));
        od.add(tm, static_cast<std::uint8_t>(s), rw(Type::kU32, i < tmap[n].size() ? tmap[n][i] : 0));
      }
    }
    for (auto& c : tpdo_sync_count) c = 0;
  }

  void load_application_defaults() {
    od.erase_range(0x2000, 0x9FFF);
    const double a_max_counts = opt.motor.max_acceleration_radps2() * counts_per_rad;
    const auto profile = static_cast<std::int64_t>(std::max(1.0, std::round(a_max_counts / 4.0)));
    const auto quick = static_cast<std::int64_t>(std::max(1.0, std::round(a_max_counts)));
    od.add(p::kErrorCode, 0, ro(Type::kU16, 0));
    od.add(p::kControlword, 0, rw(Type::kU16, 0, true));
    od.add(p::kStatusword, 0, ro(Type::kU16, 0, true));
    od.add(p::kModesOfOperation, 0, rw(Type::kI8, 0, true));
    od.add(p::kModesDisplay, 0, ro(Type::kI8, 0, true));
    od.add(p::kPositionActual, 0, ro(Type::kI32, 0, true));
    od.add(p::kVelocityActual, 0, ro(Type::kI32, 0, true));
    od.add(p::kProfileAcceleration, 0, rw(Type::kU32, profile, true, 1, UINT32_MAX));
    od.add(p::kProfileDeceleration, 0, rw(Type::kU32, profile, true, 1, UINT32_MAX));
    od.add(p::kQuickStopDeceleration, 0, rw(Type::kU32, quick, true, 1, UINT32_MAX));
    od.add(p::kTargetVelocity, 0, rw(Type::kI32, 0, true));
    od.add(kSupportedModesIndex, 0, constant(Type::kU32, (1u << 2) | (1u << 8)));  // pv, csv
    state = DriveState::kSwitchOnDisabled;
    controlword = 0;
    error_code = 0;
    error_register = 0;
    csv_target_counts_s = 0.0;
    if (over_current_persistent) {
      state = DriveState::kFault;
      error_code = p::kErrorOverCurrent;
      error_register = 0x03;
    }
  }

  std::int8_t mode() const { return static_cast<std::int8_t>(od.value(p::kModesOfOperation, 0)); }

  std::int32_t position_actual() const {
    const auto total = static_cast<std::int64_t>(opt.initial_position_counts) + std::llround(position_counts);
    return static_cast<std::int32_t>(static_cast<std::uint32_t>(total));  // wraps at 2^31 like a drive
  }

  double velocity_actual_counts_s() const {
    return opt.external_position_rad ? ext_velocity_counts_s : v_radps * counts_per_rad;
  }

  double effective_target() const {
    if (controlword & p::controlword::kHalt) return 0.0;
    if (mode() == p::kModeProfileVelocity) return static_cast<double>(od.value(p::kTargetVelocity, 0));
    if (mode() == p::kModeCyclicSyncVelocity) return csv_target_counts_s;
    return 0.0;
  }

  std::uint16_t statusword() const {
    std::uint16_t sw = p::encode_statusword(state);
    switch (state) {
      case DriveState::kReadyToSwitchOn:
      case DriveState::kSwitchedOn:
      case DriveState::kOperationEnabled:
      case DriveState::kQuickStopActive:
      case DriveState::kFaultReactionActive: sw |= p::kStatusVoltageEnabled; break;
      default: break;
    }
    sw |= p::kStatusRemote;
    const double v = velocity_actual_counts_s();
    if (state == DriveState::kOperationEnabled) {
      const double target = effective_target();
      const double window = std::max(20.0, 0.01 * std::abs(target));
      if (demand_counts_s == target && std::abs(v - target) <= window) sw |= p::kStatusTargetReached;
      if (current_limited) sw |= kStatusInternalLimit;
    } else if (state == DriveState::kQuickStopActive && demand_counts_s == 0.0 && std::abs(v) <= 20.0) {
      sw |= p::kStatusTargetReached;
    }
    return sw;
  }

  // The values computed from the node's state, written into their entries before any read.
  void refresh() {
    od.set(p::kErrorRegister, 0, error_register);
    od.set(p::kErrorCode, 0, error_code);
    od.set(p::kStatusword, 0, statusword());
    od.set(p::kModesDisplay, 0, mode());
    od.set(p::kPositionActual, 0, position_actual());
    od.set(p::kVelocityActual, 0,
           static_cast<std::int32_t>(std::clamp(std::round(velocity_actual_counts_s()), -2147483648.0, 2147483647.0)));
  }

  // ---------------------------------------------------------------- writes
  bool pdo_valid(std::uint16_t comm_index) const { return valid(static_cast<std::uint32_t>(od.value(comm_index, 1))); }

  std::optional<SdoAbort> check_mapping_entry(std::uint32_t entry, bool rx) const {
    if (entry == 0) return std::nullopt;
    const auto index = static_cast<std::uint16_t>(entry >> 16);
    const auto sub = static_cast<std::uint8_t>(entry >> 8);
    const auto bits = static_cast<std::uint8_t>(entry);
    const Entry* e = od.find(index, sub);
    if (!e) return SdoAbort::kNoObject;
    if (!(rx ? e->map_rx : e->map_tx) || bits != 8 * detail::type_size(e->type)) return SdoAbort::kCannotMapToPdo;
    return std::nullopt;
  }

  // Object-specific rules on top of type and range (CiA 301 PDO parameters, CiA 402 modes).
  std::optional<SdoAbort> check_object(std::uint16_t index, std::uint8_t sub, std::int64_t v) const {
    const bool rpdo_comm = index >= p::kRpdoCommunicationBase && index < p::kRpdoCommunicationBase + kPdoCount;
    const bool tpdo_comm = index >= p::kTpdoCommunicationBase && index < p::kTpdoCommunicationBase + kPdoCount;
    const bool rpdo_map = index >= p::kRpdoMappingBase && index < p::kRpdoMappingBase + kPdoCount;
    const bool tpdo_map = index >= p::kTpdoMappingBase && index < p::kTpdoMappingBase + kPdoCount;
    if (rpdo_comm || tpdo_comm) {
      if (sub == 1) {
        const auto now = static_cast<std::uint32_t>(od.value(index, 1));
        const auto next = static_cast<std::uint32_t>(v);
        if (next & 0x20000000u) return SdoAbort::kValueRange;  // no 29-bit identifiers
        if (valid(next) && restricted_cob(cob_of(next))) return SdoAbort::kValueRange;
        if (valid(now) && valid(next) && cob_of(now) != cob_of(next)) return SdoAbort::kValueRange;
      } else if (sub == 2) {
        if (v > 240 && v < 254) return SdoAbort::kValueRange;
      }
    }
    if (rpdo_map || tpdo_map) {
      const auto comm = static_cast<std::uint16_t>(index - (rpdo_map ? p::kRpdoMappingBase : p::kTpdoMappingBase) +
                                                   (rpdo_map ? p::kRpdoCommunicationBase : p::kTpdoCommunicationBase));
      // CiA 301: the mapping changes only while the PDO is invalid, entries only while sub 0 is 0.
      if (pdo_valid(comm)) return SdoAbort::kUnsupportedAccess;
      if (sub == 0) {
        unsigned bits = 0;
        for (int s = 1; s <= v; ++s) {
          const auto entry = static_cast<std::uint32_t>(od.value(index, static_cast<std::uint8_t>(s)));
          if (entry == 0) return SdoAbort::kCannotMapToPdo;
          if (auto why = check_mapping_entry(entry, rpdo_map)) return why;
          bits += entry & 0xFF;
        }
        if (bits > 64) return SdoAbort::kPdoTooLong;
      } else {
        if (od.value(index, 0) != 0) return SdoAbort::kUnsupportedAccess;
        if (auto why = check_mapping_entry(static_cast<std::uint32_t>(v), rpdo_map)) return why;
      }
    }
    if (index == p::kModesOfOperation) {
      if (v != 0 && v != p::kModeProfileVelocity && v != p::kModeCyclicSyncVelocity) return SdoAbort::kValueRange;
    }
    return std::nullopt;
  }

  /// Writes `data` into (index, sub) with every check; side effects run after the store.
  std::optional<SdoAbort> write(std::uint16_t index, std::uint8_t sub, const std::vector<std::uint8_t>& data,
                                api::Time now) {
    SdoAbort why{};
    Entry* e = od.find(index, sub, &why);
    if (!e) return why;
    std::int64_t v = 0;
    if (auto bad = ObjectDictionary::check_write(*e, data, &v)) return bad;
    if (e->type == Type::kString) {
      e->text.assign(data.begin(), data.end());
      return std::nullopt;
    }
    if (auto bad = check_object(index, sub, v)) return bad;
    e->value = v;
    after_write(index, sub, now);
    return std::nullopt;
  }

  void after_write(std::uint16_t index, std::uint8_t sub, api::Time now) {
    if (index == p::kControlword) {
      ++counters.controlwords;
      const auto cw = static_cast<std::uint16_t>(od.value(p::kControlword, 0));
      if (ignore_controlword) {
        ++counters.controlwords_ignored;
        return;
      }
      apply_controlword(cw);
    } else if (index == p::kProducerHeartbeatTime) {
      next_heartbeat = now + static_cast<double>(od.value(index, 0)) * 1e-3;
    } else if (index >= p::kTpdoCommunicationBase && index < p::kTpdoCommunicationBase + kPdoCount && sub == 2) {
      tpdo_sync_count[index - p::kTpdoCommunicationBase] = 0;
    }
  }

  // ---------------------------------------------------------------- CiA 402
  void enter(DriveState next) {
    const bool was_enabled = state == DriveState::kOperationEnabled || state == DriveState::kQuickStopActive;
    if (next == DriveState::kOperationEnabled && !was_enabled) {
      demand_counts_s = v_radps * counts_per_rad;  // take over from the motor's present speed
      csv_target_counts_s = demand_counts_s;
    }
    state = next;
  }

  void apply_controlword(std::uint16_t cw) {
    const bool rising_reset = (cw & p::controlword::kFaultReset) && !(controlword & p::controlword::kFaultReset);
    controlword = cw;
    if (state == DriveState::kFault) {
      if (rising_reset) {
        if (over_current_persistent) {
          raise_over_current_locked();
        } else {
          error_code = 0;
          error_register = 0;
          enter(DriveState::kSwitchOnDisabled);
          emcy(0x0000);  // error reset
        }
      }
      return;
    }
    if (state == DriveState::kFaultReactionActive || (cw & p::controlword::kFaultReset)) return;
    const bool disable_voltage = (cw & 0x02) == 0;
    const bool quick_stop = (cw & 0x06) == 0x02;
    const bool shutdown = (cw & 0x07) == 0x06;
    const bool switch_on = (cw & 0x0F) == 0x07;
    const bool enable = (cw & 0x0F) == 0x0F;
    switch (state) {
      case DriveState::kNotReadyToSwitchOn: break;
      case DriveState::kSwitchOnDisabled:
        if (shutdown) enter(DriveState::kReadyToSwitchOn);
        break;
      case DriveState::kReadyToSwitchOn:
        if (switch_on) enter(DriveState::kSwitchedOn);
        if (enable) {
          enter(DriveState::kSwitchedOn);
          enter(DriveState::kOperationEnabled);
        }
        if (disable_voltage || quick_stop) enter(DriveState::kSwitchOnDisabled);
        break;
      case DriveState::kSwitchedOn:
        if (enable) enter(DriveState::kOperationEnabled);
        if (shutdown) enter(DriveState::kReadyToSwitchOn);
        if (disable_voltage || quick_stop) enter(DriveState::kSwitchOnDisabled);
        break;
      case DriveState::kOperationEnabled:
        if (switch_on) enter(DriveState::kSwitchedOn);  // disable operation
        if (shutdown) enter(DriveState::kReadyToSwitchOn);
        if (disable_voltage) enter(DriveState::kSwitchOnDisabled);
        if (quick_stop) enter(DriveState::kQuickStopActive);
        break;
      case DriveState::kQuickStopActive:  // quick stop option code 6: stop, then stay
        if (enable) enter(DriveState::kOperationEnabled);
        if (disable_voltage) enter(DriveState::kSwitchOnDisabled);
        break;
      case DriveState::kFaultReactionActive:
      case DriveState::kFault: break;
    }
  }

  void raise_over_current_locked() {
    error_code = p::kErrorOverCurrent;
    error_register = 0x03;  // generic + current
    state = DriveState::kFaultReactionActive;
    emcy(p::kErrorOverCurrent);
  }

  void emcy(std::uint16_t code) {
    if (nmt == NmtState::kStopped || nmt == NmtState::kBootUp) return;
    queue(make_frame(p::kEmcyBase + id(), {static_cast<std::uint8_t>(code), static_cast<std::uint8_t>(code >> 8),
                                           error_register, 0, 0, 0, 0, 0}));
    ++counters.emcy_sent;
  }

  // ---------------------------------------------------------------- model
  void substep(double dt) {
    const double acc = static_cast<double>(od.value(p::kProfileAcceleration, 0));
    const double dec = static_cast<double>(od.value(p::kProfileDeceleration, 0));
    const double quick = static_cast<double>(od.value(p::kQuickStopDeceleration, 0));
    const double v_max_counts = opt.motor.max_velocity_radps * counts_per_rad;
    bool powered = true;
    switch (state) {
      case DriveState::kOperationEnabled:
        if (mode() == p::kModeCyclicSyncVelocity && !(controlword & p::controlword::kHalt)) {
          demand_counts_s = csv_target_counts_s;
        } else {
          demand_counts_s = ramp(demand_counts_s, effective_target(), acc, dec, dt);
        }
        break;
      case DriveState::kQuickStopActive:
      case DriveState::kFaultReactionActive:
        demand_counts_s = ramp(demand_counts_s, 0.0, quick, quick, dt);
        if (state == DriveState::kFaultReactionActive && demand_counts_s == 0.0) state = DriveState::kFault;
        break;
      default:
        demand_counts_s = 0.0;
        powered = false;
        break;
    }
    demand_counts_s = std::clamp(demand_counts_s, -v_max_counts, v_max_counts);
    const double demand_radps = demand_counts_s / counts_per_rad;
    const double a_limit = opt.motor.max_acceleration_radps2();
    const double wanted = (demand_radps - v_radps) / opt.motor.time_constant_s;
    // Without power the motor coasts down on the same time constant, with no current.
    const double a = powered ? std::clamp(wanted, -a_limit, a_limit) : wanted;
    current_limited = powered && std::abs(wanted) > a_limit;
    const double v_next = v_radps + a * dt;
    current_a = powered ? opt.motor.inertia_kgm2 * a / opt.motor.torque_constant_nm_per_a : 0.0;
    position_counts += 0.5 * (v_radps + v_next) * dt * counts_per_rad;
    v_radps = v_next;
  }

  void advance(api::Time t, std::optional<double> ext_rad) {
    if (!model_started) return;
    while (model_t.ns() + kStepNs <= t.ns()) {
      model_t = api::Time::from_ns(model_t.ns() + kStepNs);
      substep(static_cast<double>(kStepNs) * 1e-9);
      const std::int64_t period_ms = od.value(p::kProducerHeartbeatTime, 0);
      if (nmt != NmtState::kBootUp && period_ms > 0 && model_t >= next_heartbeat) {
        if (!heartbeat_paused) {
          queue(make_frame(p::kHeartbeatBase + id(), {static_cast<std::uint8_t>(nmt)}));
          ++counters.heartbeats_sent;
        }
        next_heartbeat = next_heartbeat + static_cast<double>(period_ms) * 1e-3;
        if (next_heartbeat <= model_t) next_heartbeat = model_t + static_cast<double>(period_ms) * 1e-3;
      }
      while (!delayed.empty() && delayed.front().first <= model_t) {
        queue(delayed.front().second);
        ++counters.tpdos_sent;
        delayed.pop_front();
      }
    }
    if (ext_rad) {
      if (!ext_origin_rad) {
        ext_origin_rad = *ext_rad;
        ext_last_rad = *ext_rad;
        ext_last_t = t;
        ext_velocity_counts_s = 0.0;
      }
      const double dt = api::seconds_between(t, ext_last_t);
      if (dt > 0.0) {
        const double raw = (*ext_rad - ext_last_rad) * counts_per_rad / dt;
        const double alpha = 1.0 - std::exp(-dt / 0.005);
        ext_velocity_counts_s += alpha * (raw - ext_velocity_counts_s);
        ext_last_rad = *ext_rad;
        ext_last_t = t;
      }
      position_counts = (*ext_rad - *ext_origin_rad) * counts_per_rad;
    }
  }

  // ---------------------------------------------------------------- frames
  void queue(const can_frame& f) { outbox.push_back(f); }

  std::vector<can_frame> take_outbox() {
    std::vector<can_frame> out;
    out.swap(outbox);
    return out;
  }

  void boot(api::Time now) {
    nmt = NmtState::kBootUp;
    xfer = Xfer::kNone;
    delayed.clear();
    queue(make_frame(p::kHeartbeatBase + id(), {static_cast<std::uint8_t>(NmtState::kBootUp)}));
    nmt = NmtState::kPreOperational;
    next_heartbeat = now + static_cast<double>(od.value(p::kProducerHeartbeatTime, 0)) * 1e-3;
  }

  void handle_nmt(const can_frame& f, api::Time now) {
    if (f.can_dlc < 2) {
      ++counters.nmt_ignored;
      return;
    }
    if (f.data[1] != 0 && f.data[1] != id()) {
      ++counters.not_for_us;
      return;
    }
    if (ignore_nmt) {
      ++counters.nmt_ignored;
      return;
    }
    switch (static_cast<p::NmtCommand>(f.data[0])) {
      case p::NmtCommand::kStart:
        if (nmt != NmtState::kOperational) {
          for (auto& c : tpdo_sync_count) c = 0;
        }
        nmt = NmtState::kOperational;
        break;
      case p::NmtCommand::kStop:
        nmt = NmtState::kStopped;
        xfer = Xfer::kNone;
        break;
      case p::NmtCommand::kPreOperational: nmt = NmtState::kPreOperational; break;
      case p::NmtCommand::kResetNode:
        load_application_defaults();
        load_communication_defaults();
        boot(now);
        break;
      case p::NmtCommand::kResetCommunication:
        load_communication_defaults();
        boot(now);
        break;
      default: ++counters.nmt_ignored; return;
    }
    ++counters.nmt_commands;
  }

  void sdo_send(std::initializer_list<std::uint8_t> bytes) {
    can_frame f = make_frame(p::kSdoTxBase + id(), {});
    f.can_dlc = 8;
    std::copy(bytes.begin(), bytes.end(), f.data);
    queue(f);
  }

  void sdo_abort(std::uint16_t index, std::uint8_t sub, SdoAbort code) {
    const auto c = static_cast<std::uint32_t>(code);
    sdo_send({p::kSdoAbort, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub,
              static_cast<std::uint8_t>(c), static_cast<std::uint8_t>(c >> 8), static_cast<std::uint8_t>(c >> 16),
              static_cast<std::uint8_t>(c >> 24)});
    ++counters.sdo_aborts_sent;
    xfer = Xfer::kNone;
  }

  void sdo_ack_download(std::uint16_t index, std::uint8_t sub) {
    sdo_send({p::kSdoScsDownloadInitiate, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub,
              0, 0, 0, 0});
  }

  void handle_sdo(const can_frame& f, api::Time now) {
    if (nmt == NmtState::kStopped || f.can_dlc != 8) {
      ++counters.sdo_ignored;
      return;
    }
    ++counters.sdo_requests;
    const std::uint8_t cmd = f.data[0];
    const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    const std::uint8_t sub = f.data[3];
    switch (cmd >> 5) {
      case 1: {  // download initiate
        xfer = Xfer::kNone;
        const bool expedited = cmd & 0x02;
        const bool sized = cmd & 0x01;
        SdoAbort why{};
        Entry* e = od.find(index, sub, &why);
        if (!e) return sdo_abort(index, sub, why);
        if (expedited) {
          const std::size_t n = sized ? 4u - ((cmd >> 2) & 0x03) : std::max<std::size_t>(1, detail::type_size(e->type));
          std::vector<std::uint8_t> data(f.data + 4, f.data + 4 + std::min<std::size_t>(n, 4));
          if (auto bad = write(index, sub, data, now)) return sdo_abort(index, sub, *bad);
          return sdo_ack_download(index, sub);
        }
        if (e->access != Access::kRw) return sdo_abort(index, sub, SdoAbort::kReadOnly);
        xfer_size.reset();
        if (sized) {
          const std::size_t size = f.data[4] | (f.data[5] << 8) | (f.data[6] << 16) |
                                   (static_cast<std::size_t>(f.data[7]) << 24);
          const std::size_t want = detail::type_size(e->type);
          if (want != 0 && size > want) return sdo_abort(index, sub, SdoAbort::kLengthTooHigh);
          if (want != 0 && size < want) return sdo_abort(index, sub, SdoAbort::kLengthTooLow);
          xfer_size = size;
        }
        xfer = Xfer::kDownload;
        xfer_index = index;
        xfer_sub = sub;
        xfer_data.clear();
        xfer_toggle = false;
        return sdo_ack_download(index, sub);
      }
      case 0: {  // download segment
        if (xfer != Xfer::kDownload) return sdo_abort(0, 0, SdoAbort::kUnknownCommand);
        const bool toggle = cmd & 0x10;
        if (toggle != xfer_toggle) return sdo_abort(xfer_index, xfer_sub, SdoAbort::kToggleBit);
        const std::size_t n = 7u - ((cmd >> 1) & 0x07);
        xfer_data.insert(xfer_data.end(), f.data + 1, f.data + 1 + n);
        if (xfer_size && xfer_data.size() > *xfer_size) return sdo_abort(xfer_index, xfer_sub, SdoAbort::kLengthTooHigh);
        if (cmd & 0x01) {  // last segment: commit, then ack
          if (xfer_size && xfer_data.size() != *xfer_size) {
            return sdo_abort(xfer_index, xfer_sub, SdoAbort::kLengthTooLow);
          }
          if (auto bad = write(xfer_index, xfer_sub, xfer_data, now)) return sdo_abort(xfer_index, xfer_sub, *bad);
          xfer = Xfer::kNone;
        }
        xfer_toggle = !xfer_toggle;
        sdo_send({static_cast<std::uint8_t>(p::kSdoScsDownloadSegment | (toggle ? 0x10 : 0)), 0, 0, 0, 0, 0, 0, 0});
        return;
      }
      case 2: {  // upload initiate
        xfer = Xfer::kNone;
        SdoAbort why{};
        Entry* e = od.find(index, sub, &why);
        if (!e) return sdo_abort(index, sub, why);
        refresh();
        const std::vector<std::uint8_t> bytes = ObjectDictionary::encode(*e);
        const auto lo = static_cast<std::uint8_t>(index), hi = static_cast<std::uint8_t>(index >> 8);
        if (bytes.size() <= 4 && !bytes.empty()) {
          can_frame r = make_frame(p::kSdoTxBase + id(), {});
          r.can_dlc = 8;
          r.data[0] = static_cast<std::uint8_t>(p::kSdoScsUploadInitiate | ((4 - bytes.size()) << 2) | 0x03);
          r.data[1] = lo;
          r.data[2] = hi;
          r.data[3] = sub;
          std::copy(bytes.begin(), bytes.end(), r.data + 4);
          queue(r);
          return;
        }
        const auto size = static_cast<std::uint32_t>(bytes.size());
        sdo_send({static_cast<std::uint8_t>(p::kSdoScsUploadInitiate | 0x01), lo, hi, sub, static_cast<std::uint8_t>(size),
                  static_cast<std::uint8_t>(size >> 8), static_cast<std::uint8_t>(size >> 16),
                  static_cast<std::uint8_t>(size >> 24)});
        xfer = Xfer::kUpload;
        xfer_index = index;
        xfer_sub = sub;
        xfer_data = bytes;
        xfer_offset = 0;
        xfer_toggle = false;
        return;
      }
      case 3: {  // upload segment
        if (xfer != Xfer::kUpload) return sdo_abort(0, 0, SdoAbort::kUnknownCommand);
        const bool toggle = cmd & 0x10;
        if (toggle != xfer_toggle) return sdo_abort(xfer_index, xfer_sub, SdoAbort::kToggleBit);
        const std::size_t n = std::min<std::size_t>(7, xfer_data.size() - xfer_offset);
        const bool last = xfer_offset + n == xfer_data.size();
        can_frame r = make_frame(p::kSdoTxBase + id(), {});
        r.can_dlc = 8;
        r.data[0] = static_cast<std::uint8_t>(p::kSdoScsUploadSegment | (toggle ? 0x10 : 0) | ((7 - n) << 1) |
                                              (last ? 0x01 : 0));
        std::copy_n(xfer_data.begin() + static_cast<std::ptrdiff_t>(xfer_offset), n, r.data + 1);
        queue(r);
        xfer_offset += n;
        xfer_toggle = !xfer_toggle;
        if (last) xfer = Xfer::kNone;
        return;
      }
      case 4:  // abort from the client: no answer
        xfer = Xfer::kNone;
        return;
      default:  // block transfers are not supported
        return sdo_abort(index, sub, SdoAbort::kUnknownCommand);
    }
  }

  std::vector<std::uint32_t> mapping(std::uint16_t map_index) const {
    std::vector<std::uint32_t> out;
    const std::int64_t n = od.value(map_index, 0);
    for (int s = 1; s <= n; ++s) out.push_back(static_cast<std::uint32_t>(od.value(map_index, static_cast<std::uint8_t>(s))));
    return out;
  }

  // The RPDO number (0-based) whose valid COB-ID is `id`, or -1.
  int rpdo_for(std::uint32_t cob) const {
    for (int n = 0; n < kPdoCount; ++n) {
      const auto entry = static_cast<std::uint32_t>(od.value(static_cast<std::uint16_t>(p::kRpdoCommunicationBase + n), 1));
      if (valid(entry) && cob_of(entry) == cob) return n;
    }
    return -1;
  }

  void handle_rpdo(int n, const can_frame& f, api::Time now) {
    if (nmt != NmtState::kOperational) {
      ++counters.rpdos_not_operational;
      return;
    }
    const auto map = mapping(static_cast<std::uint16_t>(p::kRpdoMappingBase + n));
    std::size_t bytes = 0;
    for (std::uint32_t e : map) bytes += (e & 0xFF) / 8;
    if (f.can_dlc < bytes) {
      ++counters.rpdos_short;
      return;
    }
    if (f.can_dlc > bytes) ++counters.rpdos_long;
    ++counters.rpdos;
    std::size_t at = 0;
    for (std::uint32_t e : map) {
      const std::size_t len = (e & 0xFF) / 8;
      std::vector<std::uint8_t> data(f.data + at, f.data + at + len);
      at += len;
      if (write(static_cast<std::uint16_t>(e >> 16), static_cast<std::uint8_t>(e >> 8), data, now)) {
        ++counters.rpdo_values_rejected;
      }
    }
  }

  void handle_sync(api::Time now) {
    ++counters.syncs;
    if (nmt != NmtState::kOperational) return;
    if (state == DriveState::kOperationEnabled && mode() == p::kModeCyclicSyncVelocity) {
      csv_target_counts_s = static_cast<double>(od.value(p::kTargetVelocity, 0));
    }
    refresh();
    for (int n = 0; n < kPdoCount; ++n) {
      const auto comm = static_cast<std::uint16_t>(p::kTpdoCommunicationBase + n);
      const auto entry = static_cast<std::uint32_t>(od.value(comm, 1));
      const std::int64_t type = od.value(comm, 2);
      if (!valid(entry) || type < 1 || type > 240) continue;  // only synchronous cyclic types are sent
      if (++tpdo_sync_count[n] < type) continue;
      tpdo_sync_count[n] = 0;
      can_frame f = make_frame(cob_of(entry), {});
      std::size_t at = 0;
      for (std::uint32_t e : mapping(static_cast<std::uint16_t>(p::kTpdoMappingBase + n))) {
        const Entry* obj = od.find(static_cast<std::uint16_t>(e >> 16), static_cast<std::uint8_t>(e >> 8));
        if (!obj) continue;
        const auto bytes = ObjectDictionary::encode(*obj);
        const std::size_t len = std::min<std::size_t>((e & 0xFF) / 8, 8 - at);
        std::copy_n(bytes.begin(), std::min(len, bytes.size()), f.data + at);
        at += len;
      }
      f.can_dlc = static_cast<std::uint8_t>(at);
      if (tpdo_delay.count() > 0) {
        delayed.emplace_back(now + static_cast<double>(tpdo_delay.count()) * 1e-3, f);
      } else {
        queue(f);
        ++counters.tpdos_sent;
      }
    }
  }

  void handle(const can_frame& f, api::Time now) {
    ++counters.frames;
    if (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG) || f.can_dlc > CAN_MAX_DLEN) {
      ++counters.not_for_us;
      return;
    }
    const std::uint32_t cob = f.can_id & CAN_SFF_MASK;
    if (cob == p::kNmt) return handle_nmt(f, now);
    if (nmt == NmtState::kBootUp) return;
    if (cob == p::kSync) return handle_sync(now);
    if (cob == p::kSdoRxBase + id()) return handle_sdo(f, now);
    if (nmt != NmtState::kStopped) {
      if (const int n = rpdo_for(cob); n >= 0) return handle_rpdo(n, f, now);
    }
    ++counters.not_for_us;
  }

  void flush(std::vector<can_frame> frames) {
    for (const auto& f : frames) {
      if (send(f)) {
        std::lock_guard<std::mutex> lock(m);
        ++counters.send_errors;
      }
    }
  }
};

Cia402Node::Cia402Node(Cia402NodeOptions options, SendFn send) {
  if (options.node_id < 1 || options.node_id > 127) throw std::invalid_argument("Cia402Node: node id must be 1..127");
  const auto& mm = options.motor;
  if (!(options.encoder_counts_per_rev > 0) || !(options.gear_ratio > 0) || !(mm.time_constant_s > 0) ||
      !(mm.max_current_a > 0) || !(mm.torque_constant_nm_per_a > 0) || !(mm.inertia_kgm2 > 0) ||
      !(mm.max_velocity_radps > 0)) {
    throw std::invalid_argument("Cia402Node: counts per rev, gear ratio and motor parameters must be > 0");
  }
  if (options.heartbeat_period.count() < 0 || options.heartbeat_period.count() > 0xFFFF) {
    throw std::invalid_argument("Cia402Node: heartbeat period must be 0..65535 ms");
  }
  if (!options.clock || !send) throw std::invalid_argument("Cia402Node: clock and send must be set");
  impl_ = std::make_unique<Impl>(std::move(options), std::move(send));
}

Cia402Node::~Cia402Node() { stop(); }

void Cia402Node::start() {
  const api::Time now = impl_->opt.clock();
  std::vector<can_frame> out;
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    if (impl_->running) return;
    impl_->running = true;
    impl_->model_t = now;
    impl_->model_started = true;
    impl_->state = impl_->over_current_persistent ? DriveState::kFault : DriveState::kSwitchOnDisabled;
    impl_->boot(now);
    out = impl_->take_outbox();
    impl_->stop_thread = false;
  }
  impl_->flush(std::move(out));
  if (impl_->opt.run_thread) {
    impl_->thread = std::thread([this] {
      auto next = std::chrono::steady_clock::now();
      std::unique_lock<std::mutex> lock(impl_->m);
      while (!impl_->stop_thread) {
        next += std::chrono::milliseconds(1);
        lock.unlock();
        step_to(impl_->opt.clock());
        lock.lock();
        impl_->wake.wait_until(lock, next, [&] { return impl_->stop_thread; });
        const auto now_wall = std::chrono::steady_clock::now();
        if (now_wall - next > std::chrono::milliseconds(50)) next = now_wall;  // don't race to catch up
      }
    });
  }
}

void Cia402Node::stop() {
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    impl_->running = false;
    impl_->stop_thread = true;
  }
  impl_->wake.notify_all();
  if (impl_->thread.joinable()) impl_->thread.join();
}

void Cia402Node::handle_frame(const can_frame& frame, api::Time) {
  const bool sync = (frame.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG | CAN_SFF_MASK)) == p::kSync;
  const api::Time now = impl_->opt.clock();
  if (sync) step_to(now);  // TPDOs carry the model as of this SYNC
  std::vector<can_frame> out;
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    if (!impl_->running) return;
    impl_->handle(frame, now);
    out = impl_->take_outbox();
  }
  impl_->flush(std::move(out));
}

void Cia402Node::step_to(api::Time t) {
  std::optional<double> ext;
  if (impl_->opt.external_position_rad) ext = impl_->opt.external_position_rad();
  std::vector<can_frame> out;
  double v = 0.0;
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    if (!impl_->running) return;
    impl_->advance(t, ext);
    out = impl_->take_outbox();
    v = impl_->v_radps;
  }
  impl_->flush(std::move(out));
  if (impl_->opt.on_velocity) impl_->opt.on_velocity(v);
}

NodeStatus Cia402Node::status() const {
  std::lock_guard<std::mutex> lock(impl_->m);
  const Impl& s = *impl_;
  NodeStatus st;
  st.nmt = s.nmt;
  st.state = s.state;
  st.statusword = s.statusword();
  st.controlword = s.controlword;
  st.mode = s.mode();
  st.target_velocity = static_cast<std::int32_t>(s.od.value(p::kTargetVelocity, 0));
  st.demand_velocity_counts_s = s.demand_counts_s;
  st.velocity_actual = static_cast<std::int32_t>(std::round(s.velocity_actual_counts_s()));
  st.position_actual = s.position_actual();
  st.motor_velocity_radps = s.v_radps;
  st.current_a = s.current_a;
  st.error_code = s.error_code;
  st.model_time = s.model_t;
  st.counters = s.counters;
  return st;
}

const Cia402NodeOptions& Cia402Node::options() const { return impl_->opt; }

void Cia402Node::inject_over_current(bool persistent) {
  std::vector<can_frame> out;
  {
    std::lock_guard<std::mutex> lock(impl_->m);
    impl_->over_current_persistent = persistent;
    impl_->raise_over_current_locked();
    out = impl_->take_outbox();
  }
  impl_->flush(std::move(out));
}

void Cia402Node::clear_over_current() {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->over_current_persistent = false;
}

void Cia402Node::set_heartbeat_paused(bool paused) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->heartbeat_paused = paused;
}

void Cia402Node::set_tpdo_delay(std::chrono::milliseconds delay) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->tpdo_delay = std::max(delay, std::chrono::milliseconds(0));
}

void Cia402Node::set_ignore_controlword(bool ignore) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->ignore_controlword = ignore;
}

void Cia402Node::set_ignore_nmt(bool ignore) {
  std::lock_guard<std::mutex> lock(impl_->m);
  impl_->ignore_nmt = ignore;
}

// ------------------------------------------------------------------ NodeHost

NodeHost::NodeHost(CanBus& bus) : bus_(bus) {}

NodeHost::~NodeHost() { stop(); }

Cia402Node& NodeHost::add(Cia402NodeOptions options) {
  if (started_) throw std::logic_error("NodeHost::add after start");
  nodes_.push_back(std::make_unique<Cia402Node>(std::move(options), [this](const can_frame& f) { return bus_.send(f); }));
  return *nodes_.back();
}

std::error_code NodeHost::start() {
  if (started_) return {};
  bus_.set_handlers(
      [this](const can_frame& f, api::Time t) {
        for (auto& n : nodes_) n->handle_frame(f, t);
      },
      nullptr);
  if (auto ec = bus_.start()) return ec;
  started_ = true;
  for (auto& n : nodes_) n->start();
  return {};
}

void NodeHost::stop() {
  if (!started_) return;
  bus_.stop();
  for (auto& n : nodes_) n->stop();
  started_ = false;
}

std::vector<Cia402Node*> NodeHost::nodes() const {
  std::vector<Cia402Node*> out;
  for (const auto& n : nodes_) out.push_back(n.get());
  return out;
}

}  // namespace drive::sim
