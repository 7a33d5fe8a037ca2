// PoseGraph: SE(2) pose-graph optimization over keyframe poses, used by the LoopCloser when a loop closes so
// that the whole trajectory (and every saved position attached to it) is corrected, not only the current pose.
//
// Each node is a pose T_world_node (x_mm, y_mm, yaw_rad). Each edge measures T_from_to with independent standard
// deviations on translation (mm, in the frame of "from") and yaw (rad). The residual of an edge is
//   r = W * [ R_m^T (R_from^T (t_to - t_from) - t_m) ;  wrap(yaw_to - yaw_from - yaw_m) ],   W = diag(1/sigma)
// (the Ceres SLAM example's 2-D form); its Jacobians are analytic (EvaluatePoseGraphEdge), checked against
// numeric differentiation in tests/test_pose_graph.cpp. The solver is Ceres (private to the .cpp).
#pragma once

#include "optix/types.hpp"

#include <Eigen/Core>

#include <map>
#include <string>
#include <vector>

namespace optix {

/// One relative-pose measurement between two nodes.
struct PoseGraphEdge {
  int from_id = -1;
  int to_id = -1;
  /// Measured T_from_to: p_from = T_from_to * p_to, mm and rad.
  SE2 T_from_to;
  /// Standard deviation of each translation component (mm, > 0) and of the yaw (rad, > 0).
  double sigma_translation_mm = 1.0;
  double sigma_yaw_rad = 0.01;
  /// Odometry (consecutive keyframes) or loop closure; only informational for the solver.
  bool is_loop = false;
};

/// Whitened residual of one edge at poses (x, y, yaw) of its two nodes, with the analytic 3x3 Jacobians
/// d residual / d pose_from and d residual / d pose_to (each may be null).
void EvaluatePoseGraphEdge(const Eigen::Vector3d& pose_from, const Eigen::Vector3d& pose_to, const PoseGraphEdge& edge,
                           Eigen::Vector3d* residual, Eigen::Matrix3d* jacobian_from, Eigen::Matrix3d* jacobian_to);

struct PoseGraphOptions {
  /// Levenberg-Marquardt iteration cap (>= 1).
  int max_num_iterations = 50;
  /// Relative cost decrease below which the solver stops (> 0).
  double function_tolerance = 1e-12;
  /// Wall-clock cap for one optimization, s (> 0); a loop closure must not stall tracking for long.
  double max_solver_time_s = 1.0;
  /// Solver threads (>= 1).
  int num_threads = 1;

  bool IsValid(std::string* error) const;
};

struct PoseGraphSummary {
  bool usable = false;         ///< the solution may be used (converged or stopped early with a lower cost)
  int iterations = 0;
  double initial_cost = 0.0;   ///< 0.5 * sum |r|^2 before
  double final_cost = 0.0;     ///< ... and after
  double solve_time_ms = 0.0;
  std::string message;         ///< solver report line
};

class PoseGraph {
 public:
  /// Adds (or replaces the initial value of) node id with pose T_world_node.
  void AddNode(int id, const SE2& T_world_node);
  /// Keeps this node's pose fixed (the gauge). When no node is fixed, the lowest id is held.
  void SetFixed(int id, bool fixed = true);
  /// Throws std::invalid_argument when an end is not a node or a sigma is not > 0.
  void AddEdge(const PoseGraphEdge& edge);

  bool HasNode(int id) const { return nodes_.count(id) != 0; }
  /// Throws std::out_of_range for an unknown id.
  SE2 node(int id) const;
  std::size_t num_nodes() const { return nodes_.size(); }
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }

  /// 0.5 * sum of squared whitened residuals at the current node values.
  double Cost() const;

  /// Optimizes all non-fixed nodes. Precondition: options.IsValid() (throws std::invalid_argument otherwise).
  PoseGraphSummary Optimize(const PoseGraphOptions& options);

 private:
  struct Node {
    Eigen::Vector3d pose;  // x_mm, y_mm, yaw_rad
    bool fixed = false;
  };
  std::map<int, Node> nodes_;
  std::vector<PoseGraphEdge> edges_;
};

}  // namespace optix
