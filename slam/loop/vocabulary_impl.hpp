#pragma once
// The vocabulary tree's storage, shared by the algorithms (vocabulary.cpp) and the file format
// (vocabulary_file.cpp). Internal to slam_loop.

#include <cstdint>
#include <limits>
#include <vector>

#include "slam/loop/vocabulary.hpp"

namespace slam::loop {

// Nodes in breadth-first order, the root first: the children of node i are the child_count[i]
// nodes from first_child[i] on, so the tree is fully described by child_count and the centers.
struct Vocabulary::Impl {
  static constexpr WordId kNoWord = std::numeric_limits<WordId>::max();

  int branching = 0;
  int levels = 0;
  std::vector<std::uint8_t> child_count;  // per node
  std::vector<Descriptor> descriptors;    // per node: the cluster center (unused for the root)
  std::vector<float> weights;             // per word: idf

  // Derived by finish_structure().
  std::vector<std::uint32_t> first_child;  // per node
  std::vector<std::uint8_t> depth;         // per node, root 0
  std::vector<WordId> word_of_node;        // per node: its word (leaves) or kNoWord
  std::vector<NodeId> node_of_word;        // per word

  // Fills the derived arrays from child_count; leaves become words in node order.
  void finish_structure();
  // The leaf a descriptor reaches; `recorded` (if given) receives the deepest node on the way
  // whose depth is <= record_depth.
  NodeId leaf(const Descriptor& d, int record_depth, NodeId* recorded) const;
};

}  // namespace slam::loop
