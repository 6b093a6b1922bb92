#include "flock_slam/slam/pose_graph.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace flock_slam::slam {
namespace {

using geometry::Pose2;

// The error of one edge and its Jacobians with respect to (x, y, θ) of the
// two nodes, unwhitened: e = (R_z^T (R_i^T (t_j − t_i) − t_z), θ_j − θ_i − θ_z).
struct Linearised {
  double e[3];
  double ji[3][3];
  double jj[3][3];
};

Linearised linearise(const Pose2& pi, const Pose2& pj, const Pose2& z) {
  Linearised l{};
  const double ci = std::cos(pi.theta()), si = std::sin(pi.theta());
  const double cz = std::cos(z.theta()), sz = std::sin(z.theta());
  const double dx = pj.x() - pi.x(), dy = pj.y() - pi.y();
  // d = R_i^T (t_j − t_i)
  const double d0 = ci * dx + si * dy, d1 = -si * dx + ci * dy;
  const double r0 = d0 - z.x(), r1 = d1 - z.y();
  l.e[0] = cz * r0 + sz * r1;
  l.e[1] = -sz * r0 + cz * r1;
  l.e[2] = geometry::normalize_angle(pj.theta() - pi.theta() - z.theta());
  // A = R_z^T R_i^T
  const double a00 = cz * ci - sz * si, a01 = cz * si + sz * ci;
  const double a10 = -sz * ci - cz * si, a11 = -sz * si + cz * ci;
  // dd/dθ_i = dR_i^T/dθ (t_j − t_i) = (−s dx + c dy, −c dx − s dy)
  const double g0 = -si * dx + ci * dy, g1 = -ci * dx - si * dy;
  l.ji[0][0] = -a00; l.ji[0][1] = -a01; l.ji[0][2] = cz * g0 + sz * g1;
  l.ji[1][0] = -a10; l.ji[1][1] = -a11; l.ji[1][2] = -sz * g0 + cz * g1;
  l.ji[2][0] = 0.0;  l.ji[2][1] = 0.0;  l.ji[2][2] = -1.0;
  l.jj[0][0] = a00;  l.jj[0][1] = a01;  l.jj[0][2] = 0.0;
  l.jj[1][0] = a10;  l.jj[1][1] = a11;  l.jj[1][2] = 0.0;
  l.jj[2][0] = 0.0;  l.jj[2][1] = 0.0;  l.jj[2][2] = 1.0;
  return l;
}

// The information (inverse covariance) of an edge's error, 3×3 row-major:
// the position block in the frame the error is expressed in (that of the
// measured pose of `to`), the heading alone.
void information(const PoseGraphEdge& e, double out[9]) {
  for (int k = 0; k < 9; ++k) out[k] = 0.0;
  out[8] = 1.0 / (e.sigma_theta_rad * e.sigma_theta_rad);
  if (e.covariance_xy[0] > 0.0 && e.covariance_xy[2] > 0.0) {
    // Σ_e = R_z^T Σ R_z, then its inverse.
    const double c = std::cos(e.relative.theta()), s = std::sin(e.relative.theta());
    const double a = e.covariance_xy[0], b = e.covariance_xy[1], d = e.covariance_xy[2];
    const double xx = c * c * a + 2 * c * s * b + s * s * d;
    const double xy = -c * s * a + (c * c - s * s) * b + c * s * d;
    const double yy = s * s * a - 2 * c * s * b + c * c * d;
    const double det = xx * yy - xy * xy;
    out[0] = yy / det;
    out[1] = out[3] = -xy / det;
    out[4] = xx / det;
  } else {
    out[0] = out[4] = 1.0 / (e.sigma_xy_m * e.sigma_xy_m);
  }
}

double weighted_square(const double e[3], const double info[9]) {
  double total = 0.0;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) total += e[r] * info[3 * r + c] * e[c];
  }
  return total;
}

// Cauchy: ρ(s) = c² log(1 + s / c²) of the squared whitened error s, and its
// derivative (the weight of the edge in the reweighted least squares).
double robust_cost(double s, double c) { return c > 0.0 ? c * c * std::log1p(s / (c * c)) : s; }
double robust_weight(double s, double c) { return c > 0.0 ? 1.0 / (1.0 + s / (c * c)) : 1.0; }

}  // namespace

int PoseGraph::add_node(const Pose2& pose) {
  poses_.push_back(pose);
  return static_cast<int>(poses_.size()) - 1;
}

int PoseGraph::add_edge(const PoseGraphEdge& edge) {
  if (edge.from < 0 || edge.to < 0 || edge.from >= nodes() || edge.to >= nodes() || edge.from == edge.to) {
    throw std::invalid_argument("PoseGraph: an edge between nodes " + std::to_string(edge.from) + " and " +
                                std::to_string(edge.to) + " of " + std::to_string(nodes()));
  }
  if (!(edge.sigma_xy_m > 0.0) || !(edge.sigma_theta_rad > 0.0)) {
    throw std::invalid_argument("PoseGraph: an edge's sigmas must be positive");
  }
  const double* c = edge.covariance_xy;
  if ((c[0] != 0.0 || c[2] != 0.0) && !(c[0] > 0.0 && c[2] > 0.0 && c[0] * c[2] - c[1] * c[1] > 0.0)) {
    throw std::invalid_argument("PoseGraph: an edge's position covariance must be positive definite");
  }
  edges_.push_back(edge);
  return static_cast<int>(edges_.size()) - 1;
}

double PoseGraph::chi2(int edge) const {
  const PoseGraphEdge& e = edges_.at(static_cast<std::size_t>(edge));
  const Linearised l = linearise(pose(e.from), pose(e.to), e.relative);
  double info[9];
  information(e, info);
  return weighted_square(l.e, info);
}

OptimizeReport PoseGraph::optimize(const PoseGraphOptions& options) {
  OptimizeReport report;
  const int n = nodes();
  const auto cost = [&]() {
    double total = 0.0;
    for (int k = 0; k < static_cast<int>(edges_.size()); ++k) {
      if (!edges_[static_cast<std::size_t>(k)].active) continue;  // (chi2 weighs with the information)
      const double s = chi2(k);
      total += edges_[static_cast<std::size_t>(k)].kind == EdgeKind::kLoop ? robust_cost(s, options.robust_scale) : s;
    }
    return 0.5 * total;
  };
  report.initial_cost = report.final_cost = cost();
  if (n < 2) return report;
  // Node 0 is the fixed anchor (the map frame's origin): variables of node k at 3 (k − 1).
  const int dim = 3 * (n - 1);
  std::vector<Eigen::Triplet<double>> triplets;
  Eigen::VectorXd b(dim);
  Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
  bool analysed = false;
  for (int iteration = 0; iteration < options.max_iterations; ++iteration) {
    triplets.clear();
    b.setZero();
    for (const PoseGraphEdge& e : edges_) {
      if (!e.active) continue;
      const Linearised l = linearise(pose(e.from), pose(e.to), e.relative);
      double info[9];
      information(e, info);
      const double s = weighted_square(l.e, info);
      const double w = e.kind == EdgeKind::kLoop ? robust_weight(s, options.robust_scale) : 1.0;
      // Ω e and Ω J, once per edge.
      double oe[3];
      double oj[2][3][3];
      for (int r = 0; r < 3; ++r) {
        oe[r] = info[3 * r] * l.e[0] + info[3 * r + 1] * l.e[1] + info[3 * r + 2] * l.e[2];
      }
      const int blocks[2] = {e.from, e.to};
      const double(*jac[2])[3] = {l.ji, l.jj};
      for (int a = 0; a < 2; ++a) {
        for (int r = 0; r < 3; ++r) {
          for (int q = 0; q < 3; ++q) {
            oj[a][r][q] = info[3 * r] * jac[a][0][q] + info[3 * r + 1] * jac[a][1][q] + info[3 * r + 2] * jac[a][2][q];
          }
        }
      }
      for (int a = 0; a < 2; ++a) {
        if (blocks[a] == 0) continue;
        const int ra = 3 * (blocks[a] - 1);
        for (int r = 0; r < 3; ++r) {
          double g = 0.0;
          for (int k = 0; k < 3; ++k) g += jac[a][k][r] * oe[k];
          b[ra + r] += w * g;
        }
        for (int c = 0; c < 2; ++c) {
          if (blocks[c] == 0) continue;
          const int rc = 3 * (blocks[c] - 1);
          for (int r = 0; r < 3; ++r) {
            for (int q = 0; q < 3; ++q) {
              double h = 0.0;
              for (int k = 0; k < 3; ++k) h += jac[a][k][r] * oj[c][k][q];
              triplets.emplace_back(ra + r, rc + q, w * h);  // zeros too: one pattern every iteration
            }
          }
        }
      }
    }
    // A whisker of damping keeps a node that no edge reaches solvable.
    for (int k = 0; k < dim; ++k) triplets.emplace_back(k, k, 1e-9);
    Eigen::SparseMatrix<double> h(dim, dim);
    h.setFromTriplets(triplets.begin(), triplets.end());
    if (!analysed) {
      solver.analyzePattern(h);
      analysed = true;
    }
    solver.factorize(h);
    if (solver.info() != Eigen::Success) break;
    const Eigen::VectorXd step = solver.solve(-b);
    double largest = 0.0;
    for (int k = 1; k < n; ++k) {
      const int r = 3 * (k - 1);
      const Pose2& p = poses_[static_cast<std::size_t>(k)];
      poses_[static_cast<std::size_t>(k)] = Pose2(p.x() + step[r], p.y() + step[r + 1], p.theta() + step[r + 2]);
      largest = std::max({largest, std::abs(step[r]), std::abs(step[r + 1]), std::abs(step[r + 2])});
    }
    report.iterations = iteration + 1;
    if (largest < options.converged_step) break;
  }
  report.final_cost = cost();
  return report;
}

}  // namespace flock_slam::slam
