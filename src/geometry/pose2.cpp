#include "flock_slam/geometry/pose2.h"

#include <iomanip>

namespace flock_slam::geometry {

double normalize_angle(double angle_rad) {
  if (angle_rad >= -M_PI && angle_rad < M_PI) return angle_rad;
  double wrapped = std::fmod(angle_rad + M_PI, 2.0 * M_PI);
  if (wrapped < 0.0) wrapped += 2.0 * M_PI;
  wrapped -= M_PI;
  // fmod can land exactly on +pi after the shift through rounding.
  return wrapped >= M_PI ? wrapped - 2.0 * M_PI : wrapped;
}

Pose2 Pose2::operator*(const Pose2& other) const {
  const double c = std::cos(theta_);
  const double s = std::sin(theta_);
  return Pose2(x_ + c * other.x_ - s * other.y_, y_ + s * other.x_ + c * other.y_,
               theta_ + other.theta_);
}

Point2 Pose2::operator*(const Point2& point) const {
  const double c = std::cos(theta_);
  const double s = std::sin(theta_);
  return {x_ + c * point.x - s * point.y, y_ + s * point.x + c * point.y};
}

Pose2 Pose2::inverse() const {
  const double c = std::cos(theta_);
  const double s = std::sin(theta_);
  return Pose2(-c * x_ - s * y_, s * x_ - c * y_, -theta_);
}

Pose2 interpolate(const Pose2& a, const Pose2& b, double fraction) {
  const double dtheta = normalize_angle(b.theta() - a.theta());
  return Pose2(a.x() + fraction * (b.x() - a.x()), a.y() + fraction * (b.y() - a.y()),
               a.theta() + fraction * dtheta);
}

std::ostream& operator<<(std::ostream& out, const Pose2& pose) {
  return out << std::setprecision(6) << "(" << pose.x() << ", " << pose.y() << ", "
             << pose.theta() << ")";
}

double yaw_from_quaternion(double qx, double qy, double qz, double qw) {
  return std::atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz));
}

}  // namespace flock_slam::geometry
