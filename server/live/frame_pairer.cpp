#include "server/live/frame_pairer.hpp"

#include <cstdlib>
#include <stdexcept>

namespace server::live {

FramePairer::FramePairer(FramePairerOptions options, std::function<void(bool)> on_drop)
    : options_(options),
      tolerance_ns_(static_cast<std::int64_t>(options.tolerance_s * 1e9)),
      on_drop_(std::move(on_drop)) {
  if (!(options.tolerance_s > 0.0)) throw std::invalid_argument("FramePairer: tolerance_s must be > 0");
  if (options.max_pending == 0) throw std::invalid_argument("FramePairer: max_pending must be > 0");
}

std::optional<api::ImageFrame> FramePairer::add_color(api::Time t, api::Image color) {
  if (!options_.with_depth) return api::ImageFrame{t, std::move(color), {}};
  color_.push_back({t, std::move(color)});
  return match(true);
}

std::optional<api::ImageFrame> FramePairer::add_depth(api::Time t, api::Image depth) {
  if (!options_.with_depth) {
    if (on_drop_) on_drop_(false);
    return std::nullopt;
  }
  depth_.push_back({t, std::move(depth)});
  return match(false);
}

// The newest item of one stream (just added) against the other stream's queue. Both streams come
// in stamp order, so an item of the other queue older than (new - tolerance) can never be paired
// any more: it is dropped. The partner is the nearest one within the tolerance.
std::optional<api::ImageFrame> FramePairer::match(bool color_in) {
  std::deque<Item>& mine = color_in ? color_ : depth_;
  std::deque<Item>& other = color_in ? depth_ : color_;
  const Item& item = mine.back();
  while (!other.empty() && other.front().t.ns() < item.t.ns() - tolerance_ns_) {
    other.pop_front();
    if (on_drop_) on_drop_(!color_in);
  }
  // Nearest within the tolerance (the queue is sorted: scan the few that are close).
  std::size_t best = other.size();
  std::int64_t best_dt = tolerance_ns_ + 1;
  for (std::size_t i = 0; i < other.size(); ++i) {
    const std::int64_t dt = std::llabs(other[i].t.ns() - item.t.ns());
    if (dt <= tolerance_ns_ && dt < best_dt) {
      best = i;
      best_dt = dt;
    }
  }
  if (best == other.size()) {
    if (mine.size() > options_.max_pending) {
      mine.pop_front();
      if (on_drop_) on_drop_(color_in);
    }
    return std::nullopt;
  }
  // Items of the other stream before the partner lose their chance (ours is newer than them).
  for (std::size_t i = 0; i < best; ++i) {
    other.pop_front();
    if (on_drop_) on_drop_(!color_in);
  }
  Item partner = std::move(other.front());
  other.pop_front();
  Item self = std::move(mine.back());
  mine.pop_back();
  // Older items of our own stream (waiting for a partner older than this one) cannot pair now.
  while (!mine.empty()) {
    mine.pop_front();
    if (on_drop_) on_drop_(color_in);
  }
  api::ImageFrame f;
  if (color_in) {
    f.t = self.t;
    f.color = std::move(self.image);
    f.depth = std::move(partner.image);
  } else {
    f.t = partner.t;
    f.color = std::move(partner.image);
    f.depth = std::move(self.image);
  }
  return f;
}

}  // namespace server::live
