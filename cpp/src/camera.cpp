#include "voxmocap/camera.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace voxmocap {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
// Points closer than this to the camera's plane (mm) count as "at the camera" (no pixel).
constexpr double kMinDepth = 1e-9;

// Target for the table's interpolation error; the contract is < 0.1 px, this leaves margin
// for points between the positions where the error is measured.
constexpr double kLutTargetPx = 0.05;

[[noreturn]] void fail(const std::string& camera, const std::string& msg) {
  throw std::invalid_argument("camera '" + camera + "': " + msg);
}

bool finite(const Eigen::MatrixXd& m) { return m.allFinite(); }

// Smallest r² > 0 where d r_d / d r_u = 1 + 3k1 r² + 5k2 r⁴ + 7k3 r⁶ reaches 0, i.e. where the
// radial distortion starts folding back (∞ when it never does).
double fold_radius2(double k1, double k2, double k3) {
  auto g = [&](double s) { return 1.0 + s * (3 * k1 + s * (5 * k2 + s * 7 * k3)); };
  const double ds = 1e-3, s_max = 100.0;
  double prev = 0.0;
  for (double s = ds; s <= s_max; s += ds) {
    if (g(s) <= 0.0) {
      double a = prev, b = s;
      for (int i = 0; i < 60; ++i) {
        const double m = 0.5 * (a + b);
        (g(m) > 0.0 ? a : b) = m;
      }
      return a;
    }
    prev = s;
  }
  return kInf;
}

}  // namespace

void check_rotation(const Eigen::Matrix3d& R, const std::string& what) {
  if (!R.allFinite()) throw std::invalid_argument(what + ": rotation has non-finite entries");
  const double orth = (R * R.transpose() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  const double det = R.determinant();
  if (orth > 1e-6 || std::abs(det - 1.0) > 1e-6) {
    std::ostringstream s;
    s << what << ": not a rotation matrix (|R Rᵀ - I| = " << orth << ", det = " << det << ")";
    throw std::invalid_argument(s.str());
  }
}

Camera Camera::opencv(std::string name, int width, int height, const Eigen::Matrix3d& K,
                      const Eigen::VectorXd& dist, const Eigen::Matrix3d& R,
                      const Eigen::Vector3d& t) {
  if (width <= 0 || height <= 0)
    fail(name,
         "size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  if (!finite(K)) fail(name, "matrix (K) has non-finite entries");
  if (!(K(0, 0) > 0 && K(1, 1) > 0)) fail(name, "matrix (K): focal lengths fx, fy must be > 0");
  if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0 || K(2, 2) != 1)
    fail(name, "matrix (K): expected [[fx, s, cx], [0, fy, cy], [0, 0, 1]]");
  if (!(dist.size() == 0 || dist.size() == 4 || dist.size() == 5))
    fail(name, "distortions: expected 4 or 5 coefficients (k1 k2 p1 p2 [k3]), got " +
                   std::to_string(dist.size()));
  if (!finite(dist)) fail(name, "distortions have non-finite entries");
  check_rotation(R, "camera '" + name + "': rotation");
  if (!t.allFinite()) fail(name, "translation has non-finite entries");
  Camera c;
  c.name_ = std::move(name);
  c.width_ = width;
  c.height_ = height;
  c.model_ = CameraModel::OpenCV;
  c.K_ = K;
  c.dist_ = Eigen::VectorXd::Zero(5);
  c.dist_.head(dist.size()) = dist;
  c.k1_ = c.dist_[0];
  c.k2_ = c.dist_[1];
  c.p1_ = c.dist_[2];
  c.p2_ = c.dist_[3];
  c.k3_ = c.dist_[4];
  c.fold_r2_ = fold_radius2(c.k1_, c.k2_, c.k3_);
  c.R_ = R;
  c.t_ = t;
  c.build_lut();
  return c;
}

Camera Camera::tsai(std::string name, int width, int height, const TsaiParams& p,
                    const Eigen::Matrix3d& R, const Eigen::Vector3d& T) {
  if (width <= 0 || height <= 0)
    fail(name,
         "size must be positive, got " + std::to_string(width) + "x" + std::to_string(height));
  const double vals[] = {p.f, p.kappa1, p.Cx, p.Cy, p.sx, p.dx, p.dy};
  for (double v : vals)
    if (!std::isfinite(v)) fail(name, "Tsai parameters must be finite");
  if (!(p.f > 0)) fail(name, "f (focal length) must be > 0");
  if (!(p.sx > 0 && p.dx > 0 && p.dy > 0)) fail(name, "sx, dx, dy must be > 0");
  check_rotation(R, "camera '" + name + "': R");
  if (!T.allFinite()) fail(name, "T has non-finite entries");
  Camera c;
  c.name_ = std::move(name);
  c.width_ = width;
  c.height_ = height;
  c.model_ = CameraModel::Tsai;
  c.tsai_ = p;
  c.K_ << p.f * p.sx / p.dx, 0, p.Cx, 0, p.f / p.dy, p.Cy, 0, 0, 1;
  c.dist_ = Eigen::VectorXd(0);
  c.fold_r2_ = kInf;
  c.R_ = R;
  c.t_ = T;
  c.build_lut();
  return c;
}

Camera Camera::with_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const {
  check_rotation(R, "camera '" + name_ + "': rotation");
  if (!t.allFinite()) fail(name_, "translation has non-finite entries");
  Camera c = *this;  // shares the lookup table
  c.R_ = R;
  c.t_ = t;
  return c;
}

bool Camera::normalized_to_pixel(double x, double y, double& u, double& v) const {
  if (model_ == CameraModel::OpenCV) {
    // cv::projectPoints, term by term.
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
    const double xd = x * radial + 2.0 * p1_ * x * y + p2_ * (r2 + 2.0 * x * x);
    const double yd = y * radial + p1_ * (r2 + 2.0 * y * y) + 2.0 * p2_ * x * y;
    u = K_(0, 0) * xd + K_(0, 1) * yd + K_(0, 2);
    v = K_(1, 1) * yd + K_(1, 2);
    return std::isfinite(u) && std::isfinite(v);
  }
  // Tsai (Sec. 4): X_u = f·x_c/z_c; solve X_u = X_d (1 + κ1 r_d²) for the distorted X_d along
  // the same ray, i.e. the scalar cubic κ1 r_d³ + r_d - r_u = 0.
  const TsaiParams& p = tsai_;
  const double Xu = p.f * x, Yu = p.f * y;
  const double ru = std::sqrt(Xu * Xu + Yu * Yu);
  double scale = 1.0;  // X_d = scale · X_u
  if (p.kappa1 != 0.0 && ru > 0.0) {
    if (p.kappa1 < 0.0) {
      // r_u(r_d) peaks at r_d = 1/sqrt(-3κ1): beyond the peak there is no distorted point.
      const double rpeak = 1.0 / std::sqrt(-3.0 * p.kappa1);
      if (ru > rpeak * (2.0 / 3.0)) {
        u = v = kNaN;
        return false;
      }
    }
    // Newton from r_d = r_u converges monotonically on the branch through 0 for either sign.
    double r = ru;
    for (int i = 0; i < 50; ++i) {
      const double g = p.kappa1 * r * r * r + r - ru;
      const double step = g / (3.0 * p.kappa1 * r * r + 1.0);
      r -= step;
      if (std::abs(step) <= 1e-15 * ru) break;
    }
    scale = r / ru;
  }
  u = p.sx * scale * Xu / p.dx + p.Cx;
  v = scale * Yu / p.dy + p.Cy;
  return std::isfinite(u) && std::isfinite(v);
}

bool Camera::pixel_to_normalized(double u, double v, double& xn, double& yn) const {
  if (model_ == CameraModel::Tsai) {
    // Closed form: X_d from the pixel, X_u = X_d (1 + κ1 r_d²), x_c/z_c = X_u / f.
    const TsaiParams& p = tsai_;
    const double Xd = (u - p.Cx) * p.dx / p.sx, Yd = (v - p.Cy) * p.dy;
    const double s = 1.0 + p.kappa1 * (Xd * Xd + Yd * Yd);
    xn = Xd * s / p.f;
    yn = Yd * s / p.f;
    return std::isfinite(xn) && std::isfinite(yn);
  }
  // OpenCV: invert the distortion by Newton's method on the analytic Jacobian (cv2's
  // fixed-point undistortPoints stops after 5 iterations and is inaccurate at strong distortion).
  const double yd = (v - K_(1, 2)) / K_(1, 1);
  const double xd = (u - K_(0, 2) - K_(0, 1) * yd) / K_(0, 0);
  double x = xd, y = yd;
  bool converged = false;
  for (int i = 0; i < 50; ++i) {
    const double r2 = x * x + y * y;
    const double radial = 1.0 + r2 * (k1_ + r2 * (k2_ + r2 * k3_));
    const double dradial = k1_ + r2 * (2.0 * k2_ + r2 * 3.0 * k3_);  // d radial / d r²
    const double fx = x * radial + 2.0 * p1_ * x * y + p2_ * (r2 + 2.0 * x * x) - xd;
    const double fy = y * radial + p1_ * (r2 + 2.0 * y * y) + 2.0 * p2_ * x * y - yd;
    if (std::abs(fx) < 1e-15 && std::abs(fy) < 1e-15) {
      converged = true;
      break;
    }
    const double a = radial + 2.0 * x * x * dradial + 2.0 * p1_ * y + 6.0 * p2_ * x;
    const double b = 2.0 * x * y * dradial + 2.0 * p1_ * x + 2.0 * p2_ * y;
    const double c = b;
    const double d = radial + 2.0 * y * y * dradial + 6.0 * p1_ * y + 2.0 * p2_ * x;
    const double det = a * d - b * c;
    if (!(std::abs(det) > 1e-300)) break;
    const double dx = (d * fx - b * fy) / det, dy = (a * fy - c * fx) / det;
    x -= dx;
    y -= dy;
    if (!std::isfinite(x) || !std::isfinite(y)) break;
    if (std::abs(dx) < 1e-16 && std::abs(dy) < 1e-16) {
      converged = true;
      break;
    }
  }
  if (!converged || x * x + y * y >= fold_r2_) {
    // Not converged, or converged onto the folded branch that no pixel of this camera images.
    double uu, vv;
    if (!converged && normalized_to_pixel(x, y, uu, vv) && std::abs(uu - u) < 1e-9 &&
        std::abs(vv - v) < 1e-9 && x * x + y * y < fold_r2_) {
      xn = x;
      yn = y;
      return true;
    }
    xn = yn = kNaN;
    return false;
  }
  xn = x;
  yn = y;
  return true;
}

void Camera::build_lut() {
  auto lut = std::make_shared<NormalizedLut>();
  // Domain: the undistorted image of the image border, one pixel beyond the outermost pixel
  // centres' cells (pixel i covers [i - 0.5, i + 0.5)).
  double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
  auto add = [&](double u, double v) {
    double x, y;
    if (pixel_to_normalized(u, v, x, y)) {
      xmin = std::min(xmin, x);
      xmax = std::max(xmax, x);
      ymin = std::min(ymin, y);
      ymax = std::max(ymax, y);
    }
  };
  const double ulo = -1.5, uhi = width_ + 0.5, vlo = -1.5, vhi = height_ + 0.5;
  for (double u = ulo; u <= uhi; u += 1.0) {
    add(u, vlo);
    add(u, vhi);
  }
  for (double v = vlo; v <= vhi; v += 1.0) {
    add(ulo, v);
    add(uhi, v);
  }
  add(uhi, vhi);
  if (!(xmin < xmax && ymin < ymax))
    fail(name_, "cannot undistort the image border (distortion too strong?)");

  const double f_max = std::max(K_(0, 0), K_(1, 1));
  auto node_pixel = [&](double x, double y, double& u, double& v) {
    if (x * x + y * y >= fold_r2_ || !normalized_to_pixel(x, y, u, v)) u = v = kNaN;
  };
  // Start with nodes ~8 px apart and halve until the measured error is below target.
  double h = 8.0 / f_max;
  for (int attempt = 0;; ++attempt) {
    lut->h = h;
    lut->inv_h = 1.0 / h;
    lut->x0 = xmin - 2 * h;
    lut->y0 = ymin - 2 * h;
    lut->nx = static_cast<int>(std::ceil((xmax - lut->x0) / h)) + 3;
    lut->ny = static_cast<int>(std::ceil((ymax - lut->y0) / h)) + 3;
    const std::size_t n = static_cast<std::size_t>(lut->nx) * lut->ny;
    lut->uv.assign(2 * n, 0.0f);
    for (int iy = 0; iy < lut->ny; ++iy)
      for (int ix = 0; ix < lut->nx; ++ix) {
        double u, v;
        node_pixel(lut->x0 + ix * h, lut->y0 + iy * h, u, v);
        float* q = lut->uv.data() + 2 * (static_cast<std::size_t>(iy) * lut->nx + ix);
        q[0] = static_cast<float>(u);
        q[1] = static_cast<float>(v);
      }
    // Error at cell centres and edge midpoints, where bilinear interpolation is worst, over
    // the cells that image into (or next to) the image.
    double err = 0.0;
    const double pts[3][2] = {{0.5, 0.5}, {0.5, 0.0}, {0.0, 0.5}};
    for (int iy = 0; iy + 1 < lut->ny; ++iy)
      for (int ix = 0; ix + 1 < lut->nx; ++ix) {
        const float* q = lut->uv.data() + 2 * (static_cast<std::size_t>(iy) * lut->nx + ix);
        const double u = q[0], v = q[1];
        if (!(u >= -3 && u <= width_ + 2 && v >= -3 && v <= height_ + 2)) continue;
        for (const auto& tp : pts) {
          const double x = lut->x0 + (ix + tp[0]) * h, y = lut->y0 + (iy + tp[1]) * h;
          double ue, ve, ul, vl;
          node_pixel(x, y, ue, ve);
          if (!std::isfinite(ue) || !lut->lookup(x, y, ul, vl)) continue;
          err = std::max(err, std::hypot(ul - ue, vl - ve));
        }
      }
    lut->max_error_px = err;
    if (err < kLutTargetPx || attempt >= 6 || n > (1u << 22)) break;
    h *= 0.5;
  }
  // Curvature of the map from second differences of the nodes (carving's block pruning
  // bounds the pixels of a small rectangle by its corners plus this).
  const NormalizedLut& L = *lut;
  auto node = [&](int ix, int iy, int k) {
    return static_cast<double>(L.uv[2 * (static_cast<std::size_t>(iy) * L.nx + ix) + k]);
  };
  double cxx = 0, cyy = 0, cxy = 0;
  for (int iy = 1; iy + 1 < L.ny; ++iy)
    for (int ix = 1; ix + 1 < L.nx; ++ix)
      for (int k = 0; k < 2; ++k) {
        const double c = node(ix, iy, k);
        const double dxx = node(ix + 1, iy, k) - 2 * c + node(ix - 1, iy, k);
        const double dyy = node(ix, iy + 1, k) - 2 * c + node(ix, iy - 1, k);
        const double dxy = node(ix + 1, iy + 1, k) - node(ix + 1, iy, k) - node(ix, iy + 1, k) + c;
        if (std::isfinite(dxx)) cxx = std::max(cxx, std::abs(dxx));
        if (std::isfinite(dyy)) cyy = std::max(cyy, std::abs(dyy));
        if (std::isfinite(dxy)) cxy = std::max(cxy, std::abs(dxy));
      }
  const double h2 = lut->h * lut->h;
  lut->curv_xx = cxx / h2;
  lut->curv_yy = cyy / h2;
  lut->curv_xy = cxy / h2;
  lut_ = std::move(lut);
}

void Camera::to_normalized(const Eigen::Ref<const RowMatrixX3d>& p_world,
                           Eigen::Ref<RowMatrixX2d> xn) const {
  for (Eigen::Index i = 0; i < p_world.rows(); ++i) {
    const Eigen::Vector3d pc = R_ * p_world.row(i).transpose() + t_;
    if (pc.z() > kMinDepth) {
      xn(i, 0) = pc.x() / pc.z();
      xn(i, 1) = pc.y() / pc.z();
    } else {
      xn(i, 0) = xn(i, 1) = kNaN;
    }
  }
}

void Camera::project(const Eigen::Ref<const RowMatrixX3d>& p_world,
                     Eigen::Ref<RowMatrixX2d> uv) const {
  to_normalized(p_world, uv);
  for (Eigen::Index i = 0; i < uv.rows(); ++i) {
    double u = kNaN, v = kNaN;
    if (std::isfinite(uv(i, 0))) normalized_to_pixel(uv(i, 0), uv(i, 1), u, v);
    uv(i, 0) = u;
    uv(i, 1) = v;
  }
}

void Camera::pixels_to_normalized(const Eigen::Ref<const RowMatrixX2d>& uv,
                                  Eigen::Ref<RowMatrixX2d> xn) const {
  for (Eigen::Index i = 0; i < uv.rows(); ++i) {
    double x, y;
    pixel_to_normalized(uv(i, 0), uv(i, 1), x, y);
    xn(i, 0) = x;
    xn(i, 1) = y;
  }
}

void Camera::lut_pixels(const Eigen::Ref<const RowMatrixX2d>& xn,
                        Eigen::Ref<RowMatrixX2d> uv) const {
  for (Eigen::Index i = 0; i < xn.rows(); ++i) {
    double u, v;
    if (!lut_->lookup(xn(i, 0), xn(i, 1), u, v)) u = v = kNaN;
    uv(i, 0) = u;
    uv(i, 1) = v;
  }
}

}  // namespace voxmocap
