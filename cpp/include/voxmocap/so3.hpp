// Rotation helpers for the twist body model (Sec. 5.1): hat map, exponential map, its left
// Jacobian and the logarithm, exact and smooth at theta = 0 and near pi.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>

namespace voxmocap::so3 {

// Eq. (3): hat(w) x = w × x.
inline Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d m;
  m << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return m;
}

// Coefficients of exp and of its left Jacobian as functions of t = |phi|:
//   a = sin t / t,  b = (1 - cos t) / t^2,  c = (t - sin t) / t^3.
// Below t = 1e-2 the closed forms lose digits (c by cancellation), so a Taylor series to t^6
// takes over; its truncation error there is < 1e-17 (Sophus SO3::expAndTheta does the same).
struct ExpCoefficients {
  double a, b, c;
};

inline ExpCoefficients exp_coefficients(double t) {
  if (t < 1e-2) {
    const double t2 = t * t, t4 = t2 * t2, t6 = t4 * t2;
    return {1.0 - t2 / 6.0 + t4 / 120.0 - t6 / 5040.0, 0.5 - t2 / 24.0 + t4 / 720.0 - t6 / 40320.0,
            1.0 / 6.0 - t2 / 120.0 + t4 / 5040.0 - t6 / 362880.0};
  }
  const double s = std::sin(t), h = std::sin(0.5 * t);
  return {s / t, 2.0 * h * h / (t * t), (t - s) / (t * t * t)};
}

// Eq. (7)/(9): rotation by |phi| about phi/|phi| (phi = omega * theta, omega need not be unit).
inline Eigen::Matrix3d exp(const Eigen::Vector3d& phi) {
  const ExpCoefficients k = exp_coefficients(phi.norm());
  const Eigen::Matrix3d P = hat(phi);
  return Eigen::Matrix3d::Identity() + k.a * P + k.b * P * P;
}

// Rotation about a UNIT axis: Rodrigues' formula is exact for every theta, no switch needed.
inline Eigen::Matrix3d exp_unit(const Eigen::Vector3d& omega, double theta) {
  const Eigen::Matrix3d W = hat(omega);
  const double h = std::sin(0.5 * theta);
  return Eigen::Matrix3d::Identity() + std::sin(theta) * W + 2.0 * h * h * W * W;
}

// Left Jacobian: exp(phi + d) = exp(J_l(phi) d) exp(phi) to first order. It is an entire
// function of phi (smooth through pi), used for the d p / d omega0, d theta0 of Eq. (17)-(18).
inline Eigen::Matrix3d left_jacobian(const Eigen::Vector3d& phi) {
  const ExpCoefficients k = exp_coefficients(phi.norm());
  const Eigen::Matrix3d P = hat(phi);
  return Eigen::Matrix3d::Identity() + k.b * P + k.c * P * P;
}

// Rotation vector phi (|phi| in [0, pi]) with exp(phi) = R. Goes through the quaternion
// (Shepperd's method inside Eigen), which stays well conditioned near pi where the
// trace-based formula breaks down; near 0 the ratio angle/sin(angle/2) is expanded.
inline Eigen::Vector3d log(const Eigen::Matrix3d& R) {
  Eigen::Quaterniond q(R);
  q.normalize();
  if (q.w() < 0.0) q.coeffs() = -q.coeffs();
  const Eigen::Vector3d v = q.vec();
  const double s = v.norm();
  if (s < 1e-8) return (2.0 / q.w()) * v;  // angle/s = 2/w (1 + O(s^2))
  return (2.0 * std::atan2(s, q.w()) / s) * v;
}

}  // namespace voxmocap::so3
