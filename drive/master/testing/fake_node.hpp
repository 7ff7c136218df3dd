#pragma once
/// @file
/// A small scripted CANopen CiA 402 node on a VirtualBus, for the master's tests and bench: an
/// object dictionary, an SDO server (expedited and segmented, both ways), NMT, heartbeat on each
/// SYNC, the CiA 402 state machine driven by RPDO1, TPDO1/TPDO2 on each SYNC with an ideal motor
/// (velocity actual = target), and fault/abort/silence injection. Deterministic: it acts only on
/// frames it receives. Not the full simulated drive (drive/sim_node), which models a motor.

#include <algorithm>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <utility>
#include <vector>

#include "drive/can/virtual_bus.hpp"
#include "drive/protocol.hpp"

namespace drive::testing {

class FakeNode {
 public:
  struct SdoWrite {
    std::uint16_t index = 0;
    std::uint8_t sub = 0;
    std::vector<std::uint8_t> data;
    std::uint32_t value() const {
      std::uint32_t v = 0;
      for (std::size_t i = 0; i < data.size() && i < 4; ++i) v |= static_cast<std::uint32_t>(data[i]) << (8 * i);
      return v;
    }
  };

  FakeNode(VirtualBus& bus, std::uint8_t id, double sync_dt_s = 0.01)
      : id_(id), dt_(sync_dt_s), endpoint_(bus.open("fake" + std::to_string(id))) {
    endpoint_->set_handlers([this](const can_frame& f, api::Time) { on_frame(f); }, nullptr);
    endpoint_->start();
    set_u(protocol::kStatusword, 0, 2, 0);
    set_u(protocol::kErrorCode, 0, 2, 0);
    set_u(protocol::kModesOfOperation, 0, 1, 0);
  }
  ~FakeNode() { endpoint_->stop(); }
  FakeNode(const FakeNode&) = delete;
  FakeNode& operator=(const FakeNode&) = delete;

  /// Power on: boot-up message, pre-operational, switch on disabled.
  void power_on() {
    std::lock_guard<std::mutex> lock(m_);
    nmt_ = protocol::NmtState::kPreOperational;
    drive_ = protocol::DriveState::kSwitchOnDisabled;
    send({static_cast<std::uint32_t>(protocol::kHeartbeatBase + id_)}, {0x00});
  }

  // ---- object dictionary ----
  void set(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t> data) {
    std::lock_guard<std::mutex> lock(m_);
    od_[{index, sub}] = std::move(data);
  }
  void set_u(std::uint16_t index, std::uint8_t sub, int bytes, std::uint32_t v) {
    std::vector<std::uint8_t> d(static_cast<std::size_t>(bytes));
    for (int i = 0; i < bytes; ++i) d[static_cast<std::size_t>(i)] = static_cast<std::uint8_t>(v >> (8 * i));
    set(index, sub, std::move(d));
  }
  std::vector<std::uint8_t> get(std::uint16_t index, std::uint8_t sub) {
    std::lock_guard<std::mutex> lock(m_);
    auto it = od_.find({index, sub});
    return it == od_.end() ? std::vector<std::uint8_t>{} : it->second;
  }
  std::vector<SdoWrite> writes() {
    std::lock_guard<std::mutex> lock(m_);
    return writes_;
  }
  void clear_writes() {
    std::lock_guard<std::mutex> lock(m_);
    writes_.clear();
  }

  // ---- injection ----
  void abort_on(std::uint16_t index, std::uint8_t sub, std::uint32_t code) {
    std::lock_guard<std::mutex> lock(m_);
    aborts_[{index, sub}] = code;
  }
  void set_sdo_silent(bool silent) { locked([&] { sdo_silent_ = silent; }); }
  void set_bad_upload_toggle(bool bad) { locked([&] { bad_toggle_ = bad; }); }
  void set_heartbeat(bool on) { locked([&] { heartbeat_ = on; }); }
  void set_short_tpdo(bool on) { locked([&] { short_tpdo_ = on; }); }
  void set_position(std::int32_t counts) { locked([&] { position_ = static_cast<double>(counts); }); }
  /// Velocity actual reported = target (ideal motor) unless overridden here (counts/s).
  void set_velocity_override(bool on, std::int32_t v = 0) { locked([&] { vel_override_ = on; vel_value_ = v; }); }
  /// The next `n` fault resets fail (the drive stays in fault).
  void set_fault_reset_failures(int n) { locked([&] { reset_failures_ = n; }); }
  void inject_fault(std::uint16_t code) {
    std::lock_guard<std::mutex> lock(m_);
    drive_ = protocol::DriveState::kFault;
    error_code_ = code;
    send({static_cast<std::uint32_t>(protocol::kEmcyBase + id_)},
         {static_cast<std::uint8_t>(code), static_cast<std::uint8_t>(code >> 8), 0x01, 0, 0, 0, 0, 0});
  }

  // ---- observation ----
  protocol::NmtState nmt() { return locked_get([&] { return nmt_; }); }
  protocol::DriveState drive_state() { return locked_get([&] { return drive_; }); }
  std::int32_t target_velocity() { return locked_get([&] { return target_; }); }
  std::vector<std::uint16_t> controlwords() { return locked_get([&] { return controlwords_; }); }
  std::vector<std::int32_t> targets() { return locked_get([&] { return targets_; }); }
  int fault_reset_edges() { return locked_get([&] { return reset_edges_; }); }
  int nmt_commands(protocol::NmtCommand c) {
    return locked_get([&] { return nmt_count_[static_cast<std::uint8_t>(c)]; });
  }
  int aborts_received() { return locked_get([&] { return aborts_received_; }); }
  std::int8_t mode() { return locked_get([&] { return mode_; }); }

 private:
  template <typename F>
  void locked(F f) {
    std::lock_guard<std::mutex> lock(m_);
    f();
  }
  template <typename F>
  auto locked_get(F f) -> decltype(f()) {
    std::lock_guard<std::mutex> lock(m_);
    return f();
  }
  void send(std::initializer_list<std::uint32_t> id, std::initializer_list<std::uint8_t> data) {
    endpoint_->send(make_frame(*id.begin(), data));
  }
  void send_raw(std::uint32_t id, const std::uint8_t* data, std::uint8_t n) {
    can_frame f{};
    f.can_id = id;
    f.can_dlc = n;
    std::copy_n(data, n, f.data);
    endpoint_->send(f);
  }
  void sdo_answer(std::uint8_t cs, std::uint16_t index, std::uint8_t sub, std::uint32_t data) {
    const std::uint8_t b[8] = {cs, static_cast<std::uint8_t>(index), static_cast<std::uint8_t>(index >> 8), sub,
                               static_cast<std::uint8_t>(data), static_cast<std::uint8_t>(data >> 8),
                               static_cast<std::uint8_t>(data >> 16), static_cast<std::uint8_t>(data >> 24)};
    send_raw(protocol::kSdoTxBase + id_, b, 8);
  }
  std::uint16_t statusword() const {
    std::uint16_t sw = protocol::encode_statusword(drive_);
    if (drive_ == protocol::DriveState::kOperationEnabled || drive_ == protocol::DriveState::kSwitchedOn) sw |= protocol::kStatusVoltageEnabled;
    return sw;
  }
  void sync_od() {
    const std::uint16_t sw = statusword();
    od_[{protocol::kStatusword, 0}] = {static_cast<std::uint8_t>(sw), static_cast<std::uint8_t>(sw >> 8)};
    od_[{protocol::kErrorCode, 0}] = {static_cast<std::uint8_t>(error_code_), static_cast<std::uint8_t>(error_code_ >> 8)};
  }
  std::uint32_t od_u32(std::uint16_t index, std::uint8_t sub, std::uint32_t fallback) {
    auto it = od_.find({index, sub});
    if (it == od_.end()) return fallback;
    std::uint32_t v = 0;
    for (std::size_t i = 0; i < it->second.size() && i < 4; ++i) v |= static_cast<std::uint32_t>(it->second[i]) << (8 * i);
    return v;
  }

  void on_frame(const can_frame& f) {
    std::lock_guard<std::mutex> lock(m_);
    const std::uint32_t id = f.can_id & CAN_SFF_MASK;
    if (id == protocol::kNmt && f.can_dlc >= 2) return on_nmt(f);
    if (id == protocol::kSync) return on_sync();
    if (id == protocol::kSdoRxBase + id_ && f.can_dlc == 8) return on_sdo(f);
    if (nmt_ != protocol::NmtState::kOperational) return;
    if (id == protocol::kRpdo1Base + id_ && f.can_dlc >= 3) {
      on_controlword(static_cast<std::uint16_t>(f.data[0] | (f.data[1] << 8)));
      mode_ = static_cast<std::int8_t>(f.data[2]);
    }
    if (id == protocol::kRpdo2Base + id_ && f.can_dlc >= 4) {
      target_ = static_cast<std::int32_t>(f.data[0] | (f.data[1] << 8) | (f.data[2] << 16) | (static_cast<std::uint32_t>(f.data[3]) << 24));
      targets_.push_back(target_);
    }
  }

  void on_nmt(const can_frame& f) {
    if (f.data[1] != 0 && f.data[1] != id_) return;
    ++nmt_count_[f.data[0]];
    switch (static_cast<protocol::NmtCommand>(f.data[0])) {
      case protocol::NmtCommand::kStart: nmt_ = protocol::NmtState::kOperational; break;
      case protocol::NmtCommand::kStop: nmt_ = protocol::NmtState::kStopped; break;
      case protocol::NmtCommand::kPreOperational: nmt_ = protocol::NmtState::kPreOperational; break;
      case protocol::NmtCommand::kResetNode:
      case protocol::NmtCommand::kResetCommunication:
        nmt_ = protocol::NmtState::kPreOperational;
        if (drive_ == protocol::DriveState::kNotReadyToSwitchOn) drive_ = protocol::DriveState::kSwitchOnDisabled;
        send({static_cast<std::uint32_t>(protocol::kHeartbeatBase + id_)}, {0x00});
        break;
    }
  }

  void on_controlword(std::uint16_t cw) {
    using S = protocol::DriveState;
    controlwords_.push_back(cw);
    const bool edge = (cw & 0x80) && !(last_cw_ & 0x80);
    last_cw_ = cw;
    if (drive_ == S::kFault) {
      if (edge) {
        ++reset_edges_;
        if (reset_failures_ > 0) --reset_failures_;
        else {
          drive_ = S::kSwitchOnDisabled;
          error_code_ = 0;
        }
      }
      return;
    }
    const bool disable_voltage = !(cw & 0x02);
    const bool quick_stop = (cw & 0x06) == 0x02;
    if (disable_voltage) {
      drive_ = S::kSwitchOnDisabled;
    } else if (quick_stop) {
      drive_ = drive_ == S::kOperationEnabled || drive_ == S::kQuickStopActive ? S::kQuickStopActive : S::kSwitchOnDisabled;
    } else if ((cw & 0x87) == 0x06) {  // shutdown
      if (drive_ != S::kQuickStopActive) drive_ = S::kReadyToSwitchOn;
    } else if ((cw & 0x8F) == 0x07) {  // switch on / disable operation
      if (drive_ == S::kReadyToSwitchOn || drive_ == S::kOperationEnabled) drive_ = S::kSwitchedOn;
    } else if ((cw & 0x8F) == 0x0F) {  // enable operation
      if (drive_ == S::kSwitchedOn) drive_ = S::kOperationEnabled;
    }
    halt_ = cw & 0x100;
  }

  void on_sync() {
    if (heartbeat_) send({static_cast<std::uint32_t>(protocol::kHeartbeatBase + id_)}, {static_cast<std::uint8_t>(nmt_)});
    if (nmt_ != protocol::NmtState::kOperational) return;
    const bool moving = drive_ == protocol::DriveState::kOperationEnabled && !halt_;
    velocity_ = vel_override_ ? vel_value_ : (moving ? target_ : 0);
    position_ += velocity_ * dt_;
    const auto pos = static_cast<std::int32_t>(static_cast<std::uint32_t>(static_cast<std::int64_t>(position_)));
    const std::uint32_t t1 = od_u32(protocol::kTpdoCommunicationBase, 1, protocol::kPdoInvalid);
    const std::uint32_t t2 = od_u32(protocol::kTpdoCommunicationBase + 1, 1, protocol::kPdoInvalid);
    const std::uint16_t sw = statusword();
    if (!(t1 & protocol::kPdoInvalid)) {
      const std::uint8_t b[3] = {static_cast<std::uint8_t>(sw), static_cast<std::uint8_t>(sw >> 8), static_cast<std::uint8_t>(mode_)};
      send_raw(t1 & CAN_SFF_MASK, b, short_tpdo_ ? 1 : 3);
    }
    if (!(t2 & protocol::kPdoInvalid)) {
      std::uint8_t b[8];
      const auto up = static_cast<std::uint32_t>(pos), uv = static_cast<std::uint32_t>(velocity_);
      for (int i = 0; i < 4; ++i) {
        b[i] = static_cast<std::uint8_t>(up >> (8 * i));
        b[4 + i] = static_cast<std::uint8_t>(uv >> (8 * i));
      }
      send_raw(t2 & CAN_SFF_MASK, b, short_tpdo_ ? 5 : 8);
    }
  }

  void on_sdo(const can_frame& f) {
    const std::uint8_t cs = f.data[0];
    const auto index = static_cast<std::uint16_t>(f.data[1] | (f.data[2] << 8));
    const std::uint8_t sub = f.data[3];
    if (cs == protocol::kSdoAbort) {
      ++aborts_received_;
      seg_ = Seg::kNone;
      return;
    }
    if (sdo_silent_) return;
    const std::uint8_t ccs = cs & 0xE0;
    if (ccs == protocol::kSdoCcsDownloadInitiate || ccs == protocol::kSdoCcsUploadInitiate) {
      auto a = aborts_.find({index, sub});
      if (a != aborts_.end()) return sdo_answer(protocol::kSdoAbort, index, sub, a->second);
    }
    if (ccs == protocol::kSdoCcsDownloadInitiate) {
      if (cs & 0x02) {  // expedited
        const std::size_t n = (cs & 0x01) ? 4 - ((cs >> 2) & 3) : 4;
        store(index, sub, std::vector<std::uint8_t>(f.data + 4, f.data + 4 + n));
      } else {
        seg_ = Seg::kDownload;
        seg_index_ = index;
        seg_sub_ = sub;
        seg_data_.clear();
        toggle_ = 0;
      }
      return sdo_answer(protocol::kSdoScsDownloadInitiate, index, sub, 0);
    }
    if (ccs == protocol::kSdoCcsDownloadSegment && seg_ == Seg::kDownload) {
      const std::uint8_t t = (cs >> 4) & 1;
      if (t != toggle_) {
        seg_ = Seg::kNone;
        return sdo_answer(protocol::kSdoAbort, seg_index_, seg_sub_, static_cast<std::uint32_t>(protocol::SdoAbort::kToggleBit));
      }
      const std::size_t n = 7 - ((cs >> 1) & 7);
      seg_data_.insert(seg_data_.end(), f.data + 1, f.data + 1 + n);
      const std::uint8_t ans[8] = {static_cast<std::uint8_t>(protocol::kSdoScsDownloadSegment | (t << 4)), 0, 0, 0, 0, 0, 0, 0};
      toggle_ ^= 1;
      if (cs & 1) {
        seg_ = Seg::kNone;
        store(seg_index_, seg_sub_, seg_data_);
      }
      return send_raw(protocol::kSdoTxBase + id_, ans, 8);
    }
    if (ccs == protocol::kSdoCcsUploadInitiate) {
      sync_od();
      auto it = od_.find({index, sub});
      if (it == od_.end()) return sdo_answer(protocol::kSdoAbort, index, sub, static_cast<std::uint32_t>(protocol::SdoAbort::kNoObject));
      const auto& d = it->second;
      if (d.size() <= 4) {
        std::uint32_t v = 0;
        for (std::size_t i = 0; i < d.size(); ++i) v |= static_cast<std::uint32_t>(d[i]) << (8 * i);
        return sdo_answer(static_cast<std::uint8_t>(protocol::kSdoScsUploadInitiate | ((4 - d.size()) << 2) | 0x03), index, sub, v);
      }
      seg_ = Seg::kUpload;
      seg_index_ = index;
      seg_sub_ = sub;
      seg_data_ = d;
      seg_pos_ = 0;
      toggle_ = 0;
      return sdo_answer(protocol::kSdoScsUploadInitiate | 0x01, index, sub, static_cast<std::uint32_t>(d.size()));
    }
    if (ccs == protocol::kSdoCcsUploadSegment && seg_ == Seg::kUpload) {
      const std::uint8_t t = (cs >> 4) & 1;
      const std::size_t n = std::min<std::size_t>(7, seg_data_.size() - seg_pos_);
      const bool last = seg_pos_ + n == seg_data_.size();
      std::uint8_t ans[8] = {};
      const std::uint8_t tt = bad_toggle_ ? static_cast<std::uint8_t>(t ^ 1) : t;
      ans[0] = static_cast<std::uint8_t>(protocol::kSdoScsUploadSegment | (tt << 4) | ((7 - n) << 1) | (last ? 1 : 0));
      std::copy_n(seg_data_.begin() + static_cast<std::ptrdiff_t>(seg_pos_), n, ans + 1);
      seg_pos_ += n;
      if (last) seg_ = Seg::kNone;
      return send_raw(protocol::kSdoTxBase + id_, ans, 8);
    }
    sdo_answer(protocol::kSdoAbort, index, sub, static_cast<std::uint32_t>(protocol::SdoAbort::kUnknownCommand));
  }

  void store(std::uint16_t index, std::uint8_t sub, std::vector<std::uint8_t> data) {
    writes_.push_back({index, sub, data});
    if (index == protocol::kModesOfOperation && !data.empty()) mode_ = static_cast<std::int8_t>(data[0]);
    od_[{index, sub}] = std::move(data);
  }

  enum class Seg { kNone, kDownload, kUpload };
  const std::uint8_t id_;
  const double dt_;
  std::unique_ptr<CanBus> endpoint_;
  std::mutex m_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::vector<std::uint8_t>> od_;
  std::map<std::pair<std::uint16_t, std::uint8_t>, std::uint32_t> aborts_;
  std::vector<SdoWrite> writes_;
  protocol::NmtState nmt_ = protocol::NmtState::kBootUp;
  protocol::DriveState drive_ = protocol::DriveState::kNotReadyToSwitchOn;
  std::int8_t mode_ = 0;
  std::uint16_t error_code_ = 0;
  std::uint16_t last_cw_ = 0;
  bool halt_ = false;
  std::int32_t target_ = 0;
  std::int32_t velocity_ = 0;
  double position_ = 0.0;
  bool vel_override_ = false;
  std::int32_t vel_value_ = 0;
  bool sdo_silent_ = false, bad_toggle_ = false, heartbeat_ = true, short_tpdo_ = false;
  int reset_failures_ = 0, reset_edges_ = 0, aborts_received_ = 0;
  std::map<std::uint8_t, int> nmt_count_;
  std::vector<std::uint16_t> controlwords_;
  std::vector<std::int32_t> targets_;
  Seg seg_ = Seg::kNone;
  std::uint16_t seg_index_ = 0;
  std::uint8_t seg_sub_ = 0;
  std::vector<std::uint8_t> seg_data_;
  std::size_t seg_pos_ = 0;
  std::uint8_t toggle_ = 0;
};

}  // namespace drive::testing
