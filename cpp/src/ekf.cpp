// Iterated EKF over the twist body model (Sec. 6.1); see ekf.hpp for the formulation.
#include "voxmocap/ekf.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "voxmocap/so3.hpp"

namespace voxmocap::body {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

[[noreturn]] void fail(const std::string& what) { throw std::invalid_argument(what); }

// J_l^-1(phi): d log(exp(delta) R) / d delta at log(R) = phi. Finite for |phi| < 2 pi (the
// log returns |phi| <= pi); cot(t/2) form avoids the 0/0 of (1 + cos t) / sin t at t = pi.
Eigen::Matrix3d left_jacobian_inverse(const Eigen::Vector3d& phi) {
  const double t = phi.norm();
  double c;
  if (t < 1e-2) {
    const double t2 = t * t;
    c = 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0;
  } else {
    c = 1.0 / (t * t) - std::cos(0.5 * t) / (2.0 * t * std::sin(0.5 * t));
  }
  const Eigen::Matrix3d P = so3::hat(phi);
  return Eigen::Matrix3d::Identity() - 0.5 * P + c * P * P;
}

}  // namespace

FilterConfig default_filter_config(const Model& model) {
  FilterConfig c;
  c.process_std.resize(model.error_state_size());
  c.process_std.head<3>().setConstant(40.0);
  c.process_std.segment<3>(3).setConstant(0.1);
  for (int a = 0; a < model.n_axes(); ++a) {
    const std::string& g = model.table().axes[static_cast<size_t>(a)].group;
    double s = 0.2;
    if (g == "neck") s = 0.1;
    if (g == "elbow") s = 0.25;
    if (g == "knee") s = 0.3;
    c.process_std[6 + a] = s;
  }
  c.measurement_std = Eigen::VectorXd::Constant(model.n_points(), 20.0);
  return c;
}

PoseFilter::PoseFilter(const Model& model, const FilterConfig& config)
    : model_(model),
      data_(model),
      cand_data_(model),
      fd_data_(model),
      // Sized here: LLT(n) preallocates, and assigning a default LLT later would copy its
      // uninitialised status flag.
      llt_P_(model.error_state_size()),
      llt_A_(model.error_state_size()),
      llt_active_(model.error_state_size()) {
  const int ne = model_.error_state_size(), na = model_.n_axes(), m = 3 * model_.n_points();
  const int np = model_.n_points();
  set_config(config);
  for (Mean* x : {&mean_, &prior_, &cand_, &fd_}) {
    x->R.setIdentity();
    x->t.setZero();
    x->theta = Eigen::VectorXd::Zero(na);
  }
  last_axis_ = Eigen::Vector3d::UnitZ();
  P_ = Eigen::MatrixXd::Identity(ne, ne);
  H_.setZero(m, ne);
  // Non-zero columns of each point's 3 rows of H: the torso's 6 and the axes of its chain
  // (at most 10 of 22 here). The normal equations and the gate are accumulated over these only.
  point_cols_.clear();
  point_cols_begin_.assign(1, 0);
  for (int j = 0; j < np; ++j) {
    for (int c = 0; c < 6; ++c) point_cols_.push_back(c);
    for (int a : model_.part_chain(model_.point_part(j))) point_cols_.push_back(6 + a);
    point_cols_begin_.push_back(static_cast<int>(point_cols_.size()));
    if (point_cols_begin_[static_cast<size_t>(j) + 1] - point_cols_begin_[static_cast<size_t>(j)] >
        kMaxPointCols)
      fail("filter: a point depends on more parameters than the workspace allows");
  }
  w_.setZero(m);
  r_.setZero(m);
  e_.setZero(ne);
  b_.setZero(ne);
  d_.setZero(ne);
  g_.setZero(ne);
  Pinv_.setZero(ne, ne);
  A_.setZero(ne, ne);
  M_.setZero(ne, ne);
  tmp_rows_.setZero(3, ne);
  tmp_cols_.setZero(ne, 3);
  // Factor once so that the decompositions own storage of the final size.
  llt_P_.compute(P_);
  llt_A_.compute(P_);
  A_active_.setZero(ne, ne);
  llt_active_.compute(P_);
  active_.setConstant(na, false);
  result_.state.setZero(model_.state_size());
  result_.innovation.setConstant(np, 3, kNaN);
  result_.residual.setConstant(np, 3, kNaN);
  result_.mahalanobis.setConstant(np, kNaN);
  result_.used.setConstant(np, false);
  Eigen::VectorXd x0 = Eigen::VectorXd::Zero(model_.state_size());
  x0[5] = 1.0;
  reset(x0, P_);
}

void PoseFilter::check_config(const FilterConfig& c) const {
  std::ostringstream m;
  if (c.process_std.size() != model_.error_state_size()) {
    m << "process_std: expected shape (" << model_.error_state_size() << ",), got ("
      << c.process_std.size() << ",)";
    fail(m.str());
  }
  if (!c.process_std.allFinite() || (c.process_std.array() < 0.0).any())
    fail("process_std: expected finite non-negative standard deviations");
  if (c.measurement_std.size() != model_.n_points()) {
    m << "measurement_std: expected shape (" << model_.n_points() << ",), got ("
      << c.measurement_std.size() << ",)";
    fail(m.str());
  }
  if (!c.measurement_std.allFinite() || (c.measurement_std.array() <= 0.0).any())
    fail("measurement_std: expected finite positive standard deviations (mm)");
  if (c.max_iterations < 0 || c.max_iterations > 1000) fail("max_iterations: expected 0..1000");
  if (!(c.tolerance_angle >= 0.0) || !(c.tolerance_translation >= 0.0))
    fail("tolerance: expected non-negative tolerances");
  if (c.max_damping_steps < 0 || c.max_damping_steps > 30)
    fail("max_damping_steps: expected 0..30");
  if (!std::isfinite(c.gate_chi2))
    fail("gate_chi2: expected a finite threshold (<= 0 disables gating)");
}

void PoseFilter::set_config(const FilterConfig& config) {
  check_config(config);
  config_ = config;
  q_diag_ = config_.process_std.array().square().matrix();
}

void PoseFilter::set_orientation(int orientation) {
  if (orientation == model_.orientation()) return;
  model_ = model_.with_orientation(orientation);
  mean_.theta = mean_.theta.cwiseMax(model_.lower()).cwiseMin(model_.upper());
}

void PoseFilter::reset(const Eigen::Ref<const Eigen::VectorXd>& x,
                       const Eigen::Ref<const Eigen::MatrixXd>& P) {
  check_state(model_, x);
  const int ne = model_.error_state_size();
  if (P.rows() != ne || P.cols() != ne) {
    std::ostringstream m;
    m << "P: expected shape (" << ne << ", " << ne << "), got (" << P.rows() << ", " << P.cols()
      << ")";
    fail(m.str());
  }
  if (!P.allFinite()) fail("P: contains NaN or infinite values");
  if ((P - P.transpose()).cwiseAbs().maxCoeff() > 1e-9 * std::max(1.0, P.cwiseAbs().maxCoeff()))
    fail("P: expected a symmetric matrix");
  Eigen::LLT<Eigen::MatrixXd> llt(P);
  if (llt.info() != Eigen::Success) fail("P: expected a positive definite matrix");
  const Eigen::Vector3d phi = x[6] * x.segment<3>(3);
  mean_.R = so3::exp(phi);
  mean_.t = x.head<3>();
  mean_.theta = x.tail(model_.n_axes()).cwiseMax(model_.lower()).cwiseMin(model_.upper());
  if (phi.norm() > 0.0) last_axis_ = phi.normalized();
  P_ = 0.5 * (P + P.transpose());
}

void PoseFilter::predict() { P_.diagonal() += q_diag_; }

void PoseFilter::state(Eigen::Ref<Eigen::VectorXd> out) const {
  if (out.size() != model_.state_size()) fail("state: wrong output size");
  const Eigen::Vector3d phi = so3::log(mean_.R);
  const double theta0 = phi.norm();
  out.head<3>() = mean_.t;
  // omega0 is undefined at theta0 = 0: keep the last axis so the output does not jump.
  out.segment<3>(3) = theta0 > 1e-12 ? Eigen::Vector3d(phi / theta0) : last_axis_;
  out[6] = theta0;
  out.tail(model_.n_axes()) = mean_.theta;
}

Eigen::VectorXd PoseFilter::state() const {
  Eigen::VectorXd x(model_.state_size());
  state(x);
  return x;
}

double PoseFilter::evaluate_cost(const Mean& x, Data& data,
                                 const Eigen::Ref<const RowMatrixX3d>& z) {
  forward_kinematics(model_, data, x.R, x.t, x.theta);
  double cost = 0.0;
  for (int j = 0; j < model_.n_points(); ++j)
    if (w_[3 * j] > 0.0) cost += w_[3 * j] * (z.row(j) - data.points.row(j)).squaredNorm();
  const int na = model_.n_axes();
  e_.head<3>() = x.t - prior_.t;
  e_.segment<3>(3) = so3::log(x.R * prior_.R.transpose());
  e_.tail(na) = x.theta - prior_.theta;
  g_.noalias() = Pinv_ * e_;
  return cost + e_.dot(g_);
}

double PoseFilter::build_normal_equations(const Eigen::Ref<const RowMatrixX3d>& z) {
  const int np = model_.n_points();
  using PointBlock = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxPointCols>;
  for (int j = 0; j < np; ++j) {
    if (w_[3 * j] > 0.0)
      r_.segment<3>(3 * j) = (z.row(j) - data_.points.row(j)).transpose();
    else
      r_.segment<3>(3 * j).setZero();
  }
  const double cost = evaluate_cost(mean_, data_, z);  // also sets e_ and g_ = P^-1 e
  // The prior term |log(R R_p^T)|^2 has Jacobian J_l^-1(e_phi) in the rotation block:
  // M = J_e^T P^-1 J_e, and the gradient J_e^T P^-1 e.
  Jinv_ = left_jacobian_inverse(e_.segment<3>(3));
  M_ = Pinv_;
  tmp_rows_.noalias() = Jinv_.transpose() * M_.middleRows(3, 3);
  M_.middleRows(3, 3) = tmp_rows_;
  tmp_cols_.noalias() = M_.middleCols(3, 3) * Jinv_;
  M_.middleCols(3, 3) = tmp_cols_;
  g_.segment<3>(3) = Jinv_.transpose() * g_.segment<3>(3);
  // A = M + sum_j w_j H_j^T H_j and b = sum_j w_j H_j^T r_j - J_e^T P^-1 e, over each point's
  // non-zero columns (4x fewer flops than the dense 69x22 products).
  A_ = M_;
  b_ = -g_;
  for (int j = 0; j < np; ++j) {
    const double wj = w_[3 * j];
    if (wj <= 0.0) continue;
    const int* cols = point_cols_.data() + point_cols_begin_[static_cast<size_t>(j)];
    const int k =
        point_cols_begin_[static_cast<size_t>(j) + 1] - point_cols_begin_[static_cast<size_t>(j)];
    PointBlock Hc(3, k);
    for (int p = 0; p < k; ++p) Hc.col(p) = H_.block<3, 1>(3 * j, cols[p]);
    const Eigen::Vector3d wr = wj * r_.segment<3>(3 * j);
    for (int p = 0; p < k; ++p) {
      const Eigen::Vector3d hp = wj * Hc.col(p);
      b_[cols[p]] += Hc.col(p).dot(wr);
      for (int q = 0; q <= p; ++q) {
        const double v = hp.dot(Hc.col(q));
        A_(cols[p], cols[q]) += v;
        if (q != p) A_(cols[q], cols[p]) += v;
      }
    }
  }
  llt_A_.compute(A_);
  if (llt_A_.info() != Eigen::Success) fail("filter: information matrix is not positive definite");
  d_ = b_;
  llt_A_.solveInPlace(d_);
  b_dot_d_ = b_.dot(d_);
  // Joint limits, active set: an angle sitting at a limit whose step points outwards is held
  // fixed and the step re-solved for the others (projected Gauss-Newton). Merely clamping the
  // full step there wastes the coupled update of the other angles and can stall the descent.
  const int na = model_.n_axes(), off = model_.error_state_size() - na;
  active_.setConstant(false);
  for (int pass = 0; pass < na; ++pass) {
    bool changed = false;
    for (int a = 0; a < na; ++a) {
      const double th = mean_.theta[a], step = d_[off + a];
      if (!active_[a] &&
          ((th <= model_.lower()[a] && step < 0.0) || (th >= model_.upper()[a] && step > 0.0))) {
        active_[a] = true;
        changed = true;
      }
    }
    if (!changed) break;
    solve_step(0.0);
  }
  return cost;
}

void PoseFilter::compute_jacobian() {
  if (!config_.finite_difference_jacobian) {
    jacobian_error_state(model_, data_, H_);
    return;
  }
  // Central differences over the error state (a baseline for the benchmark and a cross-check
  // of the analytic Jacobian): 2 x 22 kinematics evaluations.
  const int ne = model_.error_state_size(), np = model_.n_points();
  constexpr double h = 1e-6;
  for (int k = 0; k < ne; ++k) {
    for (const double sign : {1.0, -1.0}) {
      fd_.R = mean_.R;
      fd_.t = mean_.t;
      fd_.theta = mean_.theta;
      if (k < 3)
        fd_.t[k] += sign * h;
      else if (k < 6)
        fd_.R = so3::exp(sign * h * Eigen::Vector3d::Unit(k - 3)) * mean_.R;
      else
        fd_.theta[k - 6] += sign * h;
      forward_kinematics(model_, fd_data_, fd_.R, fd_.t, fd_.theta);
      const double c = sign / (2.0 * h);
      for (int j = 0; j < np; ++j) {
        if (sign > 0)
          H_.block<3, 1>(3 * j, k) = c * fd_data_.points.row(j).transpose();
        else
          H_.block<3, 1>(3 * j, k) += c * fd_data_.points.row(j).transpose();
      }
    }
  }
}

void PoseFilter::solve_step(double lambda) {
  // (A + lambda diag(A)) d = b with the active angles held fixed (their rows set to identity).
  const int na = model_.n_axes(), off = model_.error_state_size() - na;
  A_active_ = A_;
  A_active_.diagonal() *= 1.0 + lambda;
  d_ = b_;
  for (int a = 0; a < na; ++a) {
    if (!active_[a]) continue;
    A_active_.row(off + a).setZero();
    A_active_.col(off + a).setZero();
    A_active_(off + a, off + a) = 1.0;
    d_[off + a] = 0.0;
  }
  llt_active_.compute(A_active_);
  llt_active_.solveInPlace(d_);
}

const UpdateResult& PoseFilter::update(const Eigen::Ref<const RowMatrixX3d>& z,
                                       const Eigen::Ref<const ArrayXb>& valid,
                                       const Eigen::Ref<const Eigen::VectorXd>& sigma) {
  const int np = model_.n_points(), ne = model_.error_state_size(), na = model_.n_axes();
  {
    std::ostringstream m;
    if (z.rows() != np) {
      m << "z: expected shape (" << np << ", 3), got (" << z.rows() << ", 3)";
      fail(m.str());
    }
    if (valid.size() != np) {
      m << "valid: expected shape (" << np << ",), got (" << valid.size() << ",)";
      fail(m.str());
    }
    if (sigma.size() != 0 && sigma.size() != np) {
      m << "sigma: expected shape (" << np << ",) or none, got (" << sigma.size() << ",)";
      fail(m.str());
    }
    if (sigma.size() == np && (!sigma.allFinite() || (sigma.array() <= 0.0).any()))
      fail("sigma: expected finite positive standard deviations (mm)");
    for (int j = 0; j < np; ++j)
      if (valid[j] && !z.row(j).allFinite()) {
        m << "z: point " << j << " is marked valid but contains NaN or infinite values";
        fail(m.str());
      }
  }
  UpdateResult& res = result_;
  using PointBlock = Eigen::Matrix<double, 3, Eigen::Dynamic, 0, 3, kMaxPointCols>;

  // Prior: P^-1 through its Cholesky factor, kinematics and Jacobian at the prediction.
  prior_.R = mean_.R;
  prior_.t = mean_.t;
  prior_.theta = mean_.theta;
  llt_P_.compute(P_);
  if (llt_P_.info() != Eigen::Success) fail("filter: covariance is not positive definite");
  Pinv_.setIdentity();
  llt_P_.solveInPlace(Pinv_);
  forward_kinematics(model_, data_, mean_.R, mean_.t, mean_.theta);
  compute_jacobian();

  // Innovation and per-point Mahalanobis gating with S_j = H_j P H_j^T + sigma_j^2 I.
  res.nis_dof = 0;
  for (int j = 0; j < np; ++j) {
    const double s = sigma.size() ? sigma[j] : config_.measurement_std[j];
    res.used[j] = false;
    w_.segment<3>(3 * j).setZero();
    if (!valid[j]) {
      res.innovation.row(j).setConstant(kNaN);
      res.mahalanobis[j] = kNaN;
      continue;
    }
    const Eigen::Vector3d nu = (z.row(j) - data_.points.row(j)).transpose();
    res.innovation.row(j) = nu.transpose();
    // S_j over the point's non-zero columns c: H_j[:, c] P[c, c] H_j[:, c]^T.
    const int* cols = point_cols_.data() + point_cols_begin_[static_cast<size_t>(j)];
    const int k =
        point_cols_begin_[static_cast<size_t>(j) + 1] - point_cols_begin_[static_cast<size_t>(j)];
    PointBlock Hc(3, k), HcP(3, k);
    for (int p = 0; p < k; ++p) Hc.col(p) = H_.block<3, 1>(3 * j, cols[p]);
    for (int q = 0; q < k; ++q) {
      Eigen::Vector3d acc = Eigen::Vector3d::Zero();
      for (int p = 0; p < k; ++p) acc += Hc.col(p) * P_(cols[p], cols[q]);
      HcP.col(q) = acc;
    }
    Eigen::Matrix3d S = HcP * Hc.transpose();
    S.diagonal().array() += s * s;
    const Eigen::LLT<Eigen::Matrix3d> llt_S(S);
    const double d2 = nu.dot(llt_S.solve(nu));
    res.mahalanobis[j] = d2;
    if (config_.gate_chi2 > 0.0 && !(d2 <= config_.gate_chi2)) continue;
    res.used[j] = true;
    w_.segment<3>(3 * j).setConstant(1.0 / (s * s));
    res.nis_dof += 3;
  }

  // First normal equations at the prior (e = 0): NIS = nu^T S^-1 nu by the Woodbury identity,
  // S^-1 = W - W H (P^-1 + H^T W H)^-1 H^T W, i.e. nu^T W nu - b^T A^-1 b.
  double cost = build_normal_equations(z);
  res.nis = cost - b_dot_d_;

  res.iterations = 0;
  res.converged = false;
  for (int it = 0; it < config_.max_iterations; ++it) {
    // The Gauss-Newton (IEKF) step first; if it does not lower the MAP cost, Levenberg-
    // Marquardt damping lambda = 1e-4, 1e-3, ... (relative to diag A) until it does.
    bool accepted = false;
    double lambda = 0.0;
    for (int attempt = 0; attempt <= config_.max_damping_steps; ++attempt) {
      if (attempt > 0) {
        lambda = attempt == 1 ? 1e-4 : 10.0 * lambda;
        solve_step(lambda);
      }
      cand_.t = mean_.t + d_.head<3>();
      cand_.R = so3::exp(d_.segment<3>(3)) * mean_.R;
      cand_.theta = mean_.theta + d_.tail(na);
      cand_.theta = cand_.theta.cwiseMax(model_.lower()).cwiseMin(model_.upper());  // limits
      const double cand_cost = evaluate_cost(cand_, cand_data_, z);
      if (config_.max_damping_steps == 0 || cand_cost <= cost + 1e-12 * std::max(1.0, cost)) {
        accepted = true;
        break;
      }
    }
    if (!accepted) {  // no descent even for a tiny damped step: a (constrained) minimum
      res.converged = true;
      break;
    }
    const double step_t = d_.head<3>().cwiseAbs().maxCoeff();
    const double step_a = std::max(d_.segment<3>(3).cwiseAbs().maxCoeff(),
                                   (cand_.theta - mean_.theta).cwiseAbs().maxCoeff());
    std::swap(mean_.R, cand_.R);
    std::swap(mean_.t, cand_.t);
    mean_.theta.swap(cand_.theta);
    std::swap(data_, cand_data_);
    ++res.iterations;
    compute_jacobian();
    cost = build_normal_equations(z);
    if (step_t <= config_.tolerance_translation && step_a <= config_.tolerance_angle) {
      res.converged = true;
      break;
    }
  }

  // Keep R0 exactly orthonormal over long sequences.
  mean_.R = Eigen::Quaterniond(mean_.R).normalized().toRotationMatrix();

  // Posterior covariance: the inverse of the information matrix at the final iterate, from its
  // Cholesky factor (SPD by construction; symmetrised against rounding).
  P_.setIdentity();
  llt_A_.solveInPlace(P_);
  M_ = P_.transpose();
  P_ += M_;
  P_ *= 0.5;
  (void)ne;

  res.cost = cost;
  res.fit_error = 0.0;
  for (int j = 0; j < np; ++j) {
    if (!valid[j]) {
      res.residual.row(j).setConstant(kNaN);
      continue;
    }
    res.residual.row(j) = z.row(j) - data_.points.row(j);
    res.fit_error += res.residual.row(j).norm();
  }
  state(res.state);
  return res;
}

}  // namespace voxmocap::body
