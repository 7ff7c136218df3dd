#include "internal/poll_thread.hpp"

#include <poll.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdint>
#include <cstring>

namespace drive::internal {

void Fd::reset() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

std::error_code last_errno() { return {errno, std::generic_category()}; }

std::error_code PollThread::start(int fd, std::function<void()> on_readable,
                                  std::function<void(std::error_code)> on_error) {
  if (thread_.joinable()) stop();
  Fd wake(::eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC));
  if (!wake.valid()) return last_errno();
  wake_ = std::move(wake);
  stopping_.store(false, std::memory_order_release);
  on_readable_ = std::move(on_readable);
  on_error_ = std::move(on_error);
  thread_ = std::thread([this, fd] { run(fd); });
  return {};
}

void PollThread::stop() {
  if (!thread_.joinable()) return;
  stopping_.store(true, std::memory_order_release);
  const std::uint64_t one = 1;
  // An eventfd write only fails when the counter would overflow: it is then readable anyway.
  [[maybe_unused]] const ssize_t n = ::write(wake_.get(), &one, sizeof one);
  if (on_this_thread()) return;  // the thread ends after the running handler; joined later
  thread_.join();
  wake_.reset();
}

void PollThread::run(int fd) {
  pollfd fds[2] = {{fd, POLLIN, 0}, {wake_.get(), POLLIN, 0}};
  while (true) {
    const int n = ::poll(fds, 2, -1);
    if (n < 0) {
      if (errno == EINTR) continue;
      if (on_error_) on_error_(last_errno());
      return;
    }
    if (fds[1].revents != 0 || stopping()) return;
    if (fds[0].revents & (POLLIN | POLLERR | POLLHUP)) on_readable_();
    if (fds[0].revents & POLLNVAL) {
      if (on_error_) on_error_(std::make_error_code(std::errc::bad_file_descriptor));
      return;
    }
  }
}

std::error_code enable_rx_timestamps(int fd) {
  const int on = 1;
  if (::setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, sizeof on) < 0) return last_errno();
  return {};
}

api::Time rx_time(const msghdr& msg, const Clock& clock) {
  const api::Time now = clock();
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c != nullptr; c = CMSG_NXTHDR(const_cast<msghdr*>(&msg), c)) {
    if (c->cmsg_level != SOL_SOCKET || c->cmsg_type != SCM_TIMESTAMPNS) continue;
    timespec stamp{};
    std::memcpy(&stamp, CMSG_DATA(c), sizeof stamp);
    timespec real{};
    ::clock_gettime(CLOCK_REALTIME, &real);
    const std::int64_t age_ns = (static_cast<std::int64_t>(real.tv_sec) - stamp.tv_sec) * 1'000'000'000 +
                                (real.tv_nsec - stamp.tv_nsec);
    if (age_ns <= 0) return now;
    return api::Time::from_ns(now.ns() - std::min<std::int64_t>(age_ns, 1'000'000'000));
  }
  return now;
}

}  // namespace drive::internal
