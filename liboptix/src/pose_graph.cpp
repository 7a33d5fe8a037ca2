#include "optix/pose_graph.hpp"

#include <ceres/ceres.h>

#include <chrono>
#include <cmath>
#include <stdexcept>

namespace optix {
namespace {

Eigen::Matrix2d Rot(double yaw_rad) {
  const double c = std::cos(yaw_rad), s = std::sin(yaw_rad);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

// Analytic cost: 3 residuals, two 3-parameter blocks (x, y, yaw of from and to).
class EdgeCost final : public ceres::SizedCostFunction<3, 3, 3> {
 public:
  explicit EdgeCost(const PoseGraphEdge& edge) : edge_(edge) {}

  bool Evaluate(double const* const* parameters, double* residuals, double** jacobians) const override {
    const Eigen::Vector3d from(parameters[0][0], parameters[0][1], parameters[0][2]);
    const Eigen::Vector3d to(parameters[1][0], parameters[1][1], parameters[1][2]);
    Eigen::Vector3d r;
    Eigen::Matrix3d j_from, j_to;
    const bool want = jacobians != nullptr;
    EvaluatePoseGraphEdge(from, to, edge_, &r, want ? &j_from : nullptr, want ? &j_to : nullptr);
    for (int i = 0; i < 3; ++i) residuals[i] = r[i];
    if (want) {
      // Ceres wants row-major residual x parameter blocks.
      for (int row = 0; row < 3; ++row) {
        for (int col = 0; col < 3; ++col) {
          if (jacobians[0] != nullptr) jacobians[0][row * 3 + col] = j_from(row, col);
          if (jacobians[1] != nullptr) jacobians[1][row * 3 + col] = j_to(row, col);
        }
      }
    }
    return true;
  }

 private:
  PoseGraphEdge edge_;
};

}  // namespace

void EvaluatePoseGraphEdge(const Eigen::Vector3d& pose_from, const Eigen::Vector3d& pose_to, const PoseGraphEdge& edge,
                           Eigen::Vector3d* residual, Eigen::Matrix3d* jacobian_from, Eigen::Matrix3d* jacobian_to) {
  const double yaw_a = pose_from.z();
  const Eigen::Matrix2d Ra_T = Rot(yaw_a).transpose();
  const Eigen::Matrix2d Rm_T = edge.T_from_to.rotation().transpose();
  const Eigen::Vector2d d = pose_to.head<2>() - pose_from.head<2>();
  const Eigen::Vector2d h = Ra_T * d - edge.T_from_to.translation_mm();
  const double wt = 1.0 / edge.sigma_translation_mm;
  const double wr = 1.0 / edge.sigma_yaw_rad;
  if (residual != nullptr) {
    residual->head<2>() = wt * (Rm_T * h);
    (*residual)[2] = wr * WrapAngleRad(pose_to.z() - yaw_a - edge.T_from_to.yaw_rad());
  }
  if (jacobian_from != nullptr || jacobian_to != nullptr) {
    const Eigen::Matrix2d A = Rm_T * Ra_T;  // d r_t / d t_to (unwhitened)
    // d(R_a^T)/d yaw_a = [-s c; -c -s].
    const double c = std::cos(yaw_a), s = std::sin(yaw_a);
    Eigen::Matrix2d dRa_T;
    dRa_T << -s, c, -c, -s;
    const Eigen::Vector2d d_yaw = Rm_T * (dRa_T * d);
    if (jacobian_from != nullptr) {
      jacobian_from->setZero();
      jacobian_from->topLeftCorner<2, 2>() = -wt * A;
      jacobian_from->topRightCorner<2, 1>() = wt * d_yaw;
      (*jacobian_from)(2, 2) = -wr;
    }
    if (jacobian_to != nullptr) {
      jacobian_to->setZero();
      jacobian_to->topLeftCorner<2, 2>() = wt * A;
      (*jacobian_to)(2, 2) = wr;
    }
  }
}

bool PoseGraphOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error != nullptr) *error = message;
    return false;
  };
  if (max_num_iterations < 1) return fail("PoseGraphOptions.max_num_iterations must be >= 1");
  if (!(std::isfinite(function_tolerance) && function_tolerance > 0.0))
    return fail("PoseGraphOptions.function_tolerance must be a finite value > 0");
  if (!(std::isfinite(max_solver_time_s) && max_solver_time_s > 0.0))
    return fail("PoseGraphOptions.max_solver_time_s must be a finite value > 0");
  if (num_threads < 1) return fail("PoseGraphOptions.num_threads must be >= 1");
  return true;
}

void PoseGraph::AddNode(int id, const SE2& T_world_node) {
  if (!T_world_node.IsFinite()) throw std::invalid_argument("PoseGraph::AddNode: pose is not finite");
  Node& node = nodes_[id];
  node.pose = Eigen::Vector3d(T_world_node.x_mm(), T_world_node.y_mm(), T_world_node.yaw_rad());
}

void PoseGraph::SetFixed(int id, bool fixed) {
  auto it = nodes_.find(id);
  if (it == nodes_.end()) throw std::invalid_argument("PoseGraph::SetFixed: unknown node " + std::to_string(id));
  it->second.fixed = fixed;
}

void PoseGraph::AddEdge(const PoseGraphEdge& edge) {
  if (!HasNode(edge.from_id) || !HasNode(edge.to_id) || edge.from_id == edge.to_id)
    throw std::invalid_argument("PoseGraph::AddEdge: edge " + std::to_string(edge.from_id) + " -> " +
                                std::to_string(edge.to_id) + " does not join two distinct nodes");
  if (!(edge.sigma_translation_mm > 0.0 && edge.sigma_yaw_rad > 0.0 && std::isfinite(edge.sigma_translation_mm) &&
        std::isfinite(edge.sigma_yaw_rad) && edge.T_from_to.IsFinite()))
    throw std::invalid_argument("PoseGraph::AddEdge: sigmas must be finite and > 0, measurement finite");
  edges_.push_back(edge);
}

SE2 PoseGraph::node(int id) const {
  const Node& node = nodes_.at(id);
  return SE2(node.pose.x(), node.pose.y(), node.pose.z());
}

double PoseGraph::Cost() const {
  double cost = 0.0;
  for (const PoseGraphEdge& edge : edges_) {
    Eigen::Vector3d r;
    EvaluatePoseGraphEdge(nodes_.at(edge.from_id).pose, nodes_.at(edge.to_id).pose, edge, &r, nullptr, nullptr);
    cost += 0.5 * r.squaredNorm();
  }
  return cost;
}

PoseGraphSummary PoseGraph::Optimize(const PoseGraphOptions& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  PoseGraphSummary summary;
  summary.initial_cost = summary.final_cost = Cost();
  if (nodes_.empty() || edges_.empty()) {
    summary.usable = true;
    summary.message = "nothing to optimize";
    return summary;
  }
  const auto start = std::chrono::steady_clock::now();
  ceres::Problem::Options problem_options;
  problem_options.cost_function_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  for (const PoseGraphEdge& edge : edges_) {
    problem.AddResidualBlock(new EdgeCost(edge), nullptr, nodes_.at(edge.from_id).pose.data(),
                             nodes_.at(edge.to_id).pose.data());
  }
  bool any_fixed = false;
  for (auto& [id, node] : nodes_) {
    if (node.fixed && problem.HasParameterBlock(node.pose.data())) {
      problem.SetParameterBlockConstant(node.pose.data());
      any_fixed = true;
    }
  }
  if (!any_fixed) {
    for (auto& [id, node] : nodes_) {
      if (problem.HasParameterBlock(node.pose.data())) {
        problem.SetParameterBlockConstant(node.pose.data());
        break;
      }
    }
  }
  ceres::Solver::Options solver_options;
  solver_options.max_num_iterations = options.max_num_iterations;
  solver_options.function_tolerance = options.function_tolerance;
  solver_options.gradient_tolerance = 1e-14;
  solver_options.parameter_tolerance = 1e-12;
  solver_options.max_solver_time_in_seconds = options.max_solver_time_s;
  solver_options.num_threads = options.num_threads;
  solver_options.logging_type = ceres::SILENT;
  solver_options.minimizer_progress_to_stdout = false;
  if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::SUITE_SPARSE)) {
    solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver_options.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  } else if (ceres::IsSparseLinearAlgebraLibraryTypeAvailable(ceres::EIGEN_SPARSE)) {
    solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver_options.sparse_linear_algebra_library_type = ceres::EIGEN_SPARSE;
  } else {
    solver_options.linear_solver_type = ceres::DENSE_QR;
  }
  std::map<int, Node> backup = nodes_;
  ceres::Solver::Summary ceres_summary;
  ceres::Solve(solver_options, &problem, &ceres_summary);
  summary.usable = ceres_summary.IsSolutionUsable() && ceres_summary.final_cost <= ceres_summary.initial_cost;
  if (summary.usable) {
    for (auto& [id, node] : nodes_) node.pose.z() = WrapAngleRad(node.pose.z());
  } else {
    nodes_ = std::move(backup);  // never leave a diverged graph behind
  }
  summary.iterations = static_cast<int>(ceres_summary.iterations.size());
  summary.initial_cost = ceres_summary.initial_cost;
  summary.final_cost = ceres_summary.final_cost;
  summary.message = ceres_summary.BriefReport();
  summary.solve_time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
  return summary;
}

}  // namespace optix
