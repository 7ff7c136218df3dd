// The vocabulary tree: hierarchical k-medians training, the walk from root to word, TF-IDF
// BowVectors and the L1 score. The file format is in vocabulary_file.cpp.

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <random>
#include <stdexcept>
#include <string>

#include "vocabulary_impl.hpp"

namespace slam::loop {

namespace {

// The per-bit majority of the given descriptors (DBoW2's binary k-medians center): a bit is set
// when more than half of them have it set.
Descriptor majority(const std::vector<Descriptor>& all, const std::vector<std::uint32_t>& members) {
  std::array<std::uint32_t, 256> ones{};
  for (std::uint32_t m : members) {
    const Descriptor& d = all[m];
    for (std::size_t byte = 0; byte < d.size(); ++byte) {
      const unsigned v = d[byte];
      for (unsigned bit = 0; bit < 8; ++bit) ones[byte * 8 + bit] += (v >> (7 - bit)) & 1u;
    }
  }
  Descriptor c{};
  const std::size_t n = members.size();
  for (std::size_t i = 0; i < 256; ++i) {
    if (2 * static_cast<std::size_t>(ones[i]) > n) c[i / 8] = static_cast<std::uint8_t>(c[i / 8] | (1u << (7 - i % 8)));
  }
  return c;
}

// k-means++ seeding on Hamming distance: the first center uniformly, then each next one with
// probability proportional to the squared distance to the nearest center chosen so far. Stops
// early when every descriptor coincides with a center.
std::vector<Descriptor> seed_centers(const std::vector<Descriptor>& all, const std::vector<std::uint32_t>& members,
                                     int k, std::mt19937& rng) {
  std::vector<Descriptor> centers;
  std::uniform_int_distribution<std::size_t> pick(0, members.size() - 1);
  centers.push_back(all[members[pick(rng)]]);
  std::vector<double> d2(members.size());
  for (std::size_t i = 0; i < members.size(); ++i) {
    const double d = map::hamming(all[members[i]], centers[0]);
    d2[i] = d * d;
  }
  while (static_cast<int>(centers.size()) < k) {
    const double total = std::accumulate(d2.begin(), d2.end(), 0.0);
    if (total <= 0.0) break;
    std::uniform_real_distribution<double> u(0.0, total);
    double r = u(rng);
    std::size_t chosen = members.size() - 1;
    for (std::size_t i = 0; i < members.size(); ++i) {
      r -= d2[i];
      if (r <= 0.0 && d2[i] > 0.0) {
        chosen = i;
        break;
      }
    }
    centers.push_back(all[members[chosen]]);
    for (std::size_t i = 0; i < members.size(); ++i) {
      const double d = map::hamming(all[members[i]], centers.back());
      d2[i] = std::min(d2[i], d * d);
    }
  }
  return centers;
}

std::size_t nearest(const Descriptor& d, const Descriptor* centers, std::size_t n) {
  std::size_t best = 0;
  int best_d = std::numeric_limits<int>::max();
  for (std::size_t c = 0; c < n; ++c) {
    const int dist = map::hamming(d, centers[c]);
    if (dist < best_d) {
      best_d = dist;
      best = c;
    }
  }
  return best;
}

// Splits `members` into at most k clusters (k-medians); empty clusters are dropped. With k or
// fewer members, each is its own cluster (DBoW2 does the same).
void cluster(const std::vector<Descriptor>& all, const std::vector<std::uint32_t>& members, int k, int max_iterations,
             std::mt19937& rng, std::vector<Descriptor>* centers, std::vector<std::vector<std::uint32_t>>* groups) {
  centers->clear();
  groups->clear();
  if (static_cast<int>(members.size()) <= k) {
    for (std::uint32_t m : members) {
      centers->push_back(all[m]);
      groups->push_back({m});
    }
    return;
  }
  *centers = seed_centers(all, members, k, rng);
  std::vector<std::size_t> assignment(members.size(), std::numeric_limits<std::size_t>::max());
  for (int it = 0; it < std::max(1, max_iterations); ++it) {
    bool changed = false;
    for (std::size_t i = 0; i < members.size(); ++i) {
      const std::size_t c = nearest(all[members[i]], centers->data(), centers->size());
      if (c != assignment[i]) {
        assignment[i] = c;
        changed = true;
      }
    }
    groups->assign(centers->size(), {});
    for (std::size_t i = 0; i < members.size(); ++i) (*groups)[assignment[i]].push_back(members[i]);
    if (!changed) break;
    for (std::size_t c = 0; c < centers->size(); ++c) {
      if (!(*groups)[c].empty()) (*centers)[c] = majority(all, (*groups)[c]);
    }
  }
  // Drop empty clusters.
  std::size_t out = 0;
  for (std::size_t c = 0; c < centers->size(); ++c) {
    if ((*groups)[c].empty()) continue;
    if (out != c) {  // a self-move would empty the group
      (*centers)[out] = (*centers)[c];
      (*groups)[out] = std::move((*groups)[c]);
    }
    ++out;
  }
  centers->resize(out);
  groups->resize(out);
}

}  // namespace

void Vocabulary::Impl::finish_structure() {
  const std::size_t n = child_count.size();
  first_child.assign(n, 0);
  depth.assign(n, 0);
  word_of_node.assign(n, kNoWord);
  node_of_word.clear();
  std::uint32_t next = 1;
  for (std::size_t i = 0; i < n; ++i) {
    first_child[i] = next;
    for (std::uint32_t c = 0; c < child_count[i]; ++c) depth[next + c] = static_cast<std::uint8_t>(depth[i] + 1);
    next += child_count[i];
    if (i != 0 && child_count[i] == 0) {
      word_of_node[i] = static_cast<WordId>(node_of_word.size());
      node_of_word.push_back(static_cast<NodeId>(i));
    }
  }
}

NodeId Vocabulary::Impl::leaf(const Descriptor& d, int record_depth, NodeId* recorded) const {
  NodeId node = 0;
  if (recorded) *recorded = 0;
  while (child_count[node] > 0) {
    const NodeId first = first_child[node];
    node = first + static_cast<NodeId>(nearest(d, &descriptors[first], child_count[node]));
    if (recorded && depth[node] <= record_depth) *recorded = node;
  }
  return node;
}

Vocabulary::Vocabulary() : impl_(std::make_unique<Impl>()) {
  impl_->child_count = {0};
  impl_->descriptors.resize(1);
  impl_->finish_structure();
}
Vocabulary::Vocabulary(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Vocabulary::~Vocabulary() = default;
Vocabulary::Vocabulary(Vocabulary&&) noexcept = default;
Vocabulary& Vocabulary::operator=(Vocabulary&&) noexcept = default;

Vocabulary Vocabulary::train(const std::vector<std::vector<Descriptor>>& images, const VocabularyTrainingOptions& options) {
  if (options.branching < 2 || options.branching > 64) {
    throw std::invalid_argument("vocabulary: branching must be in 2..64, got " + std::to_string(options.branching));
  }
  if (options.levels < 1 || options.levels > 8) {
    throw std::invalid_argument("vocabulary: levels must be in 1..8, got " + std::to_string(options.levels));
  }
  std::vector<Descriptor> all;
  for (const auto& image : images) all.insert(all.end(), image.begin(), image.end());
  if (all.empty()) throw std::invalid_argument("vocabulary: no descriptors to train from");
  if (all.size() > std::numeric_limits<std::uint32_t>::max()) {
    throw std::invalid_argument("vocabulary: too many descriptors");
  }

  auto impl = std::make_unique<Impl>();
  impl->branching = options.branching;
  impl->levels = options.levels;
  impl->child_count = {0};
  impl->descriptors.resize(1);  // the root has no center

  // Breadth first, so that the children of every node are contiguous and in the order the file
  // stores them. `pending[i]` holds the descriptors of node i.
  std::mt19937 rng(options.seed);
  std::vector<std::vector<std::uint32_t>> pending(1);
  pending[0].resize(all.size());
  std::iota(pending[0].begin(), pending[0].end(), 0u);
  std::vector<int> pending_depth{0};
  std::vector<Descriptor> centers;
  std::vector<std::vector<std::uint32_t>> groups;
  for (std::size_t q = 0; q < pending.size(); ++q) {
    const std::size_t node = q;
    std::vector<std::uint32_t> members = std::move(pending[q]);
    if (pending_depth[q] >= options.levels || members.size() <= 1) continue;
    cluster(all, members, options.branching, options.max_iterations, rng, &centers, &groups);
    if (centers.size() <= 1 && node != 0) continue;  // identical descriptors: a leaf
    impl->child_count[node] = static_cast<std::uint8_t>(centers.size());
    for (std::size_t c = 0; c < centers.size(); ++c) {
      impl->child_count.push_back(0);
      impl->descriptors.push_back(centers[c]);
      pending.push_back(std::move(groups[c]));
      pending_depth.push_back(pending_depth[q] + 1);
    }
  }
  impl->finish_structure();

  // Inverse document frequency over the training images.
  const std::size_t words = impl->node_of_word.size();
  std::vector<std::uint32_t> images_with(words, 0), last_image(words, std::numeric_limits<std::uint32_t>::max());
  for (std::size_t i = 0; i < images.size(); ++i) {
    for (const Descriptor& d : images[i]) {
      const WordId w = impl->word_of_node[impl->leaf(d, -1, nullptr)];
      if (last_image[w] != i) {
        last_image[w] = static_cast<std::uint32_t>(i);
        ++images_with[w];
      }
    }
  }
  const double n_images = static_cast<double>(images.size());
  impl->weights.resize(words);
  for (std::size_t w = 0; w < words; ++w) {
    impl->weights[w] = static_cast<float>(std::log(n_images / std::max<double>(1.0, images_with[w])));
  }
  return Vocabulary(std::move(impl));
}

WordId Vocabulary::word(const Descriptor& descriptor) const {
  return impl_->word_of_node[impl_->leaf(descriptor, -1, nullptr)];
}

BowVector Vocabulary::transform(const std::vector<Descriptor>& descriptors) const {
  BowVector bow;
  transform(descriptors, &bow, nullptr, 0);
  return bow;
}

void Vocabulary::transform(const std::vector<Descriptor>& descriptors, BowVector* bow, FeatureVector* features,
                           int levels_up) const {
  bow->clear();
  if (features) features->clear();
  if (empty()) return;
  const int record_depth = impl_->levels - std::max(0, levels_up);
  std::vector<std::pair<WordId, float>> hits;
  hits.reserve(descriptors.size());
  for (std::size_t i = 0; i < descriptors.size(); ++i) {
    NodeId recorded = 0;
    const NodeId leaf = impl_->leaf(descriptors[i], record_depth, features ? &recorded : nullptr);
    const WordId w = impl_->word_of_node[leaf];
    const float weight = impl_->weights[w];
    if (features) (*features)[recorded].push_back(static_cast<std::uint32_t>(i));
    if (weight > 0.0f) hits.emplace_back(w, weight);
  }
  std::sort(hits.begin(), hits.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  double total = 0.0;
  for (const auto& [w, weight] : hits) {
    if (!bow->empty() && bow->back().first == w) {
      bow->back().second += weight;
    } else {
      bow->emplace_back(w, weight);
    }
    total += weight;
  }
  if (total > 0.0) {
    for (auto& entry : *bow) entry.second = static_cast<float>(entry.second / total);
  }
}

bool Vocabulary::empty() const { return impl_->node_of_word.empty(); }
int Vocabulary::branching() const { return impl_->branching; }
int Vocabulary::levels() const { return impl_->levels; }
std::size_t Vocabulary::size() const { return impl_->node_of_word.size(); }
std::size_t Vocabulary::node_count() const { return impl_->child_count.size(); }
float Vocabulary::weight(WordId word) const { return word < impl_->weights.size() ? impl_->weights[word] : 0.0f; }

std::uint64_t Vocabulary::fingerprint() const {
  std::uint64_t h = 1469598103934665603ull;
  const auto mix = [&h](const void* data, std::size_t n) {
    const auto* p = static_cast<const std::uint8_t*>(data);
    for (std::size_t i = 0; i < n; ++i) h = (h ^ p[i]) * 1099511628211ull;
  };
  const std::int32_t shape[2] = {impl_->branching, impl_->levels};
  mix(shape, sizeof shape);
  mix(impl_->child_count.data(), impl_->child_count.size());
  mix(impl_->descriptors.data(), impl_->descriptors.size() * sizeof(Descriptor));
  mix(impl_->weights.data(), impl_->weights.size() * sizeof(float));
  return h;
}

double l1_score(const BowVector& a, const BowVector& b) {
  double s = 0.0;
  auto i = a.begin();
  auto j = b.begin();
  while (i != a.end() && j != b.end()) {
    if (i->first < j->first) {
      ++i;
    } else if (j->first < i->first) {
      ++j;
    } else {
      const double vi = i->second;
      const double wj = j->second;
      s += std::abs(vi) + std::abs(wj) - std::abs(vi - wj);
      ++i;
      ++j;
    }
  }
  return s / 2.0;
}

std::filesystem::path default_vocabulary_path() { return ROBOT_DEFAULT_VOCABULARY; }

}  // namespace slam::loop
