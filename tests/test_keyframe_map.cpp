#include "optix/keyframe_map.hpp"

#include "loop_test_floor.hpp"

#include <catch2/catch.hpp>

using namespace optix;

namespace {

Keyframe MakeKeyframe(const test::SyntheticFloor& floor, const SE2& T_world_base, std::uint64_t seed, int max_features) {
  Keyframe k;
  k.T_world_base = T_world_base;
  k.T_odom_base = T_world_base;
  CompactFeatures(floor.View(T_world_base, seed), max_features, &k.points_cam_mm, &k.descriptors);
  return k;
}

}  // namespace

TEST_CASE("CompactFeatures keeps a spread subset with matching descriptors", "[keyframe_map]") {
  test::SyntheticFloor floor(1, 100.0);
  const FrameFeatures view = floor.View(SE2(), 2);
  REQUIRE(view.size() > 500);
  std::vector<Eigen::Vector2f> points;
  cv::Mat descriptors;
  CompactFeatures(view, 200, &points, &descriptors);
  REQUIRE(points.size() == 200);
  REQUIRE(descriptors.rows == 200);
  // Spread: every quadrant of the view keeps features.
  int quadrant[4] = {0, 0, 0, 0};
  for (const auto& p : points) quadrant[(p.x() > 0 ? 1 : 0) + (p.y() > 0 ? 2 : 0)]++;
  for (int q : quadrant) CHECK(q > 30);
  // Each kept point carries its own descriptor.
  for (std::size_t i = 0; i < points.size(); ++i) {
    bool found = false;
    for (std::size_t j = 0; j < view.size() && !found; ++j)
      found = (view.points_cam_mm[j].cast<float>() - points[i]).norm() < 1e-6f &&
              cv::norm(view.descriptors.row(static_cast<int>(j)), descriptors.row(static_cast<int>(i)), cv::NORM_HAMMING) == 0;
    REQUIRE(found);
  }
  CompactFeatures(view, 0, &points, &descriptors);
  CHECK(points.size() == view.size());
}

TEST_CASE("KeyframeMap spatial query returns nearby keyframes nearest first", "[keyframe_map]") {
  test::SyntheticFloor floor(3, 600.0);
  KeyframeMap map(KeyframeMapOptions(), SE2(0.0, 100.0, 0.0));  // camera 100 mm ahead of the base
  for (int i = 0; i < 20; ++i) map.Add(MakeKeyframe(floor, SE2(25.0 * i, 0.0, 0.0), i, 100));
  REQUIRE(map.size() == 20);
  // Camera positions are (25 i, 100).
  const auto near = map.QueryNear(Eigen::Vector2d(101.0, 100.0), 30.0);
  REQUIRE(near.size() == 3);
  CHECK(near[0].id == 4);
  CHECK(near[1].id == 5);
  CHECK(near[2].id == 3);
  CHECK(near[0].distance_mm == Approx(1.0));
  CHECK(map.QueryNear(Eigen::Vector2d(101.0, 0.0), 30.0).empty());
  // Moving a keyframe reindexes it.
  map.SetPose(4, SE2(1000.0, 0.0, 0.0));
  const auto after = map.QueryNear(Eigen::Vector2d(101.0, 100.0), 30.0);
  REQUIRE(after.size() == 2);
  CHECK(after[0].id == 5);
  CHECK(after[1].id == 3);
  CHECK(map.QueryNear(Eigen::Vector2d(1000.0, 100.0), 1.0).at(0).id == 4);
}

TEST_CASE("KeyframeMap appearance query finds the keyframe that sees the same floor", "[keyframe_map]") {
  test::SyntheticFloor floor(5, 1500.0);
  KeyframeMap map{KeyframeMapOptions(), SE2()};
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> pos(-1400.0, 1400.0), yaw(-kPi, kPi);
  std::vector<SE2> poses;
  for (int i = 0; i < 300; ++i) {
    poses.emplace_back(pos(rng), pos(rng), yaw(rng));
    map.Add(MakeKeyframe(floor, poses.back(), 1000 + i, 300));
  }
  int found = 0;
  int weakest_true_votes = 1 << 30;
  for (int i = 0; i < 50; ++i) {
    // A new view displaced by up to 10 mm and rotated: must rank its keyframe first.
    const SE2 query_pose = poses[i] * SE2(6.0, -8.0, 0.5);
    const FrameFeatures view = floor.View(query_pose, 5000 + i);
    const auto candidates = map.QueryAppearance(view.descriptors, 3, 5);
    if (!candidates.empty() && candidates[0].id == i) {
      ++found;
      weakest_true_votes = std::min(weakest_true_votes, candidates[0].votes);
    }
  }
  CHECK(found >= 48);
  // A different floor gets only chance votes, far fewer than any true view.
  test::SyntheticFloor other(6, 200.0);
  const auto none = map.QueryAppearance(other.View(SE2(), 1).descriptors, 3, 5);
  INFO("weakest true view " << weakest_true_votes << " votes");
  for (const auto& c : none) CHECK(c.votes * 3 < weakest_true_votes);
}

TEST_CASE("KeyframeMap input validation", "[keyframe_map]") {
  KeyframeMapOptions options;
  options.lsh_key_bits = 30;
  std::string error;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("lsh_key_bits") != std::string::npos);
  CHECK_THROWS_AS(KeyframeMap(options, SE2()), std::invalid_argument);
  KeyframeMap map{KeyframeMapOptions(), SE2()};
  Keyframe bad;
  bad.points_cam_mm.resize(3);
  bad.descriptors = cv::Mat(2, 32, CV_8U);
  CHECK_THROWS_AS(map.Add(bad), std::invalid_argument);
  Keyframe ok;
  ok.id = 5;
  CHECK(map.Add(ok) == 5);
  CHECK_THROWS_AS(map.Add(ok), std::invalid_argument);
  CHECK(map.next_id() == 6);
  CHECK_THROWS_AS(map.keyframe(77), std::out_of_range);
}
