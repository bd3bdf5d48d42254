// Twist-based body model (Sec. 5.2): the skeleton table, Model construction, kinematics and
// analytic Jacobians.
#include "voxmocap/body_model.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "voxmocap/so3.hpp"

namespace voxmocap::body {

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

Eigen::Vector3d v3(double x, double y, double z) { return Eigen::Vector3d(x, y, z); }

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

}  // namespace

// ---------------------------------------------------------------------------------------------
// THE SKELETON (Fig. 3, whose table of axes is not in the text; derived from Sec. 5).
//
// Torso frame: x forward, y to the person's left, z up; lambda0 = (depth, width, length) / 2.
// Joint positions (reference configuration, torso frame):
//   neck       [0, 0, λ0z]                        top centre of the torso
//   shoulder   [0, ±d_S λ0y, d_Sz λ0z], d_S = 1, d_Sz = 0.9   at the torso's side, just below the
//   top hip        [0, ±d_H λ0y, -λ0z],     d_H = 0.5            (Sec. 5.2's example form)
//   elbow/knee the distal end of the upper arm / thigh
// Axes: positive angles are the anatomical flexion directions. Right-side axes are the mirror
// images of the left ones: omega_R = (-wx, wy, -wz) (an axial vector under y -> -y), so the same
// angle value means the same movement on either side.
//   theta  name                  omega (L / R)       range (deg, orientation +1)
//   1      neck_flexion           (0, 1, 0)           [-60, 70]   + nods the head forward
//   2      neck_lateral           (-1, 0, 0)          [-45, 45]   + tilts the head to the left
//   3/4    shoulder_abduction     (1,0,0)/(-1,0,0)    [-120, 150] + raises the arm; arm at the side
//   = -90 5/6    shoulder_flexion       (0,0,-1)/(0,0,1)    [-60, 135]  + swings the arm forward
//   7/8    shoulder_rotation      (0, 1, 0)           [-90, 90]   + internal rotation of the
//   humerus 9/10   elbow_flexion          (0,0,-1)/(0,0,1)    [0, 150]    + bends the forearm
//   forward (twist 0) 11/12  hip_flexion            (0, -1, 0)          [-30, 120]  + swings the
//   thigh forward 13/14  hip_abduction          (1,0,0)/(-1,0,0)    [-30, 50]   + moves the leg
//   outward 15/16  knee_flexion           (0, 1, 0)           [0, 150]    + bends the calf backward
// The shoulder is x (fixed in the torso), then z, then the arm's own y axis: its gimbal lock is
// with the arm pointing straight forward or back (theta5 = ±90°), not at the common arm-down pose.
// The head's rotation about its own long axis moves no measured point and is not modelled.
// ---------------------------------------------------------------------------------------------
const SkeletonTable& mikic_skeleton() {
  static const SkeletonTable table = [] {
    SkeletonTable t;
    const Eigen::Vector3d X = v3(1, 0, 0), Y = v3(0, 1, 0), Z = v3(0, 0, 1);
    // name, parent, proximal joint, direction, local x
    t.parts = {
        {"torso", -1, -1, Z, X},      {"head", 0, 0, Z, X},         {"upper_arm_l", 0, 1, Y, X},
        {"upper_arm_r", 0, 2, -Y, X}, {"thigh_l", 0, 3, -Z, X},     {"thigh_r", 0, 4, -Z, X},
        {"lower_arm_l", 2, 5, Y, X},  {"lower_arm_r", 3, 6, -Y, X}, {"calf_l", 4, 7, -Z, X},
        {"calf_r", 5, 8, -Z, X},
    };
    const double dS = 1.0, dSz = 0.9, dH = 0.5;
    // name, parent part, coefficients on lambda0, fraction of the parent's length, mirror joint
    t.joints = {
        {"neck", 0, v3(0, 0, 1), 0.0, 0},           {"shoulder_l", 0, v3(0, dS, dSz), 0.0, 2},
        {"shoulder_r", 0, v3(0, -dS, dSz), 0.0, 1}, {"hip_l", 0, v3(0, dH, -1), 0.0, 4},
        {"hip_r", 0, v3(0, -dH, -1), 0.0, 3},       {"elbow_l", 2, v3(0, 0, 0), 1.0, 6},
        {"elbow_r", 3, v3(0, 0, 0), 1.0, 5},        {"knee_l", 4, v3(0, 0, 0), 1.0, 8},
        {"knee_r", 5, v3(0, 0, 0), 1.0, 7},
    };
    // theta_i, i = 1..16 (Table 1 numbering): name, joint, omega, lower, upper (deg), group
    t.axes = {
        {"neck_flexion", 0, Y, -60, 70, "neck"},
        {"neck_lateral", 0, -X, -45, 45, "neck"},
        {"shoulder_abduction_l", 1, X, -120, 150, "shoulder"},
        {"shoulder_abduction_r", 2, -X, -120, 150, "shoulder"},
        {"shoulder_flexion_l", 1, -Z, -60, 135, "shoulder"},
        {"shoulder_flexion_r", 2, Z, -60, 135, "shoulder"},
        {"shoulder_rotation_l", 1, Y, -90, 90, "shoulder"},
        {"shoulder_rotation_r", 2, Y, -90, 90, "shoulder"},
        {"elbow_flexion_l", 5, -Z, 0, 150, "elbow"},
        {"elbow_flexion_r", 6, Z, 0, 150, "elbow"},
        {"hip_flexion_l", 3, -Y, -30, 120, "hip"},
        {"hip_flexion_r", 4, -Y, -30, 120, "hip"},
        {"hip_abduction_l", 3, X, -30, 50, "hip"},
        {"hip_abduction_r", 4, -X, -30, 50, "hip"},
        {"knee_flexion_l", 7, Y, 0, 150, "knee"},
        {"knee_flexion_r", 8, Y, 0, 150, "knee"},
    };
    using K = PointKind;
    // Table 2, p0 .. p22
    t.points = {
        {"torso", 0, K::Centroid, -1},
        {"head", 1, K::Centroid, -1},
        {"upper_arm_l", 2, K::Centroid, -1},
        {"upper_arm_r", 3, K::Centroid, -1},
        {"thigh_l", 4, K::Centroid, -1},
        {"thigh_r", 5, K::Centroid, -1},
        {"lower_arm_l", 6, K::Centroid, -1},
        {"lower_arm_r", 7, K::Centroid, -1},
        {"calf_l", 8, K::Centroid, -1},
        {"calf_r", 9, K::Centroid, -1},
        {"neck", 0, K::Joint, 0},
        {"shoulder_l", 0, K::Joint, 1},
        {"shoulder_r", 0, K::Joint, 2},
        {"hip_l", 0, K::Joint, 3},
        {"hip_r", 0, K::Joint, 4},
        {"elbow_l", 2, K::Joint, 5},
        {"elbow_r", 3, K::Joint, 6},
        {"fingertips_l", 6, K::DistalEnd, -1},
        {"fingertips_r", 7, K::DistalEnd, -1},
        {"knee_l", 4, K::Joint, 7},
        {"knee_r", 5, K::Joint, 8},
        {"foot_l", 8, K::DistalEnd, -1},
        {"foot_r", 9, K::DistalEnd, -1},
    };
    return t;
  }();
  return table;
}

// Adult proportions of standing height H (anthropometric tables, rounded): torso (hip joint to
// the base of the neck) 0.30 H, head with neck 0.16 H, thigh 0.245 H, calf to the sole 0.295 H
// (these four stack to H); upper arm 0.175 H, forearm with hand 0.235 H (arm span ~ H).
Dimensions default_dimensions(double height_mm) {
  if (!(height_mm > 0.0) || !std::isfinite(height_mm)) {
    std::ostringstream m;
    m << "height_mm: expected a positive finite height, got " << height_mm;
    fail(m.str());
  }
  const double H = height_mm;
  Dimensions d;
  d.torso_size = v3(0.12 * H, 0.20 * H, 0.30 * H);
  // torso, head, upper arm L/R, thigh L/R, lower arm L/R, calf L/R
  const double len[] = {0.30, 0.16, 0.175, 0.175, 0.245, 0.245, 0.235, 0.235, 0.295, 0.295};
  const double rad[] = {0.08, 0.055, 0.026, 0.026, 0.043, 0.043, 0.02, 0.02, 0.03, 0.03};
  for (int k = 0; k < 10; ++k) {
    d.length.push_back(len[k] * H);
    d.radius.push_back(rad[k] * H);
  }
  return d;
}

// ---------------------------------------------------------------------------------------------

Model::Model(const SkeletonTable& table, const Dimensions& dims, int orientation)
    : table_(table), dims_(dims), orientation_(orientation) {
  if (orientation != 1 && orientation != -1) {
    std::ostringstream m;
    m << "orientation: expected +1 or -1, got " << orientation;
    fail(m.str());
  }
  const int np = n_parts(), nj = n_joints(), na = n_axes();
  if (np < 1 || table_.parts[0].parent != -1) fail("skeleton: part 0 must be the root (parent -1)");
  if (static_cast<int>(dims_.length.size()) != np || static_cast<int>(dims_.radius.size()) != np) {
    std::ostringstream m;
    m << "dimensions: expected " << np << " lengths and radii, got " << dims_.length.size()
      << " and " << dims_.radius.size();
    fail(m.str());
  }
  for (int a = 0; a < 3; ++a)
    if (!(dims_.torso_size[a] > 0.0) || !std::isfinite(dims_.torso_size[a]))
      fail("dimensions: torso depth, width and length must be positive and finite");
  dims_.length[0] = dims_.torso_size.z();
  for (int k = 1; k < np; ++k) {
    const double L = dims_.length[static_cast<size_t>(k)], r = dims_.radius[static_cast<size_t>(k)];
    if (!(L > 0.0) || !(r > 0.0) || !std::isfinite(L) || !std::isfinite(r)) {
      std::ostringstream m;
      m << "dimensions: part '" << table_.parts[static_cast<size_t>(k)].name
        << "' needs a positive finite length and radius, got " << L << ", " << r;
      fail(m.str());
    }
  }
  const Eigen::Vector3d lambda0 = 0.5 * dims_.torso_size;

  // Joints: reference positions, in table order (parents' joints come first).
  auto part_base = [&](int p) -> Eigen::Vector3d {
    const int j = table_.parts[static_cast<size_t>(p)].joint;
    return j < 0 ? Eigen::Vector3d::Zero() : joint_ref_[static_cast<size_t>(j)];
  };
  joint_axes_.assign(static_cast<size_t>(nj), {});
  for (int j = 0; j < nj; ++j) {
    const JointSpec& s = table_.joints[static_cast<size_t>(j)];
    if (s.parent_part < 0 || s.parent_part >= np)
      fail("skeleton: joint '" + s.name + "' has no valid parent");
    const PartSpec& parent = table_.parts[static_cast<size_t>(s.parent_part)];
    if (parent.joint >= j)
      fail("skeleton: joint '" + s.name + "' listed before its parent's joint");
    joint_ref_.push_back(part_base(s.parent_part) + s.torso_coeff.cwiseProduct(lambda0) +
                         s.along_parent * dims_.length[static_cast<size_t>(s.parent_part)] *
                             parent.direction);
  }

  // Axes: directions, points (the joint), limits for this orientation.
  lower_.resize(na);
  upper_.resize(na);
  for (int a = 0; a < na; ++a) {
    const AxisSpec& s = table_.axes[static_cast<size_t>(a)];
    if (s.joint < 0 || s.joint >= nj) fail("skeleton: axis '" + s.name + "' has no valid joint");
    if (std::abs(s.omega.norm() - 1.0) > 1e-12)
      fail("skeleton: axis '" + s.name + "' is not a unit vector");
    if (!(s.lower_deg <= s.upper_deg)) fail("skeleton: axis '" + s.name + "' has lower > upper");
    joint_axes_[static_cast<size_t>(s.joint)].push_back(a);
    axis_omega_.push_back(s.omega);
    axis_q_.push_back(joint_ref_[static_cast<size_t>(s.joint)]);
  }
  // Sec. 7.3 correspondence (see the header): mirror axis a* (same place in the mirror joint)
  // and the sign s_a relating the angles; limits for orientation -1 are s_a [lo*, hi*].
  const Eigen::Matrix3d Rz_pi = Eigen::Vector3d(-1.0, -1.0, 1.0).asDiagonal();
  for (int a = 0; a < na; ++a) {
    const AxisSpec& s = table_.axes[static_cast<size_t>(a)];
    const int jm = table_.joints[static_cast<size_t>(s.joint)].mirror;
    if (jm < 0 || jm >= nj || table_.joints[static_cast<size_t>(jm)].mirror != s.joint)
      fail("skeleton: joint of axis '" + s.name + "' has no consistent mirror joint");
    const auto& own = joint_axes_[static_cast<size_t>(s.joint)];
    const auto& other = joint_axes_[static_cast<size_t>(jm)];
    if (own.size() != other.size())
      fail("skeleton: mirror joints of axis '" + s.name + "' differ in axes");
    const size_t slot = static_cast<size_t>(std::find(own.begin(), own.end(), a) - own.begin());
    const int am = other[slot];
    const double sign = s.omega.dot(Rz_pi.transpose() * table_.axes[static_cast<size_t>(am)].omega);
    if (std::abs(std::abs(sign) - 1.0) > 1e-12)
      fail("skeleton: axis '" + s.name +
           "' and its mirror are not related by the 180° turn about z");
    mirror_axis_.push_back(am);
    mirror_sign_.push_back(sign > 0 ? 1 : -1);
  }
  for (int a = 0; a < na; ++a) {
    const AxisSpec& src = table_.axes[static_cast<size_t>(
        orientation_ == 1 ? a : mirror_axis_[static_cast<size_t>(a)])];
    double lo = src.lower_deg * kDeg, hi = src.upper_deg * kDeg;
    if (orientation_ == -1 && mirror_sign_[static_cast<size_t>(a)] < 0) {
      const double l = lo;
      lo = -hi;
      hi = -l;
    }
    lower_[a] = lo;
    upper_[a] = hi;
  }

  // Parts: reference frames and chains of axes.
  part_chain_.assign(static_cast<size_t>(np), {});
  part_ref_.assign(static_cast<size_t>(np), Eigen::Matrix4d::Identity());
  for (int k = 1; k < np; ++k) {
    const PartSpec& s = table_.parts[static_cast<size_t>(k)];
    if (s.parent < 0 || s.parent >= k)
      fail("skeleton: part '" + s.name + "' must follow its parent");
    if (s.joint < 0 || s.joint >= nj ||
        table_.joints[static_cast<size_t>(s.joint)].parent_part != s.parent)
      fail("skeleton: part '" + s.name + "' has a proximal joint on another parent");
    if (std::abs(s.direction.norm() - 1.0) > 1e-12 ||
        std::abs(s.direction.dot(s.local_x)) > 1e-12 || std::abs(s.local_x.norm() - 1.0) > 1e-12)
      fail("skeleton: part '" + s.name + "' needs unit, orthogonal direction and local_x");
    auto& chain = part_chain_[static_cast<size_t>(k)];
    chain = part_chain_[static_cast<size_t>(s.parent)];
    for (int a : joint_axes_[static_cast<size_t>(s.joint)]) chain.push_back(a);
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T.block<3, 1>(0, 0) = s.local_x;
    T.block<3, 1>(0, 1) = s.direction.cross(s.local_x);
    T.block<3, 1>(0, 2) = s.direction;
    T.block<3, 1>(0, 3) = joint_ref_[static_cast<size_t>(s.joint)] +
                          0.5 * dims_.length[static_cast<size_t>(k)] * s.direction;
    part_ref_[static_cast<size_t>(k)] = T;
  }

  // Measurement points (Table 2) in the reference configuration.
  for (const PointSpec& s : table_.points) {
    if (s.part < 0 || s.part >= np) fail("skeleton: point '" + s.name + "' has no valid part");
    const PartSpec& part = table_.parts[static_cast<size_t>(s.part)];
    switch (s.kind) {
      case PointKind::Centroid:
        point_ref_.push_back(part_ref_[static_cast<size_t>(s.part)].block<3, 1>(0, 3));
        break;
      case PointKind::Joint:
        if (s.joint < 0 || s.joint >= nj ||
            table_.joints[static_cast<size_t>(s.joint)].parent_part != s.part)
          fail("skeleton: point '" + s.name +
               "' must be a joint carried by its part (the joint's parent)");
        point_ref_.push_back(joint_ref_[static_cast<size_t>(s.joint)]);
        break;
      case PointKind::DistalEnd:
        if (s.part == 0) fail("skeleton: point '" + s.name + "': the root has no distal end");
        point_ref_.push_back(joint_ref_[static_cast<size_t>(part.joint)] +
                             dims_.length[static_cast<size_t>(s.part)] * part.direction);
        break;
    }
  }
}

Data::Data(const Model& model)
    : R0(Eigen::Matrix3d::Identity()),
      t0(Eigen::Vector3d::Zero()),
      phi0(Eigen::Vector3d::Zero()),
      chain_R(static_cast<size_t>(model.n_parts()), Eigen::Matrix3d::Identity()),
      chain_t(static_cast<size_t>(model.n_parts()), Eigen::Vector3d::Zero()),
      axis_omega_world(static_cast<size_t>(model.n_axes()), Eigen::Vector3d::Zero()),
      axis_point_world(static_cast<size_t>(model.n_axes()), Eigen::Vector3d::Zero()),
      points(model.n_points(), 3) {}

void check_state(const Model& model, const Eigen::Ref<const Eigen::VectorXd>& x) {
  if (x.size() != model.state_size()) {
    std::ostringstream m;
    m << "state: expected shape (" << model.state_size() << ",), got (" << x.size() << ",)";
    fail(m.str());
  }
  if (!x.allFinite()) fail("state: contains NaN or infinite values");
}

void forward_kinematics(const Model& model, Data& data, const Eigen::Matrix3d& R0,
                        const Eigen::Vector3d& t0, const Eigen::Ref<const Eigen::VectorXd>& theta) {
  const auto& parts = model.table().parts;
  const auto& omega = model.axis_omega();
  const auto& q = model.axis_point();
  data.R0 = R0;
  data.t0 = t0;
  data.chain_R[0] = R0;  // Eq. (11): M0
  data.chain_t[0] = t0;
  for (int k = 1; k < model.n_parts(); ++k) {
    const auto uk = static_cast<size_t>(k);
    Eigen::Matrix3d R = data.chain_R[static_cast<size_t>(parts[uk].parent)];
    Eigen::Vector3d t = data.chain_t[static_cast<size_t>(parts[uk].parent)];
    for (int a : model.joint_axes(parts[uk].joint)) {
      const auto ua = static_cast<size_t>(a);
      // The axis in world coordinates before its own rotation (which leaves it in place).
      data.axis_omega_world[ua] = R * omega[ua];
      data.axis_point_world[ua] = R * q[ua] + t;
      // Eq. (6): exp(xi theta) = [R_a, (I - R_a) q] for a pure rotation about (omega, q).
      const Eigen::Matrix3d Ra = so3::exp_unit(omega[ua], theta[a]);
      t += R * (q[ua] - Ra * q[ua]);
      R = R * Ra;
    }
    data.chain_R[uk] = R;
    data.chain_t[uk] = t;
  }
  // Eq. (13): p_world = chain(part) * p(0).
  const auto& pref = model.point_reference();
  for (int i = 0; i < model.n_points(); ++i) {
    const auto part = static_cast<size_t>(model.point_part(i));
    data.points.row(i) =
        (data.chain_R[part] * pref[static_cast<size_t>(i)] + data.chain_t[part]).transpose();
  }
}

void forward_kinematics(const Model& model, Data& data,
                        const Eigen::Ref<const Eigen::VectorXd>& x) {
  check_state(model, x);
  const Eigen::Vector3d phi = x[6] * x.segment<3>(3);  // Eq. (9): R0 = exp(theta0 omega0)
  forward_kinematics(model, data, so3::exp(phi), x.head<3>(), x.tail(model.n_axes()));
  data.phi0 = phi;
}

namespace {

// Columns common to both Jacobians: translation (identity) and the joint axes, whose spatial
// twist gives d p / d theta_a = omega_world x (p - q_world) (Eq. 19-21 in closed form).
void fill_translation_and_axes(const Model& model, const Data& data, Eigen::Ref<RowMatrixXd> J,
                               int first_axis_col) {
  J.setZero();
  for (int i = 0; i < model.n_points(); ++i) {
    const Eigen::Vector3d p = data.points.row(i).transpose();
    J.block<3, 3>(3 * i, 0).setIdentity();
    for (int a : model.part_chain(model.point_part(i))) {
      const auto ua = static_cast<size_t>(a);
      J.block<3, 1>(3 * i, first_axis_col + a) =
          data.axis_omega_world[ua].cross(p - data.axis_point_world[ua]);
    }
  }
}

void check_jacobian_shape(const Model& model, const Eigen::Ref<RowMatrixXd>& J, int cols) {
  if (J.rows() != 3 * model.n_points() || J.cols() != cols) {
    std::ostringstream m;
    m << "jacobian: expected shape (" << 3 * model.n_points() << ", " << cols << "), got ("
      << J.rows() << ", " << J.cols() << ")";
    fail(m.str());
  }
}

}  // namespace

void jacobian_state(const Model& model, const Data& data,
                    const Eigen::Ref<const Eigen::VectorXd>& x, Eigen::Ref<RowMatrixXd> J) {
  check_state(model, x);
  check_jacobian_shape(model, J, model.state_size());
  fill_translation_and_axes(model, data, J, 7);
  // Eq. (17)-(18): R0 = exp(phi), phi = theta0 omega0; d(R0 v) = -hat(R0 v) J_l(phi) d phi, and
  // d phi = theta0 d omega0 + omega0 d theta0. J_l is smooth at 0 and through pi.
  const Eigen::Matrix3d Jl = so3::left_jacobian(data.phi0);
  const Eigen::Vector3d omega0 = x.segment<3>(3);
  const double theta0 = x[6];
  for (int i = 0; i < model.n_points(); ++i) {
    const Eigen::Vector3d r = data.points.row(i).transpose() - data.t0;  // = R0 p_torso
    const Eigen::Matrix3d J_p_phi = -so3::hat(r) * Jl;
    J.block<3, 3>(3 * i, 3) = theta0 * J_p_phi;
    J.block<3, 1>(3 * i, 6) = J_p_phi * omega0;
  }
}

void jacobian_error_state(const Model& model, const Data& data, Eigen::Ref<RowMatrixXd> J) {
  check_jacobian_shape(model, J, model.error_state_size());
  fill_translation_and_axes(model, data, J, 6);
  for (int i = 0; i < model.n_points(); ++i) {
    const Eigen::Vector3d r = data.points.row(i).transpose() - data.t0;
    J.block<3, 3>(3 * i, 3) = -so3::hat(r);  // exp(d phi) R0: d p = d phi x (p - t0)
  }
}

Eigen::Matrix4d part_pose(const Model& model, const Data& data, int k) {
  if (k < 0 || k >= model.n_parts()) {
    std::ostringstream m;
    m << "part_index: expected 0.." << model.n_parts() - 1 << ", got " << k;
    fail(m.str());
  }
  const auto uk = static_cast<size_t>(k);
  Eigen::Matrix4d G = Eigen::Matrix4d::Identity();
  G.topLeftCorner<3, 3>() = data.chain_R[uk];
  G.topRightCorner<3, 1>() = data.chain_t[uk];
  return G * model.part_reference()[uk];
}

}  // namespace voxmocap::body
