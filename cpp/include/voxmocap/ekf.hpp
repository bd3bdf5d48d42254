// Iterated extended Kalman filter of Sec. 6.1: identity state transition, the 23 measurement
// points of Table 2 as measurements (Eq. 16), several iterations per frame with the measurement
// Jacobian recomputed at every iterate, joint limits enforced in every iteration.
//
// Orientation. The paper's state carries the torso rotation as four numbers (omega0, theta0)
// for three degrees of freedom: scaling omega0 by k and theta0 by 1/k leaves R0 unchanged, so a
// 23x23 covariance over them is singular along that direction and omega0 is undefined at
// theta0 = 0. The filter therefore keeps R0 itself on SO(3) and estimates a 3-vector error
// state delta phi (R0 <- exp(delta phi) R0, world frame): its covariance is 22x22 and regular
// everywhere, no normalisation step is needed, and outputs are converted back to the paper's
// (omega0 unit, theta0 in [0, pi]) only when the state is read.
//
// Update. Each iteration is a Gauss-Newton step on the MAP cost
//   c(x) = |z - h(x)|^2_{R^-1} + |x (-) x_prior|^2_{P^-1}
// which is exactly the iterated EKF's relinearisation (Bell & Cathey 1993), solved in
// information form: (P^-1 + H^T R^-1 H) is 22x22 (a Cholesky of 22x22 instead of the 69x69
// innovation covariance). If a step raises c (a far prediction, a step into a joint limit),
// Levenberg-Marquardt damping shortens it until c decreases (max_damping_steps = 0 gives the
// plain IEKF). Joints at a limit whose step points outwards are held there (active set).
// The posterior covariance is (P^-1 + H^T R^-1 H)^-1 at the final iterate, computed from its
// Cholesky factor: symmetric positive definite by construction, the information-form
// equivalent of the Joseph update.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <vector>

#include "voxmocap/body_model.hpp"
#include "voxmocap/types.hpp"

namespace voxmocap::body {

using ArrayXb = Eigen::Array<bool, Eigen::Dynamic, 1>;

struct FilterConfig {
  Eigen::VectorXd process_std;      // (error_state_size,) std added per predict(): mm, rad
  Eigen::VectorXd measurement_std;  // (n_points,) default per-point std, mm
  int max_iterations = 10;
  double tolerance_angle = 1e-5;        // rad: converged when every angle step is smaller ...
  double tolerance_translation = 1e-2;  // mm: ... and every translation step too
  double gate_chi2 = 16.27;   // per-point squared Mahalanobis gate (chi2, 3 dof, 99.9%); <= 0: off
  int max_damping_steps = 8;  // Levenberg-Marquardt retries when a step raises the MAP cost;
                              // 0 = plain IEKF steps
  bool finite_difference_jacobian = false;  // central differences instead of Eq. (17)-(21)
};

// Defaults: 20 mm per point; per frame 40 mm translation, 0.1 rad torso rotation, and per
// angle group neck 0.1, shoulder 0.2, elbow 0.25, hip 0.2, knee 0.3 rad (walking at ~10 fps).
FilterConfig default_filter_config(const Model& model);

struct UpdateResult {
  Eigen::VectorXd state;    // posterior, paper parameters (Eq. 15)
  RowMatrixX3d innovation;  // z - h(prior), mm; NaN rows for invalid points
  RowMatrixX3d residual;    // z - h(posterior), mm; NaN rows for invalid points
  Eigen::VectorXd
      mahalanobis;   // per-point squared Mahalanobis distance at the prior (NaN: invalid)
  ArrayXb used;      // valid and inside the gate
  double nis = 0.0;  // innovation^T S^-1 innovation over the used points
  int nis_dof = 0;   // 3 x number of used points
  int iterations = 0;
  bool converged = false;
  double fit_error = 0.0;  // Sec. 7.3: sum of |z_j - h_j(x)| over valid points, mm
  double cost = 0.0;       // final MAP cost c(x)
};

class PoseFilter {
 public:
  PoseFilter(const Model& model, const FilterConfig& config);

  const Model& model() const { return model_; }
  const FilterConfig& config() const { return config_; }
  void set_config(const FilterConfig& config);
  // Sec. 7.3: switch the limit assignment; the state is clamped to the new limits.
  void set_orientation(int orientation);

  // state: paper parameters (clamped to the limits); P: error-state covariance (SPD).
  void reset(const Eigen::Ref<const Eigen::VectorXd>& state,
             const Eigen::Ref<const Eigen::MatrixXd>& P);
  // Identity transition (Sec. 6.1): P <- P + Q.
  void predict();
  // z: (n_points, 3) mm; valid: (n_points,); sigma: (n_points,) mm or empty for the defaults.
  // No heap allocation after construction. Throws std::invalid_argument on bad input.
  const UpdateResult& update(const Eigen::Ref<const RowMatrixX3d>& z,
                             const Eigen::Ref<const ArrayXb>& valid,
                             const Eigen::Ref<const Eigen::VectorXd>& sigma);
  const UpdateResult& last_result() const { return result_; }

  // Paper parameters of the current mean.
  void state(Eigen::Ref<Eigen::VectorXd> out) const;
  Eigen::VectorXd state() const;
  const Eigen::Matrix3d& rotation() const { return mean_.R; }
  const Eigen::MatrixXd& covariance() const { return P_; }  // error state [t0, dphi, theta]

 private:
  // Mean on SO(3) x R^(3+n): the iterate under evaluation.
  struct Mean {
    Eigen::Matrix3d R;
    Eigen::Vector3d t;
    Eigen::VectorXd theta;
  };
  // Kinematics of x into data; returns the MAP cost and leaves the prior error in e_.
  double evaluate_cost(const Mean& x, Data& data, const Eigen::Ref<const RowMatrixX3d>& z);
  // At mean_ (data_ and H_ current): A_ = P^-1 (rotated) + H^T W H, b_, d_ = A^-1 b; returns c.
  double build_normal_equations(const Eigen::Ref<const RowMatrixX3d>& z);
  // H_ at mean_ (data_ current): analytic, or central differences if configured.
  void compute_jacobian();
  // d_ from (A + lambda diag A) d = b with the joints in active_ held at their limits.
  void solve_step(double lambda);
  void check_config(const FilterConfig& config) const;

  Model model_;
  FilterConfig config_;
  Eigen::VectorXd q_diag_;  // process variances

  Mean mean_, prior_, cand_, fd_;
  Eigen::Vector3d last_axis_;  // reported as omega0 when theta0 = 0
  Eigen::MatrixXd P_;

  // Workspace (sized once).
  Data data_, cand_data_, fd_data_;
  static constexpr int kMaxPointCols = 64;
  std::vector<int> point_cols_, point_cols_begin_;
  RowMatrixXd H_;
  Eigen::VectorXd w_, r_, e_, b_, d_, g_;
  Eigen::MatrixXd Pinv_, A_, M_, tmp_rows_, tmp_cols_;
  Eigen::Matrix3d Jinv_;
  Eigen::LLT<Eigen::MatrixXd> llt_P_, llt_A_, llt_active_;
  Eigen::MatrixXd A_active_;
  ArrayXb active_;
  double b_dot_d_ = 0.0;
  UpdateResult result_;
};

}  // namespace voxmocap::body
