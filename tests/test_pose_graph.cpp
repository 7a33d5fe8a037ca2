#include "optix/pose_graph.hpp"

#include <catch2/catch.hpp>

#include <random>

using namespace optix;

namespace {

// Central differences of the whitened residual with respect to one pose.
Eigen::Matrix3d NumericJacobian(const Eigen::Vector3d& from, const Eigen::Vector3d& to, const PoseGraphEdge& edge,
                                bool wrt_from) {
  Eigen::Matrix3d j;
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = from, b = to, a2 = from, b2 = to;
    if (wrt_from) {
      a[k] += h;
      a2[k] -= h;
    } else {
      b[k] += h;
      b2[k] -= h;
    }
    Eigen::Vector3d rp, rm;
    EvaluatePoseGraphEdge(a, b, edge, &rp, nullptr, nullptr);
    EvaluatePoseGraphEdge(a2, b2, edge, &rm, nullptr, nullptr);
    j.col(k) = (rp - rm) / (2.0 * h);
  }
  return j;
}

}  // namespace

TEST_CASE("Pose-graph analytic Jacobians match numeric differentiation", "[pose_graph]") {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> pos(-500.0, 500.0), yaw(-3.0, 3.0), sigma(0.01, 2.0);
  for (int trial = 0; trial < 1000; ++trial) {
    const Eigen::Vector3d from(pos(rng), pos(rng), yaw(rng));
    const Eigen::Vector3d to(pos(rng), pos(rng), yaw(rng));
    PoseGraphEdge edge;
    edge.T_from_to = SE2(pos(rng), pos(rng), yaw(rng));
    edge.sigma_translation_mm = sigma(rng);
    edge.sigma_yaw_rad = sigma(rng) * 0.01;
    // Keep away from the +-pi wrap of the yaw residual, where it is not differentiable.
    Eigen::Vector3d r;
    EvaluatePoseGraphEdge(from, to, edge, &r, nullptr, nullptr);
    if (std::abs(r[2] * edge.sigma_yaw_rad) > 3.0) continue;
    Eigen::Matrix3d j_from, j_to;
    EvaluatePoseGraphEdge(from, to, edge, &r, &j_from, &j_to);
    const Eigen::Matrix3d n_from = NumericJacobian(from, to, edge, true);
    const Eigen::Matrix3d n_to = NumericJacobian(from, to, edge, false);
    const double scale = 1.0 + n_from.cwiseAbs().maxCoeff() + n_to.cwiseAbs().maxCoeff();
    REQUIRE((j_from - n_from).cwiseAbs().maxCoeff() < 1e-6 * scale);
    REQUIRE((j_to - n_to).cwiseAbs().maxCoeff() < 1e-6 * scale);
  }
}

TEST_CASE("Pose-graph residual is zero for a consistent edge", "[pose_graph]") {
  const SE2 a(10.0, -5.0, 0.3), b(-40.0, 80.0, -2.0);
  PoseGraphEdge edge;
  edge.T_from_to = a.inverse() * b;
  Eigen::Vector3d r;
  EvaluatePoseGraphEdge(Eigen::Vector3d(a.x_mm(), a.y_mm(), a.yaw_rad()), Eigen::Vector3d(b.x_mm(), b.y_mm(), b.yaw_rad()),
                        edge, &r, nullptr, nullptr);
  CHECK(r.norm() < 1e-12);
}

TEST_CASE("Pose-graph optimization distributes a loop-closure error", "[pose_graph]") {
  // A square loop of 4 x 10 steps of 50 mm with drifting odometry; the loop edge says the last pose is the first.
  std::mt19937_64 rng(3);
  std::normal_distribution<double> noise(0.0, 1.0);
  const int n = 40;
  std::vector<SE2> truth(n + 1);
  for (int i = 1; i <= n; ++i) {
    const bool corner = i % 10 == 0;
    truth[i] = truth[i - 1] * SE2(50.0, 0.0, corner ? kPi / 2 : 0.0);
  }
  REQUIRE((truth[n].translation_mm() - truth[0].translation_mm()).norm() < 1e-9);
  PoseGraph graph;
  SE2 odometry;
  graph.AddNode(0, odometry);
  graph.SetFixed(0);
  const SE2 bias(0.3, 0.1, DegToRad(0.2));  // systematic drift per step
  for (int i = 1; i <= n; ++i) {
    const SE2 step = (truth[i - 1].inverse() * truth[i]) * bias * SE2(0.05 * noise(rng), 0.05 * noise(rng), 0.0);
    odometry = odometry * step;
    graph.AddNode(i, odometry);
    PoseGraphEdge e;
    e.from_id = i - 1;
    e.to_id = i;
    e.T_from_to = step;
    e.sigma_translation_mm = 0.5;
    e.sigma_yaw_rad = DegToRad(0.2);
    graph.AddEdge(e);
  }
  double error_before = 0.0;
  for (int i = 0; i <= n; ++i) error_before = std::max(error_before, (graph.node(i).translation_mm() - truth[i].translation_mm()).norm());
  PoseGraphEdge loop;
  loop.from_id = n;
  loop.to_id = 0;
  loop.T_from_to = SE2();
  loop.sigma_translation_mm = 0.05;
  loop.sigma_yaw_rad = DegToRad(0.01);
  loop.is_loop = true;
  graph.AddEdge(loop);
  const double cost_before = graph.Cost();
  const PoseGraphSummary summary = graph.Optimize(PoseGraphOptions());
  REQUIRE(summary.usable);
  CHECK(summary.final_cost < 1e-3 * cost_before);
  CHECK(graph.Cost() == Approx(summary.final_cost).epsilon(1e-6));
  // Node 0 held; the loop is closed to the loop-edge precision.
  CHECK(graph.node(0).translation_mm().norm() == 0.0);
  CHECK((graph.node(n).translation_mm() - graph.node(0).translation_mm()).norm() < 0.2);
  double error_after = 0.0;
  for (int i = 0; i <= n; ++i) error_after = std::max(error_after, (graph.node(i).translation_mm() - truth[i].translation_mm()).norm());
  INFO("max error before " << error_before << " mm, after " << error_after << " mm");
  CHECK(error_after < 0.35 * error_before);
}

TEST_CASE("Pose-graph input validation", "[pose_graph]") {
  PoseGraph graph;
  graph.AddNode(1, SE2());
  graph.AddNode(2, SE2(1, 0, 0));
  PoseGraphEdge e;
  e.from_id = 1;
  e.to_id = 3;
  CHECK_THROWS_AS(graph.AddEdge(e), std::invalid_argument);
  e.to_id = 2;
  e.sigma_translation_mm = 0.0;
  CHECK_THROWS_AS(graph.AddEdge(e), std::invalid_argument);
  CHECK_THROWS_AS(graph.SetFixed(7), std::invalid_argument);
  CHECK_THROWS_AS(graph.node(7), std::out_of_range);
  CHECK_THROWS_AS(graph.AddNode(4, SE2(std::nan(""), 0, 0)), std::invalid_argument);
  PoseGraphOptions options;
  options.max_num_iterations = 0;
  std::string error;
  CHECK_FALSE(options.IsValid(&error));
  CHECK(error.find("max_num_iterations") != std::string::npos);
  CHECK_THROWS_AS(graph.Optimize(options), std::invalid_argument);
}
