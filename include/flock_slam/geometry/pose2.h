// SE(2) rigid transforms: the pose type used everywhere in the core (robot
// poses, laser mount, odometry deltas, relative poses between agents).
// A Pose2 maps points from its child frame into its parent frame:
// p_parent = R(theta) * p_child + t.
#pragma once

#include <cmath>
#include <ostream>

namespace flock_slam::geometry {

// Wraps an angle into [-pi, pi).
double normalize_angle(double angle_rad);

struct Point2 {
  double x = 0.0;
  double y = 0.0;
};

class Pose2 {
 public:
  Pose2() = default;
  Pose2(double x_m, double y_m, double theta_rad)
      : x_(x_m), y_(y_m), theta_(normalize_angle(theta_rad)) {}

  double x() const { return x_; }
  double y() const { return y_; }
  double theta() const { return theta_; }

  // this ⊕ other: first this, then other expressed in this pose's frame.
  Pose2 operator*(const Pose2& other) const;
  Point2 operator*(const Point2& point) const;
  Pose2 inverse() const;
  // this⁻¹ ⊕ other: other expressed in this pose's frame.
  Pose2 between(const Pose2& other) const { return inverse() * other; }

  double translation_norm() const { return std::hypot(x_, y_); }

 private:
  double x_ = 0.0;
  double y_ = 0.0;
  double theta_ = 0.0;
};

// Linear in translation, shortest way round in rotation; fraction in [0, 1]
// gives a pose between a and b, outside it extrapolates.
Pose2 interpolate(const Pose2& a, const Pose2& b, double fraction);

std::ostream& operator<<(std::ostream& out, const Pose2& pose);

// Yaw of a unit quaternion (rotation about z; roll and pitch are ignored).
double yaw_from_quaternion(double qx, double qy, double qz, double qw);

}  // namespace flock_slam::geometry
