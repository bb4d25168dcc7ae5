// Orientations of a device for synthetic data (Eigen only, no magcal library): attitudes from
// Z-Y-X Euler angles in the NED frame, what a still device senses, and fixed sets of directions.
//
// NED: x north, y east, z down; body x forward, y right, z down. A field of inclination (dip) I
// is F (cos I, 0, sin I) in the world; a still device senses the specific force (0, 0, -g).
#pragma once

#include <Eigen/Geometry>
#include <cmath>
#include <vector>

namespace magcal::test {

/// World-from-body rotation of a device at yaw psi, pitch theta and roll phi (radians, Z-Y-X
/// Euler angles): R = Rz(psi) Ry(theta) Rx(phi); a world vector v is R^T v in the body frame.
inline Eigen::Matrix3d r_world_body(double psi, double theta, double phi) {
  return (Eigen::AngleAxisd(psi, Eigen::Vector3d::UnitZ()) *
          Eigen::AngleAxisd(theta, Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(phi, Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

/// What a still device senses in its body frame: the magnetic field m and the specific force f.
struct StillPose {
  Eigen::Vector3d m, f;
};

/// A still device at yaw, pitch and roll (degrees) in a field of strength `field` and inclination
/// dip_deg, under gravity g.
inline StillPose still_pose(double yaw_deg, double pitch_deg, double roll_deg, double dip_deg,
                            double field = 50.0, double g = 9.80665) {
  constexpr double kDeg = M_PI / 180.0;
  const Eigen::Matrix3d r = r_world_body(yaw_deg * kDeg, pitch_deg * kDeg, roll_deg * kDeg);
  const Eigen::Vector3d field_ned =
      field * Eigen::Vector3d(std::cos(dip_deg * kDeg), 0.0, std::sin(dip_deg * kDeg));
  const Eigen::Vector3d specific_force_ned(0.0, 0.0, -g);  // still: minus gravity
  return {r.transpose() * field_ned, r.transpose() * specific_force_ned};
}

/// N unit vectors on a Fibonacci lattice (z from near +1 down to near -1, golden-angle steps in
/// azimuth): as uniform on the sphere as N points get, so that sums over them equal the sphere's
/// integrals to about 1 / N.
inline std::vector<Eigen::Vector3d> fibonacci_directions(int n) {
  std::vector<Eigen::Vector3d> d;
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < n; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / n;
    const double r = std::sqrt(1.0 - z * z);
    d.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return d;
}

/// N points evenly spaced on the circle of radius r about `centre` in the plane z = centre.z():
/// the field seen by a level device that only turns about its vertical axis (planar data).
inline std::vector<Eigen::Vector3d> horizontal_circle(const Eigen::Vector3d& centre, double r,
                                                      int n) {
  std::vector<Eigen::Vector3d> points;
  for (int i = 0; i < n; ++i) {
    const double t = 2 * M_PI * i / n;
    points.emplace_back(centre.x() + r * std::cos(t), centre.y() + r * std::sin(t), centre.z());
  }
  return points;
}

}  // namespace magcal::test
