#include "slam/loop/keyframe_database.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace slam::loop {

KeyFrameDatabase::KeyFrameDatabase(const KeyFrameDatabaseOptions& options) : options_(options) {
  if (options_.min_id_gap < 0 || !(options_.min_time_gap_s >= 0.0)) {
    throw std::invalid_argument("keyframe database: min_id_gap and min_time_gap_s must be >= 0");
  }
  if (!(options_.min_score >= 0.0 && options_.min_score <= 1.0)) {
    throw std::invalid_argument("keyframe database: min_score must be in [0, 1]");
  }
}

void KeyFrameDatabase::add(map::Id id, api::Time t, BowVector bow) {
  if (entries_.count(id) != 0) {
    throw std::invalid_argument("keyframe database: keyframe " + std::to_string(id) + " is already in it");
  }
  for (const auto& [word, weight] : bow) inverted_[word].push_back(id);
  entries_.emplace(id, Entry{t, std::move(bow)});
}

void KeyFrameDatabase::erase(map::Id id) {
  auto it = entries_.find(id);
  if (it == entries_.end()) return;
  for (const auto& [word, weight] : it->second.bow) {
    auto list = inverted_.find(word);
    if (list == inverted_.end()) continue;
    auto& ids = list->second;
    ids.erase(std::remove(ids.begin(), ids.end(), id), ids.end());
    if (ids.empty()) inverted_.erase(list);
  }
  entries_.erase(it);
}

void KeyFrameDatabase::clear() {
  entries_.clear();
  inverted_.clear();
}

const BowVector* KeyFrameDatabase::bow(map::Id id) const {
  auto it = entries_.find(id);
  return it == entries_.end() ? nullptr : &it->second.bow;
}

std::vector<Candidate> KeyFrameDatabase::query(const BowVector& bow, map::Id id, api::Time t) const {
  const std::pair<map::Id, api::Time> near{id, t};
  return rank(bow, &near);
}

std::vector<Candidate> KeyFrameDatabase::query(const BowVector& bow) const { return rank(bow, nullptr); }

std::vector<Candidate> KeyFrameDatabase::rank(const BowVector& bow, const std::pair<map::Id, api::Time>* near) const {
  std::vector<Candidate> out;
  if (bow.empty() || entries_.empty()) return out;
  // The L1 score of normalized vectors is the sum, over their common words, of
  // (|q| + |v| - |q - v|) / 2: only keyframes in the inverted lists of the query's words count.
  struct Accumulator {
    double score = 0.0;
    std::size_t common = 0;
  };
  std::unordered_map<map::Id, Accumulator> acc;
  for (const auto& [word, q] : bow) {
    auto list = inverted_.find(word);
    if (list == inverted_.end()) continue;
    for (map::Id other : list->second) {
      const Entry& e = entries_.at(other);
      const auto w = std::lower_bound(e.bow.begin(), e.bow.end(), word,
                                      [](const auto& entry, WordId key) { return entry.first < key; });
      const double v = w->second;
      Accumulator& a = acc[other];
      a.score += (std::abs(q) + std::abs(v) - std::abs(q - v)) / 2.0;
      ++a.common;
    }
  }
  const double min_gap_ns = options_.min_time_gap_s * 1e9;
  for (const auto& [other, a] : acc) {
    const Entry& e = entries_.at(other);
    if (near) {
      const auto [id, t] = *near;
      const map::Id id_gap = other > id ? other - id : id - other;
      const double t_gap_ns = std::abs(static_cast<double>(e.t.ns() - t.ns()));
      if (id_gap <= options_.min_id_gap || t_gap_ns < min_gap_ns) continue;
    }
    if (a.score < options_.min_score) continue;
    out.push_back({other, e.t, a.score, a.common});
  }
  std::sort(out.begin(), out.end(), [](const Candidate& x, const Candidate& y) {
    return x.score != y.score ? x.score > y.score : x.id < y.id;
  });
  if (out.size() > options_.max_results) out.resize(options_.max_results);
  return out;
}

}  // namespace slam::loop
