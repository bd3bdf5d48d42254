// Calibrated cameras: OpenCV pinhole + Brown-Conrady distortion, and Tsai's model (Sec. 4).
//
// Both map x_cam = R · x_world + t (world→camera, mm). The OpenCV model distorts normalized
// coordinates (x_c/z_c, y_c/z_c) forward; Tsai's model (Tsai 1987, Sec. 4 of the paper) states
// the distortion the other way round, X_u = X_d (1 + κ1 (X_d² + Y_d²)) on the sensor plane.
// Each camera owns the paper's lookup table from quantized undistorted normalized
// coordinates to pixels (NormalizedLut); it does not depend on R and t, so with_pose() (the
// pan/tilt case) shares it.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "voxmocap/types.hpp"

namespace voxmocap {

enum class CameraModel { OpenCV, Tsai };

// Tsai's intrinsic parameters (Sec. 4): f, dx, dy in sensor units (usually mm), κ1 in
// 1/unit², (Cx, Cy) the principal point in pixels, sx the horizontal scale factor.
struct TsaiParams {
  double f = 0, kappa1 = 0, Cx = 0, Cy = 0, sx = 1, dx = 1, dy = 1;
};

// The paper's lookup table (Sec. 4): quantized undistorted normalized coordinates → pixel.
// Nodes lie on a regular grid of step h; a query interpolates bilinearly between the four
// surrounding nodes. (Nearest-node lookup would need ~50 nodes per pixel to stay below
// 0.1 px; bilinear interpolation of the smooth distortion map reaches it with a grid a few
// pixels apart, small enough to stay in cache.) Nodes whose pixel is undefined (beyond the
// radius where the distortion polynomial folds back) hold NaN, so queries there fail.
struct NormalizedLut {
  double x0 = 0, y0 = 0;  // normalized coordinates of node (0, 0)
  double h = 1, inv_h = 1;
  int nx = 0, ny = 0;
  std::vector<float> uv;    // 2·nx·ny, row-major over (y, x): u, v pixel of each node
  double max_error_px = 0;  // interpolation error measured at construction (cell centres, edges)
  // Largest second derivatives of the pixel map over the table (px per normalized unit²),
  // from second differences of the nodes: d²/dxn² and d²/dyn² (of u or v), and the mixed one.
  double curv_xx = 0, curv_yy = 0, curv_xy = 0;

  // Pixel of undistorted normalized coordinates (xn, yn); false outside the table or where
  // the mapping is undefined.
  inline bool lookup(double xn, double yn, double& u, double& v) const {
    const double fx = (xn - x0) * inv_h, fy = (yn - y0) * inv_h;
    // Written so that NaN fails too.
    if (!(fx >= 0.0 && fy >= 0.0 && fx < nx - 1 && fy < ny - 1)) return false;
    const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
    const double tx = fx - ix, ty = fy - iy;
    const float* p = uv.data() + 2 * (static_cast<std::size_t>(iy) * nx + ix);
    const float* q = p + 2 * nx;
    const double u0 = p[0] + tx * (p[2] - p[0]), u1 = q[0] + tx * (q[2] - q[0]);
    const double v0 = p[1] + tx * (p[3] - p[1]), v1 = q[1] + tx * (q[3] - q[1]);
    u = u0 + ty * (u1 - u0);
    v = v0 + ty * (v1 - v0);
    return u == u && v == v;  // NaN node → undefined
  }

  // lookup() plus the derivatives of (u, v) with respect to (xn, yn) in the same cell,
  // g = (du/dxn, du/dyn, dv/dxn, dv/dyn).
  inline bool lookup_grad(double xn, double yn, double& u, double& v, double (&g)[4]) const {
    const double fx = (xn - x0) * inv_h, fy = (yn - y0) * inv_h;
    if (!(fx >= 0.0 && fy >= 0.0 && fx < nx - 1 && fy < ny - 1)) return false;
    const int ix = static_cast<int>(fx), iy = static_cast<int>(fy);
    const double tx = fx - ix, ty = fy - iy;
    const float* p = uv.data() + 2 * (static_cast<std::size_t>(iy) * nx + ix);
    const float* q = p + 2 * nx;
    const double u0 = p[0] + tx * (p[2] - p[0]), u1 = q[0] + tx * (q[2] - q[0]);
    const double v0 = p[1] + tx * (p[3] - p[1]), v1 = q[1] + tx * (q[3] - q[1]);
    u = u0 + ty * (u1 - u0);
    v = v0 + ty * (v1 - v0);
    g[0] = inv_h * ((1 - ty) * (p[2] - p[0]) + ty * (q[2] - q[0]));
    g[1] = inv_h * (u1 - u0);
    g[2] = inv_h * ((1 - ty) * (p[3] - p[1]) + ty * (q[3] - q[1]));
    g[3] = inv_h * (v1 - v0);
    return u == u && v == v;
  }
};

class Camera {
 public:
  // OpenCV model: K 3×3 (fx, fy > 0, last row 0 0 1), dist (k1, k2, p1, p2[, k3]) or empty,
  // R world→camera rotation, t world→camera translation (mm). Throws std::invalid_argument
  // naming the field.
  static Camera opencv(std::string name, int width, int height, const Eigen::Matrix3d& K,
                       const Eigen::VectorXd& dist, const Eigen::Matrix3d& R,
                       const Eigen::Vector3d& t);
  // Tsai model of Sec. 4 with R, T world→camera (T in mm).
  static Camera tsai(std::string name, int width, int height, const TsaiParams& p,
                     const Eigen::Matrix3d& R, const Eigen::Vector3d& T);

  // Same intrinsics and lookup table, new pose (pan/tilt camera, Sec. 4).
  Camera with_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) const;

  const std::string& name() const { return name_; }
  int width() const { return width_; }
  int height() const { return height_; }
  CameraModel model() const { return model_; }
  const Eigen::Matrix3d& R() const { return R_; }
  const Eigen::Vector3d& t() const { return t_; }
  // OpenCV: the calibration matrix; Tsai: the matrix of its distortion-free part
  // (f·sx/dx, f/dy, Cx, Cy).
  const Eigen::Matrix3d& K() const { return K_; }
  // OpenCV: (k1, k2, p1, p2, k3); Tsai: empty (its distortion is κ1 in tsai_params()).
  const Eigen::VectorXd& dist() const { return dist_; }
  const TsaiParams& tsai_params() const { return tsai_; }
  Eigen::Vector3d center() const { return -R_.transpose() * t_; }
  const NormalizedLut& lut() const { return *lut_; }

  // Exact model, for points world → pixels (N×2; NaN rows at or behind the camera, and for
  // Tsai where κ1 < 0 has no undistorted→distorted solution).
  void project(const Eigen::Ref<const RowMatrixX3d>& p_world, Eigen::Ref<RowMatrixX2d> uv) const;
  // x_c/z_c, y_c/z_c (NaN at or behind the camera).
  void to_normalized(const Eigen::Ref<const RowMatrixX3d>& p_world,
                     Eigen::Ref<RowMatrixX2d> xn) const;
  // Undistorted normalized coordinates of pixels (iterative for OpenCV, closed form for Tsai).
  void pixels_to_normalized(const Eigen::Ref<const RowMatrixX2d>& uv,
                            Eigen::Ref<RowMatrixX2d> xn) const;
  // The lookup-table path used by carving: normalized → pixel (NaN outside the table).
  void lut_pixels(const Eigen::Ref<const RowMatrixX2d>& xn, Eigen::Ref<RowMatrixX2d> uv) const;

  // Exact single-point maps (no table). Return false where undefined.
  bool normalized_to_pixel(double xn, double yn, double& u, double& v) const;
  bool pixel_to_normalized(double u, double v, double& xn, double& yn) const;

 private:
  Camera() = default;
  void build_lut();

  std::string name_;
  int width_ = 0, height_ = 0;
  CameraModel model_ = CameraModel::OpenCV;
  Eigen::Matrix3d K_ = Eigen::Matrix3d::Identity();
  Eigen::VectorXd dist_;
  double k1_ = 0, k2_ = 0, p1_ = 0, p2_ = 0, k3_ = 0;
  double fold_r2_ = 0;  // OpenCV: radial map is monotonic for r² below this (∞ if always)
  TsaiParams tsai_;
  Eigen::Matrix3d R_ = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_ = Eigen::Vector3d::Zero();
  std::shared_ptr<const NormalizedLut> lut_;
};

// Throws std::invalid_argument unless R is a rotation (orthonormal, det +1, to 1e-6).
void check_rotation(const Eigen::Matrix3d& R, const std::string& what);

}  // namespace voxmocap
