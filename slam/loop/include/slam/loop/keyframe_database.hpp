#pragma once
/// @file
/// The keyframe database of place recognition (DBoW2's inverted index): for each word, the
/// keyframes that contain it, so a query scores only keyframes sharing words with it.
///
/// Threads: not synchronized; one owner (the loop-closure thread) adds and queries.

#include <cstddef>
#include <unordered_map>
#include <utility>
#include <vector>

#include "api/time.hpp"
#include "slam/loop/vocabulary.hpp"
#include "slam/map/map.hpp"

namespace slam::loop {

struct KeyFrameDatabaseOptions {
  /// Keyframes whose id is within this of the query's are never returned: they are neighbours in
  /// the trajectory, not revisits. (default: 20)
  map::Id min_id_gap = 20;
  /// Likewise keyframes within this time of the query (s). (default: 10)
  double min_time_gap_s = 10.0;
  /// Candidates returned at most, best first. (default: 10)
  std::size_t max_results = 10;
  /// Candidates scoring below this L1 score are dropped (0..1). (default: 0.01)
  double min_score = 0.01;
};

/// A keyframe similar to the query.
struct Candidate {
  map::Id id = map::kNoId;
  api::Time t;
  double score = 0.0;      ///< L1 score against the query (0..1)
  std::size_t common_words = 0;
};

class KeyFrameDatabase {
 public:
  /// Throws std::invalid_argument for negative gaps or a min_score outside [0, 1].
  explicit KeyFrameDatabase(const KeyFrameDatabaseOptions& options = {});

  /// Adds a keyframe. Throws std::invalid_argument when `id` is already in the database.
  void add(map::Id id, api::Time t, BowVector bow);
  /// Removes a keyframe (culled from the map); unknown ids are ignored.
  void erase(map::Id id);
  void clear();

  /// Keyframes scoring best against `bow`, best first, excluding those near `id` / `t` (see the
  /// options). `id` need not be in the database. An empty database or an empty BowVector gives
  /// no candidates.
  std::vector<Candidate> query(const BowVector& bow, map::Id id, api::Time t) const;
  /// As above, excluding no keyframe: relocalization, where any keyframe may be the place.
  std::vector<Candidate> query(const BowVector& bow) const;

  /// The BowVector stored for `id`, or nullptr.
  const BowVector* bow(map::Id id) const;
  std::size_t size() const { return entries_.size(); }
  bool empty() const { return entries_.empty(); }
  const KeyFrameDatabaseOptions& options() const { return options_; }

 private:
  struct Entry {
    api::Time t;
    BowVector bow;
  };
  KeyFrameDatabaseOptions options_;
  std::unordered_map<map::Id, Entry> entries_;
  std::unordered_map<WordId, std::vector<map::Id>> inverted_;  // word -> keyframes containing it
  // Both queries: `near` (if set) is the query's id and stamp, whose neighbours are excluded.
  std::vector<Candidate> rank(const BowVector& bow, const std::pair<map::Id, api::Time>* near) const;
};

}  // namespace slam::loop
