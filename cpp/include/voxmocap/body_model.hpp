// Twist-based articulated body model (Sec. 5): the skeleton as a table of data, a constant
// Model built from it and the body dimensions, and a preallocated Data workspace that the
// kinematics (Eq. 6-13) and the analytic Jacobians (Eq. 17-21) write into.
//
// Frames. Torso frame: origin at the torso centroid, x forward, y to the person's left, z up.
// Reference configuration (all theta = 0): arms straight out to the sides (left along +y,
// right along -y), legs hanging straight (-z), head up (+z). World point of a point on part k:
//   p_world = M0 * exp(xi_a1 theta_a1) ... exp(xi_am theta_am) * p_torso(0)       (Eq. 10-12)
// where a1..am are the axes of the chain from the torso to part k and M0 = [R0 t0; 0 1].
//
// State, Eq. (15): x = [t0 (3), omega0 (3), theta0, theta1 .. theta_n], R0 = exp(theta0 omega0)
// (Eq. 9, omega0 need not be unit: Eq. 9 is exactly the rotation vector theta0 * omega0).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "voxmocap/types.hpp"

namespace voxmocap::body {

// ---------------------------------------------------------------------------------------------
// The skeleton table: everything that defines a skeleton variant, as data.
// ---------------------------------------------------------------------------------------------

// A rigid part. Its proximal joint connects it to `parent`; in the reference configuration its
// long axis points along `direction` (away from the parent joint). Its local frame has the
// origin at the centroid, z = direction, x = local_x, y = z × x.
struct PartSpec {
  std::string name;
  int parent;  // -1 for the root (torso)
  int joint;   // proximal joint (index into joints), -1 for the root
  Eigen::Vector3d direction;
  Eigen::Vector3d local_x;
};

// A joint's reference position in the torso frame, a linear function of the dimensions:
//   q = q(proximal joint of parent, or the torso centroid) + torso_coeff ⊙ lambda0
//       + along_parent * length(parent) * direction(parent)
// lambda0 = half the torso's (depth, width, length). E.g. the hip at [0, d_H λ0^(1), -λ0^(2)].
// `mirror` is the joint's left/right counterpart (itself on the midline), used by orientation -1.
struct JointSpec {
  std::string name;
  int parent_part;
  Eigen::Vector3d torso_coeff;
  double along_parent;
  int mirror;
};

// One rotation axis (omega_i, q_i of Fig. 3): unit vector `omega` through the joint's reference
// position. Axes of one joint are applied in table order, closest to the torso first.
// Limits are for orientation = +1 (torso y axis to the person's left), in degrees.
struct AxisSpec {
  std::string name;  // anatomical name of theta_i
  int joint;
  Eigen::Vector3d omega;
  double lower_deg, upper_deg;
  std::string group;  // process-noise group (neck, shoulder, elbow, hip, knee)
};

enum class PointKind { Centroid, Joint, DistalEnd };

// A measurement point (Table 2): a part's centroid, a joint (carried by `part`, the joint's
// parent), or the distal end of a part (fingertips, feet).
struct PointSpec {
  std::string name;
  int part;
  PointKind kind;
  int joint;  // for PointKind::Joint
};

struct SkeletonTable {
  std::vector<PartSpec> parts;  // parents before children
  std::vector<JointSpec> joints;
  std::vector<AxisSpec> axes;  // theta_1 .. theta_n in state order
  std::vector<PointSpec> points;
};

// The 10-part, 16-axis, 23-point skeleton of the paper (Fig. 3, Tables 1-2); see body_model.cpp.
const SkeletonTable& mikic_skeleton();

// Body dimensions, full sizes in mm. Torso: (depth x, width y, length z); every other part a
// length along its long axis and one radius (its two smaller dimensions, Sec. 5.2).
struct Dimensions {
  Eigen::Vector3d torso_size{210.0, 350.0, 525.0};
  std::vector<double> length;  // per part (index 0 = torso: its z size)
  std::vector<double> radius;  // per part (index 0 = torso: mean of depth and width / 2)
};

// Sensible adult proportions for a standing height (mm), for the table's 10 parts.
Dimensions default_dimensions(double height_mm = 1750.0);

// ---------------------------------------------------------------------------------------------
// Model: constant while tracking (dimensions, reference axes, limits). Data: workspace.
// ---------------------------------------------------------------------------------------------

class Model {
 public:
  // orientation = +1: torso y axis points to the person's left; -1: to the right (Sec. 7.3).
  // With -1 the torso frame is the +1 frame turned 180° about z (x backward), so the model's
  // left chains fit the person's right limbs. A pose with angles theta (orientation +1) is then
  // represented by theta'_a = s_a theta_{a*}, a* the mirror axis and s_a = omega_a ·
  // Rz(pi)^T omega_{a*} = ±1 (limb axes along y or z and midline axes along x or y flip). The
  // limits follow: [lo, hi] of a*, negated and swapped where s_a = -1; the knee's [0, 150°]
  // becomes [-150°, 0].
  Model(const SkeletonTable& table, const Dimensions& dims, int orientation = +1);

  int n_parts() const { return static_cast<int>(table_.parts.size()); }
  int n_joints() const { return static_cast<int>(table_.joints.size()); }
  int n_axes() const { return static_cast<int>(table_.axes.size()); }
  int n_points() const { return static_cast<int>(table_.points.size()); }
  int state_size() const { return 7 + n_axes(); }        // Eq. (15)
  int error_state_size() const { return 6 + n_axes(); }  // [t0, delta phi (world), theta]
  int orientation() const { return orientation_; }

  const SkeletonTable& table() const { return table_; }
  const Dimensions& dimensions() const { return dims_; }

  // Reference configuration, torso frame.
  const std::vector<Eigen::Vector3d>& joint_positions() const { return joint_ref_; }
  const std::vector<Eigen::Vector3d>& axis_omega() const { return axis_omega_; }
  const std::vector<Eigen::Vector3d>& axis_point() const { return axis_q_; }
  const std::vector<Eigen::Vector3d>& point_reference() const { return point_ref_; }
  // T_torso_part(0): part local frame in the torso frame, reference configuration.
  const std::vector<Eigen::Matrix4d>& part_reference() const { return part_ref_; }

  // Joint limits in radians for this orientation, per axis.
  const Eigen::VectorXd& lower() const { return lower_; }
  const Eigen::VectorXd& upper() const { return upper_; }

  // Axes that move points of part k (the chain from the torso), in product order.
  const std::vector<int>& part_chain(int k) const { return part_chain_[static_cast<size_t>(k)]; }
  // Sec. 7.3 correspondence between the two orientations: axis a of one is s_a times axis a*.
  int mirror_axis(int a) const { return mirror_axis_[static_cast<size_t>(a)]; }
  int mirror_sign(int a) const { return mirror_sign_[static_cast<size_t>(a)]; }
  // Axes of joint j in product order.
  const std::vector<int>& joint_axes(int j) const { return joint_axes_[static_cast<size_t>(j)]; }
  int point_part(int i) const { return table_.points[static_cast<size_t>(i)].part; }

  // Model with the same table and dimensions and the other limit assignment.
  Model with_orientation(int orientation) const { return Model(table_, dims_, orientation); }

 private:
  SkeletonTable table_;
  Dimensions dims_;
  int orientation_;
  std::vector<Eigen::Vector3d> joint_ref_, axis_omega_, axis_q_, point_ref_;
  std::vector<Eigen::Matrix4d> part_ref_;
  std::vector<std::vector<int>> part_chain_;
  std::vector<std::vector<int>> joint_axes_;
  std::vector<int> mirror_axis_, mirror_sign_;
  Eigen::VectorXd lower_, upper_;
};

// Workspace for one Model; sized once at construction, reused for every evaluation.
struct Data {
  explicit Data(const Model& model);

  Eigen::Matrix3d R0;
  Eigen::Vector3d t0;
  Eigen::Vector3d phi0;  // theta0 * omega0 (the rotation vector of R0)
  // Per part: the product M0 * prod exp(xi theta) of its chain (maps reference torso-frame
  // coordinates to world), as rotation and translation.
  std::vector<Eigen::Matrix3d> chain_R;
  std::vector<Eigen::Vector3d> chain_t;
  // Per axis: its current direction and a point on it, world frame (the spatial twist).
  std::vector<Eigen::Vector3d> axis_omega_world, axis_point_world;
  RowMatrixX3d points;  // n_points x 3, world, mm
};

// Eq. (6)-(13): fills data (chains, world axes, points) for the state x (size state_size()).
void forward_kinematics(const Model& model, Data& data, const Eigen::Ref<const Eigen::VectorXd>& x);
// Same, with the torso rotation given as a matrix (the filter keeps R0 on SO(3)).
void forward_kinematics(const Model& model, Data& data, const Eigen::Matrix3d& R0,
                        const Eigen::Vector3d& t0, const Eigen::Ref<const Eigen::VectorXd>& theta);

// Eq. (17)-(21): d points / d x, (3 n_points) x state_size(), after forward_kinematics(x).
void jacobian_state(const Model& model, const Data& data,
                    const Eigen::Ref<const Eigen::VectorXd>& x,
                    Eigen::Ref<RowMatrixXd> J_points_state);
// d points / d [t0, delta phi, theta], (3 n_points) x error_state_size(), for the world-frame
// rotation perturbation R0 <- exp(delta phi) R0 (what the filter estimates).
void jacobian_error_state(const Model& model, const Data& data,
                          Eigen::Ref<RowMatrixXd> J_points_error);

// World pose of part k's local frame (origin at its centroid, z along its long axis).
Eigen::Matrix4d part_pose(const Model& model, const Data& data, int k);

// Throws std::invalid_argument unless x has state_size() finite entries.
void check_state(const Model& model, const Eigen::Ref<const Eigen::VectorXd>& x);

}  // namespace voxmocap::body
