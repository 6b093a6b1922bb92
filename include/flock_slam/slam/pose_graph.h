// A sparse 2D pose graph: nodes are poses in the map frame (here the origins
// of the local SLAM's submaps, slam/loop_closure.h), edges are measured
// relative poses between two nodes with their standard deviations, from the
// local SLAM (consecutive submaps) or from a loop closure (a scan matched
// into an older submap). optimize() finds the node poses that best explain
// every edge: Gauss–Newton on the edges' whitened errors, each linear step a
// sparse Cholesky (Eigen's SimplicialLDLT) of the normal equations, the first
// node held fixed. Loop edges get a Cauchy robust loss (their weight falls
// as their error grows past `robust_scale` sigmas), so one wrong loop
// closure bends the graph far less than a least-squares fit would; the
// caller can then drop an edge whose error stays large. ROS-free.
#pragma once

#include <vector>

#include "flock_slam/geometry/pose2.h"

namespace flock_slam::slam {

enum class EdgeKind {
  kSequential,  // between consecutive submaps, from the local SLAM
  kLoop,        // a loop closure: a scan matched into an older submap
};

struct PoseGraphEdge {
  int from = 0;
  int to = 0;
  geometry::Pose2 relative;  // the pose of `to` in the frame of `from`
  double sigma_xy_m = 0.05;
  double sigma_theta_rad = 0.01;
  EdgeKind kind = EdgeKind::kSequential;
  bool active = true;  // false: left out of the optimisation (rejected)
  // When xx and yy are > 0: the covariance of the measured position (xx,
  // xy, yy; m²) in the frame of `from`, in place of sigma_xy_m — a match
  // along a corridor fixes the position across it, not along it.
  double covariance_xy[3] = {0.0, 0.0, 0.0};
};

struct PoseGraphOptions {
  int max_iterations = 20;
  double robust_scale = 3.0;        // Cauchy loss scale of loop edges, in sigmas (0: least squares)
  double converged_step = 1e-6;     // stop when no node moves more than this (m, rad)
};

struct OptimizeReport {
  int iterations = 0;
  double initial_cost = 0.0;  // half the sum of squared whitened errors (robust for loop edges)
  double final_cost = 0.0;
};

class PoseGraph {
 public:
  int add_node(const geometry::Pose2& pose);
  // Returns the edge's index. Throws std::invalid_argument on unknown nodes
  // or non-positive sigmas.
  int add_edge(const PoseGraphEdge& edge);

  int nodes() const { return static_cast<int>(poses_.size()); }
  const geometry::Pose2& pose(int node) const { return poses_.at(static_cast<std::size_t>(node)); }
  void set_pose(int node, const geometry::Pose2& pose) { poses_.at(static_cast<std::size_t>(node)) = pose; }
  const std::vector<PoseGraphEdge>& edges() const { return edges_; }
  void set_active(int edge, bool active) { edges_.at(static_cast<std::size_t>(edge)).active = active; }

  // The edge's squared error at the current poses weighted by its
  // information (chi² with 3 degrees of freedom when the sigmas are right).
  double chi2(int edge) const;

  OptimizeReport optimize(const PoseGraphOptions& options);

 private:
  std::vector<geometry::Pose2> poses_;
  std::vector<PoseGraphEdge> edges_;
};

}  // namespace flock_slam::slam
