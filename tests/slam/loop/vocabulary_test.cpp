// The vocabulary: training on synthetic clustered descriptors, the L1 score, the file round
// trip, and the errors for files that are not a vocabulary of this version or are damaged.

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include <unistd.h>

#include "slam/loop/vocabulary.hpp"

namespace slam::loop {
namespace {

namespace fs = std::filesystem;

// `images` images, each with `per_image` descriptors drawn from `prototypes` random prototypes
// with a few random bits flipped.
std::vector<std::vector<Descriptor>> clustered_images(int images, int per_image, int prototypes, std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> byte(0, 255);
  std::vector<Descriptor> protos(static_cast<std::size_t>(prototypes));
  for (auto& p : protos) {
    for (auto& b : p) b = static_cast<std::uint8_t>(byte(rng));
  }
  std::uniform_int_distribution<int> which(0, prototypes - 1);
  std::uniform_int_distribution<int> bit(0, 255);
  std::vector<std::vector<Descriptor>> out(static_cast<std::size_t>(images));
  for (auto& image : out) {
    for (int i = 0; i < per_image; ++i) {
      Descriptor d = protos[static_cast<std::size_t>(which(rng))];
      for (int f = 0; f < 8; ++f) {
        const int b = bit(rng);
        d[static_cast<std::size_t>(b / 8)] ^= static_cast<std::uint8_t>(1u << (b % 8));
      }
      image.push_back(d);
    }
  }
  return out;
}

fs::path temp_file(const std::string& name) {
  return fs::temp_directory_path() / ("robotd_loop_vocabulary_test_" + std::to_string(::getpid()) + "_" + name);
}

std::vector<char> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}
void write_bytes(const fs::path& p, const std::vector<char>& bytes) {
  std::ofstream out(p, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The message of the runtime_error load() throws for `bytes`, or "" when it loads.
std::string load_error(const std::vector<char>& bytes, const std::string& name) {
  const fs::path p = temp_file(name);
  write_bytes(p, bytes);
  std::string what;
  try {
    Vocabulary::load(p);
  } catch (const std::runtime_error& e) {
    what = e.what();
  }
  fs::remove(p);
  return what;
}

class VocabularyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    images_ = clustered_images(30, 200, 60, 7);
    VocabularyTrainingOptions o;
    o.branching = 4;
    o.levels = 3;
    vocabulary_ = Vocabulary::train(images_, o);
    path_ = temp_file("v.bin");
    vocabulary_.save(path_);
    bytes_ = read_bytes(path_);
  }
  void TearDown() override { fs::remove(path_); }

  std::vector<std::vector<Descriptor>> images_;
  Vocabulary vocabulary_;
  fs::path path_;
  std::vector<char> bytes_;
};

TEST_F(VocabularyTest, TrainingBuildsAFullTreeOfWords) {
  EXPECT_EQ(vocabulary_.branching(), 4);
  EXPECT_EQ(vocabulary_.levels(), 3);
  // 6000 descriptors from 60 prototypes: at most 4^3 leaves, fewer where a node holds fewer
  // than 4 prototypes (seeds on one prototype converge to one center, the other is dropped).
  EXPECT_LE(vocabulary_.size(), 64u);
  EXPECT_GE(vocabulary_.size(), 48u);
  EXPECT_LE(vocabulary_.node_count(), 1u + 4u + 16u + 64u);
  // Descriptors of one prototype land on one word: an image has at most 60 distinct words.
  EXPECT_LE(vocabulary_.transform(images_[0]).size(), 60u);
  for (WordId w = 0; w < vocabulary_.size(); ++w) EXPECT_GE(vocabulary_.weight(w), 0.0f);
}

TEST_F(VocabularyTest, SameImageScoresOneOthersLess) {
  const BowVector a = vocabulary_.transform(images_[0]);
  const BowVector b = vocabulary_.transform(images_[1]);
  ASSERT_FALSE(a.empty());
  double sum = 0.0;
  for (const auto& [w, v] : a) sum += v;
  EXPECT_NEAR(sum, 1.0, 1e-5);
  EXPECT_NEAR(l1_score(a, a), 1.0, 1e-6);
  EXPECT_LT(l1_score(a, b), 0.99);
  EXPECT_NEAR(l1_score(a, b), l1_score(b, a), 1e-12);
  EXPECT_EQ(l1_score(a, {}), 0.0);
  EXPECT_EQ(l1_score(BowVector{{1, 1.0f}}, BowVector{{2, 1.0f}}), 0.0);
}

TEST_F(VocabularyTest, FeatureVectorGroupsEveryFeatureOnce) {
  BowVector bow;
  FeatureVector fv;
  vocabulary_.transform(images_[3], &bow, &fv, 1);
  std::size_t total = 0;
  for (const auto& [node, features] : fv) total += features.size();
  EXPECT_EQ(total, images_[3].size());
  EXPECT_LE(fv.size(), 16u);  // one level above the leaves: at most 4^2 nodes
}

TEST_F(VocabularyTest, SaveLoadRoundTripGivesTheSameWordsAndWeights) {
  const Vocabulary loaded = Vocabulary::load(path_);
  EXPECT_EQ(loaded.branching(), vocabulary_.branching());
  EXPECT_EQ(loaded.levels(), vocabulary_.levels());
  EXPECT_EQ(loaded.size(), vocabulary_.size());
  EXPECT_EQ(loaded.node_count(), vocabulary_.node_count());
  for (WordId w = 0; w < vocabulary_.size(); ++w) EXPECT_EQ(loaded.weight(w), vocabulary_.weight(w));
  for (const auto& image : images_) {
    for (const Descriptor& d : image) ASSERT_EQ(loaded.word(d), vocabulary_.word(d));
    EXPECT_EQ(loaded.transform(image), vocabulary_.transform(image));
  }
}

TEST_F(VocabularyTest, EmptyVocabularyRoundTripsAndGivesEmptyVectors) {
  const Vocabulary empty;
  EXPECT_TRUE(empty.empty());
  EXPECT_TRUE(empty.transform(images_[0]).empty());
  const fs::path p = temp_file("empty.bin");
  empty.save(p);
  const Vocabulary loaded = Vocabulary::load(p);
  fs::remove(p);
  EXPECT_TRUE(loaded.empty());
}

TEST_F(VocabularyTest, MissingFileIsAClearError) {
  try {
    Vocabulary::load(temp_file("does_not_exist.bin"));
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot be opened"), std::string::npos) << e.what();
  }
}

TEST_F(VocabularyTest, OtherFileIsNotAVocabulary) {
  EXPECT_NE(load_error({'h', 'e', 'l', 'l', 'o'}, "text").find("not a vocabulary file"), std::string::npos);
  EXPECT_NE(load_error({}, "zero").find("not a vocabulary file"), std::string::npos);
}

TEST_F(VocabularyTest, OtherVersionIsRejectedByName) {
  std::vector<char> b = bytes_;
  b[8] = 2;  // version 2, little-endian u32 after the 8-byte magic
  const std::string what = load_error(b, "v2");
  EXPECT_NE(what.find("format version 2"), std::string::npos) << what;
}

TEST_F(VocabularyTest, TruncatedFilesAreRejected) {
  for (std::size_t keep : {std::size_t{10}, std::size_t{31}, std::size_t{40}, bytes_.size() / 2, bytes_.size() - 1}) {
    std::vector<char> b(bytes_.begin(), bytes_.begin() + static_cast<std::ptrdiff_t>(keep));
    const std::string what = load_error(b, "trunc");
    EXPECT_NE(what.find("truncated"), std::string::npos) << keep << " bytes: " << what;
  }
}

TEST_F(VocabularyTest, CorruptBytesAreRejected) {
  // A flipped bit anywhere in the body fails the checksum (or a header check before it).
  for (std::size_t at : {std::size_t{33}, std::size_t{200}, bytes_.size() / 2, bytes_.size() - 12}) {
    std::vector<char> b = bytes_;
    b[at] = static_cast<char>(b[at] ^ 0x10);
    EXPECT_NE(load_error(b, "flip"), "") << "byte " << at;
  }
  std::vector<char> b = bytes_;
  b[bytes_.size() / 2] = static_cast<char>(b[bytes_.size() / 2] ^ 1);
  EXPECT_NE(load_error(b, "flip").find("checksum"), std::string::npos);
  b = bytes_;
  b.push_back(0);
  EXPECT_NE(load_error(b, "trailing").find("after the end"), std::string::npos);
  b = bytes_;
  b[12] = 1;  // branching 1
  EXPECT_NE(load_error(b, "k1").find("corrupt header"), std::string::npos);
}

TEST(VocabularyTraining, RejectsBadOptionsAndNoData) {
  VocabularyTrainingOptions o;
  o.branching = 1;
  EXPECT_THROW(Vocabulary::train(clustered_images(2, 10, 3, 1), o), std::invalid_argument);
  o = {};
  o.levels = 0;
  EXPECT_THROW(Vocabulary::train(clustered_images(2, 10, 3, 1), o), std::invalid_argument);
  EXPECT_THROW(Vocabulary::train({}, {}), std::invalid_argument);
  EXPECT_THROW(Vocabulary::train({{}, {}}, {}), std::invalid_argument);
}

TEST(VocabularyTraining, IdenticalDescriptorsMakeOneWord) {
  const std::vector<std::vector<Descriptor>> images(3, std::vector<Descriptor>(50, Descriptor{}));
  const Vocabulary v = Vocabulary::train(images, {});
  EXPECT_EQ(v.size(), 1u);
  // In every image: idf log(3/3) = 0, so the word carries no weight.
  EXPECT_TRUE(v.transform(images[0]).empty());
}

TEST(ShippedVocabulary, LoadsFromTheDefaultPath) {
  const Vocabulary v = Vocabulary::load(default_vocabulary_path());
  EXPECT_EQ(v.branching(), 10);
  EXPECT_EQ(v.levels(), 5);
  EXPECT_GT(v.size(), 10000u);
}

}  // namespace
}  // namespace slam::loop
