#pragma once
/// @file
/// A bag-of-words vocabulary over 256-bit ORB descriptors, DBoW2 style (Galvez-Lopez and Tardos
/// 2012): a tree of branching k and depth L built by hierarchical k-medians (for binary
/// descriptors a center is the per-bit majority of its cluster; k-means++ seeding), words at the
/// leaves weighted by inverse document frequency, and images as L1-normalized TF-IDF vectors
/// compared with the L1 score (1 = same words in the same proportions, 0 = no word in common).
///
/// Files: a compact, versioned, checksummed binary format (docs/loop.md, "Vocabulary file");
/// load() rejects a file of another version, a truncated or corrupt one with std::runtime_error.

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "slam/map/map.hpp"

namespace slam::loop {

using Descriptor = map::Descriptor;
using WordId = std::uint32_t;
using NodeId = std::uint32_t;

/// An image as words and weights, sorted by word, weights summing to 1 (L1-normalized TF-IDF).
using BowVector = std::vector<std::pair<WordId, float>>;

/// The features of an image grouped by the tree node they pass through at a chosen level
/// (DBoW2's FeatureVector): only features sharing a node are compared when matching two images.
using FeatureVector = std::map<NodeId, std::vector<std::uint32_t>>;

/// L1 score of two BowVectors: 1 - |a - b|_1 / 2, in [0, 1].
double l1_score(const BowVector& a, const BowVector& b);

struct VocabularyTrainingOptions {
  int branching = 10;       ///< k, children per node (2..64) (default: 10)
  int levels = 5;           ///< L, depth of the tree below the root (1..8) (default: 5)
  int max_iterations = 10;  ///< k-medians iterations per node (default: 10)
  std::uint32_t seed = 1;   ///< seed of the k-means++ seeding (default: 1)
};

class Vocabulary {
 public:
  /// An empty vocabulary (no words); transform() gives empty vectors.
  Vocabulary();
  ~Vocabulary();
  Vocabulary(Vocabulary&&) noexcept;
  Vocabulary& operator=(Vocabulary&&) noexcept;
  Vocabulary(const Vocabulary&) = delete;
  Vocabulary& operator=(const Vocabulary&) = delete;

  /// Trains from the descriptors of each training image (one vector per image; the idf counts
  /// images). Throws std::invalid_argument for options out of range or no descriptors at all.
  static Vocabulary train(const std::vector<std::vector<Descriptor>>& images,
                          const VocabularyTrainingOptions& options = {});

  /// Reads a vocabulary file. Throws std::runtime_error naming the file and what is wrong: cannot
  /// be opened, not a vocabulary file, another format version, truncated, corrupt (checksum,
  /// inconsistent tree).
  static Vocabulary load(const std::filesystem::path& path);
  /// Writes the file (through a temporary file and a rename). Throws std::runtime_error when it
  /// cannot be written.
  void save(const std::filesystem::path& path) const;

  /// The word of one descriptor (a walk from the root to a leaf, nearest child by Hamming
  /// distance at each level). Precondition: !empty().
  WordId word(const Descriptor& descriptor) const;
  /// The BowVector of an image's descriptors; with `features` and `levels_up`, also its
  /// FeatureVector at `levels_up` levels above the leaves (DBoW2's direct index; 0 = the words).
  BowVector transform(const std::vector<Descriptor>& descriptors) const;
  void transform(const std::vector<Descriptor>& descriptors, BowVector* bow, FeatureVector* features,
                 int levels_up) const;

  bool empty() const;
  int branching() const;
  int levels() const;
  std::size_t size() const;        ///< number of words
  std::size_t node_count() const;  ///< nodes, root included
  /// Inverse document frequency weight of a word, log(images / images containing it).
  float weight(WordId word) const;
  /// FNV-1a over the tree and the weights: two vocabularies with the same fingerprint give the
  /// same words (a map file records it, so that its word ids are not read with another tree).
  std::uint64_t fingerprint() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  explicit Vocabulary(std::unique_ptr<Impl> impl);
};

/// The vocabulary shipped with the project (data/vocab/orb_vocab.bin in the source tree, see
/// docs/loop.md for how it was trained).
std::filesystem::path default_vocabulary_path();

}  // namespace slam::loop
