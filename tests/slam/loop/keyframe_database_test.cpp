// The keyframe database: empty queries, the exclusion of keyframes near the query, erase, and a
// place-recognition check on simulator images: a frame finds the keyframe it was taken next to
// among keyframes of its own run and of two other worlds, with the shipped vocabulary.

#include <gtest/gtest.h>

#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include "sim/recorder.hpp"
#include "slam/loop/keyframe_database.hpp"
#include "slam/loop/testing/dataset_keyframes.hpp"
#include "slam/loop/vocabulary.hpp"

namespace slam::loop {
namespace {

namespace fs = std::filesystem;

api::Time seconds(double s) { return api::Time::from_seconds(s); }

TEST(KeyFrameDatabase, EmptyDatabaseGivesNoCandidates) {
  const KeyFrameDatabase db;
  EXPECT_TRUE(db.empty());
  EXPECT_TRUE(db.query({{1, 0.5f}, {2, 0.5f}}, 0, seconds(1.0)).empty());
}

TEST(KeyFrameDatabase, EmptyQueryGivesNoCandidates) {
  KeyFrameDatabase db;
  db.add(1, seconds(1.0), {{1, 1.0f}});
  EXPECT_TRUE(db.query({}, 100, seconds(100.0)).empty());
}

TEST(KeyFrameDatabase, ScoresAreL1AndBestFirst) {
  KeyFrameDatabase db;
  db.add(1, seconds(1.0), {{1, 0.5f}, {2, 0.5f}});
  db.add(2, seconds(2.0), {{1, 0.25f}, {3, 0.75f}});
  db.add(3, seconds(3.0), {{4, 1.0f}});
  const BowVector q{{1, 0.5f}, {2, 0.5f}};
  const auto c = db.query(q, 100, seconds(100.0));
  ASSERT_EQ(c.size(), 2u);  // keyframe 3 shares no word
  EXPECT_EQ(c[0].id, 1);
  EXPECT_NEAR(c[0].score, 1.0, 1e-6);
  EXPECT_EQ(c[0].common_words, 2u);
  EXPECT_EQ(c[1].id, 2);
  EXPECT_NEAR(c[1].score, l1_score(q, *db.bow(2)), 1e-6);
}

TEST(KeyFrameDatabase, KeyframesNearTheQueryAreExcluded) {
  KeyFrameDatabaseOptions o;
  o.min_id_gap = 5;
  o.min_time_gap_s = 10.0;
  KeyFrameDatabase db(o);
  const BowVector bow{{7, 1.0f}};
  db.add(10, seconds(1.0), bow);   // old and far in id: a revisit
  db.add(95, seconds(1.0), bow);   // far in time, near in id
  db.add(30, seconds(95.0), bow);  // far in id, near in time
  const auto c = db.query(bow, 100, seconds(100.0));
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].id, 10);
  // Relocalization's query excludes nothing.
  EXPECT_EQ(db.query(bow).size(), 3u);
}

TEST(KeyFrameDatabase, EraseAndDuplicates) {
  KeyFrameDatabaseOptions o;
  o.min_id_gap = 0;
  o.min_time_gap_s = 0.0;
  KeyFrameDatabase db(o);
  db.add(1, seconds(1.0), {{1, 1.0f}});
  db.add(2, seconds(2.0), {{1, 1.0f}});
  EXPECT_THROW(db.add(1, seconds(3.0), {{1, 1.0f}}), std::invalid_argument);
  db.erase(1);
  db.erase(42);  // unknown: ignored
  EXPECT_EQ(db.size(), 1u);
  const auto c = db.query({{1, 1.0f}}, 50, seconds(50.0));
  ASSERT_EQ(c.size(), 1u);
  EXPECT_EQ(c[0].id, 2);
  EXPECT_EQ(db.bow(1), nullptr);
}

TEST(KeyFrameDatabase, RejectsBadOptions) {
  KeyFrameDatabaseOptions o;
  o.min_score = 1.5;
  EXPECT_THROW(KeyFrameDatabase{o}, std::invalid_argument);
  o = {};
  o.min_time_gap_s = -1.0;
  EXPECT_THROW(KeyFrameDatabase{o}, std::invalid_argument);
}

// --- place recognition on simulator images --------------------------------------------------

constexpr double kSeconds = 4.0;

fs::path record(const std::string& scenario) {
  return sim::record_once(scenario, kSeconds, fs::temp_directory_path() / ("robotd_loop_test_" + scenario));
}

// The ORB descriptors of every frame and the frame's true camera pose.
struct Recording {
  std::vector<std::vector<Descriptor>> descriptors;
  std::vector<Eigen::Isometry3d> T_world_camera;
};

Recording read_run(const fs::path& dir) {
  Recording run;
  testing::DatasetKeyFrameOptions o;
  o.stride = 1;
  testing::for_each_dataset_keyframe(dir, o, [&](const testing::DatasetKeyFrame& k) {
    run.descriptors.push_back(k.keyframe.features->point_descriptors);
    run.T_world_camera.push_back(k.keyframe.T_world_camera);
  });
  return run;
}

TEST(PlaceRecognition, FrameFindsItsNeighbourAmongDistractors) {
  const Vocabulary vocabulary = Vocabulary::load(default_vocabulary_path());
  const Recording own = read_run(record("in_ge_quad"));
  const Recording sparse = read_run(record("in_sp_quad"));
  const Recording outdoor = read_run(record("od_cuboid"));
  ASSERT_GT(own.descriptors.size(), 100u);

  KeyFrameDatabaseOptions o;
  o.min_id_gap = 0;
  o.min_time_gap_s = 0.0;
  o.max_results = 5;
  KeyFrameDatabase db(o);
  // Keyframes every 15 frames (0.5 s) of each run; ids: run * 10000 + frame.
  constexpr std::size_t kStride = 15;
  constexpr map::Id kRunIds = 10000;
  const std::vector<const Recording*> runs{&own, &sparse, &outdoor};
  for (std::size_t r = 0; r < runs.size(); ++r) {
    for (std::size_t f = 0; f < runs[r]->descriptors.size(); f += kStride) {
      db.add(static_cast<map::Id>(r) * kRunIds + static_cast<map::Id>(f), seconds(static_cast<double>(f)),
             vocabulary.transform(runs[r]->descriptors[f]));
    }
  }
  // Frames 3 after a keyframe (0.1 s later) must find a keyframe of their own run taken from
  // nearly the same pose: the one 3 frames before, or another where the robot stood still.
  int queries = 0;
  for (std::size_t f = 3; f < own.descriptors.size(); f += kStride) {
    const auto c = db.query(vocabulary.transform(own.descriptors[f]), -kRunIds, seconds(-1e6));
    ASSERT_FALSE(c.empty()) << "frame " << f;
    ASSERT_LT(c[0].id, kRunIds) << "frame " << f << ": best " << c[0].id << " is from another world";
    const Eigen::Isometry3d d = own.T_world_camera[f].inverse() * own.T_world_camera[static_cast<std::size_t>(c[0].id)];
    EXPECT_LT(d.translation().norm(), 0.15) << "frame " << f << ": best " << c[0].id << " (" << c[0].score << ")";
    EXPECT_LT(Eigen::AngleAxisd(d.linear()).angle(), 0.2) << "frame " << f << ": best " << c[0].id;
    ++queries;
  }
  EXPECT_GE(queries, 6);
}

}  // namespace
}  // namespace slam::loop
