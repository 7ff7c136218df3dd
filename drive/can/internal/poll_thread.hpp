#pragma once
// Internal to drive_can: the receive thread shared by the socket transports (SocketCAN, UDP).
// One thread polls one non-blocking descriptor and an eventfd; stop() writes the eventfd and
// joins, so a transport's stop() returns promptly however quiet the socket is.

#include <sys/socket.h>

#include <atomic>
#include <ctime>
#include <functional>
#include <string>
#include <system_error>
#include <thread>

#include "api/time.hpp"
#include "drive/can/can_bus.hpp"

namespace drive::internal {

/// A file descriptor closed on destruction.
class Fd {
 public:
  Fd() = default;
  explicit Fd(int fd) : fd_(fd) {}
  ~Fd() { reset(); }
  Fd(Fd&& other) noexcept : fd_(other.release()) {}
  Fd& operator=(Fd&& other) noexcept {
    if (this != &other) {
      reset();
      fd_ = other.release();
    }
    return *this;
  }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;

  int get() const { return fd_; }
  bool valid() const { return fd_ >= 0; }
  int release() {
    const int fd = fd_;
    fd_ = -1;
    return fd;
  }
  void reset();

 private:
  int fd_ = -1;
};

class PollThread {
 public:
  /// `on_readable` runs on the thread each time `fd` is readable; it should read until EAGAIN.
  /// `on_error` runs once when poll() itself fails (the thread then ends).
  PollThread() = default;
  ~PollThread() { stop(); }
  PollThread(const PollThread&) = delete;
  PollThread& operator=(const PollThread&) = delete;

  std::error_code start(int fd, std::function<void()> on_readable,
                        std::function<void(std::error_code)> on_error);
  /// Wakes the thread and joins it. From the thread itself (a handler calling stop()), it only
  /// asks the thread to end after the current handler; the join then happens in the destructor
  /// or the next stop() from another thread.
  void stop();
  bool running() const { return thread_.joinable(); }
  /// True once stop() was asked: a read loop checks it between frames, so that after a handler
  /// called stop() no further handler runs.
  bool stopping() const { return stopping_.load(std::memory_order_acquire); }
  bool on_this_thread() const { return std::this_thread::get_id() == thread_.get_id(); }

 private:
  void run(int fd);

  Fd wake_;
  std::atomic<bool> stopping_{false};
  std::thread thread_;
  std::function<void()> on_readable_;
  std::function<void(std::error_code)> on_error_;
};

/// errno as an error_code.
std::error_code last_errno();

/// Enables kernel receive timestamps (SO_TIMESTAMPNS, CLOCK_REALTIME) on a socket.
std::error_code enable_rx_timestamps(int fd);
/// The receive time of a datagram on the Clock's base: the kernel's CLOCK_REALTIME stamp taken
/// from the SCM_TIMESTAMPNS control message, moved to the clock by its age
/// (t = clock() - (realtime_now - stamp)). Without a stamp, or with a stamp from the future
/// (the wall clock stepped), it is clock() itself; ages beyond 1 s are clamped to 1 s.
api::Time rx_time(const msghdr& msg, const Clock& clock);

}  // namespace drive::internal
