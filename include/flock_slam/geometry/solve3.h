// A symmetric 3 x 3 system A d = b by its adjugate: the Gauss-Newton steps
// on (x, y, theta) of the matcher (matching/monte_carlo_matcher.h) and of
// the layers' relation fit (flock/peer_layers.cpp). `a` holds the upper
// triangle row by row (a00 a01 a02 a11 a12 a22).
#pragma once

namespace flock_slam::geometry {

// False (d untouched) unless the determinant is positive.
inline bool solve_symmetric3(const double a[6], const double b[3], double d[3]) {
  const double c00 = a[3] * a[5] - a[4] * a[4], c01 = a[2] * a[4] - a[1] * a[5], c02 = a[1] * a[4] - a[2] * a[3];
  const double det = a[0] * c00 + a[1] * c01 + a[2] * c02;
  if (!(det > 0.0)) return false;
  const double c11 = a[0] * a[5] - a[2] * a[2], c12 = a[1] * a[2] - a[0] * a[4], c22 = a[0] * a[3] - a[1] * a[1];
  d[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) / det;
  d[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) / det;
  d[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) / det;
  return true;
}

}  // namespace flock_slam::geometry
