// C++ timing of the carve (Sec. 4): an articulated person of capsules in a 2.5 x 2.5 x 2.2 m
// room, N 640x480 cameras with lens distortion on a 2.4 m ring; silhouettes are rendered
// exactly (ray-capsule tests through each pixel's undistorted ray).
#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "bench.hpp"
#include "voxmocap/camera.hpp"
#include "voxmocap/carve.hpp"

namespace {

using Eigen::Vector3d;
using voxmocap::Camera;

struct Capsule {
  Vector3d a, b;
  double r;
};

// The same proportions as voxmocap.scene.person (1.75 m, arms out, mid-stride).
std::vector<Capsule> person() {
  std::vector<Capsule> c;
  c.push_back({{0, 0, 1000}, {0, 0, 1400}, 150});  // torso
  c.push_back({{0, 0, 1640}, {0, 0, 1640}, 105});  // head
  c.push_back({{0, 0, 1480}, {0, 0, 1560}, 50});   // neck
  for (double s : {1.0, -1.0}) {
    const Vector3d hip(0, s * 95, 900), knee(s * 120, s * 95, 480), ankle(s * 60, s * 95, 60);
    c.push_back({hip, knee, 70});
    c.push_back({knee, ankle, 50});
    const Vector3d shoulder(0, s * 200, 1430), elbow(-20, s * 360, 1190), hand(40, s * 500, 970);
    c.push_back({shoulder, elbow, 45});
    c.push_back({elbow, hand, 38});
  }
  return c;
}

// Distance between the ray o + t d (t >= 0, |d| = 1) and the segment [a, b].
double ray_segment_distance(const Vector3d& o, const Vector3d& d, const Vector3d& a,
                            const Vector3d& b) {
  const Vector3d e = b - a, w = o - a;
  const double ee = e.dot(e), de = d.dot(e), dw = d.dot(w), ew = e.dot(w);
  double t = 0, s = 0;
  const double den = ee - de * de;  // |d| = 1
  if (ee < 1e-12) {
    t = std::max(0.0, -dw);
  } else {
    s = den > 1e-12 ? std::clamp((ew - de * dw) / den, 0.0, 1.0) : 0.0;
    t = std::max(0.0, s * de - dw);
    s = std::clamp((t * de + ew) / ee, 0.0, 1.0);
    t = std::max(0.0, s * de - dw);
  }
  return (o + t * d - (a + s * e)).norm();
}

std::vector<Camera> ring(int n) {
  const double radius = 2400, height = 2100, f = 0.9 * 480 * 2400 / 2400.0;
  Eigen::Matrix3d K;
  K << f, 0, 319.5 + 1.5, 0, f, 239.5 - 1.0, 0, 0, 1;
  Eigen::VectorXd dist(5);
  dist << -0.12, 0.03, 0.0005, -0.0005, 0.0;
  std::vector<Camera> cams;
  const Vector3d target(0, 0, 950);
  for (int i = 0; i < n; ++i) {
    const double a = 0.3 + 2 * M_PI * i / n;
    const Vector3d c(radius * std::cos(a), radius * std::sin(a), height + 150 * (i % 2));
    const Vector3d z = (target - c).normalized();
    const Vector3d x = z.cross(Vector3d::UnitZ()).normalized();
    const Vector3d y = z.cross(x);
    Eigen::Matrix3d R;
    R.row(0) = x;
    R.row(1) = y;
    R.row(2) = z;
    cams.push_back(Camera::opencv("cam" + std::to_string(i), 640, 480, K, dist, R, -R * c));
  }
  return cams;
}

std::vector<voxmocap::ImageU8> render(const std::vector<Camera>& cams,
                                      const std::vector<Capsule>& body) {
  std::vector<voxmocap::ImageU8> masks;
  for (const Camera& cam : cams) {
    voxmocap::ImageU8 m = voxmocap::ImageU8::Zero(cam.height(), cam.width());
    const Vector3d o = cam.center();
    for (int v = 0; v < cam.height(); ++v)
      for (int u = 0; u < cam.width(); ++u) {
        double xn, yn;
        if (!cam.pixel_to_normalized(u, v, xn, yn)) continue;
        const Vector3d d = (cam.R().transpose() * Vector3d(xn, yn, 1)).normalized();
        for (const Capsule& c : body)
          if (ray_segment_distance(o, d, c.a, c.b) <= c.r) {
            m(v, u) = 255;
            break;
          }
      }
    masks.push_back(std::move(m));
  }
  return masks;
}

std::vector<voxmocap::MaskView> views(const std::vector<voxmocap::ImageU8>& masks) {
  std::vector<voxmocap::MaskView> v;
  for (const auto& m : masks)
    v.push_back({m.data(), static_cast<int>(m.cols()), static_cast<int>(m.rows()),
                 static_cast<std::ptrdiff_t>(m.cols())});
  return v;
}

void run(int n_cams, double voxel, bool dense) {
  const auto cams = ring(n_cams);
  const auto masks = render(cams, person());
  const auto mv = views(masks);
  voxmocap::CarveOptions opt;
  opt.voxel_size = voxel;
  if (dense) {
    opt.has_volume = true;
    opt.volume_min = Vector3d(-1250, -1250, 0);
    opt.volume_max = Vector3d(1250, 1250, 2200);
    opt.bound_from_silhouettes = false;
  }
  voxmocap::Carver carver(cams, opt);
  voxmocap::CarveResult r;
  const int reps = voxel >= 20 ? 200 : 20;
  const double us = voxmocap::bench::median_us([&] { r = carver.carve(mv); }, reps, 5);
  char name[96];
  std::snprintf(name, sizeof name, "carve %dcam %gmm %s (%ld voxels of %ld)", n_cams, voxel,
                dense ? "dense room" : "bounded", static_cast<long>(r.indices.rows()),
                r.stats.candidates);
  voxmocap::bench::report(name, us);
}

}  // namespace

VOXMOCAP_BENCH("carve/6cam 25mm") { run(6, 25.0, false); }
VOXMOCAP_BENCH("carve/6cam 25mm dense") { run(6, 25.0, true); }
VOXMOCAP_BENCH("carve/6cam 10mm") { run(6, 10.0, false); }
VOXMOCAP_BENCH("carve/2cam 25mm") { run(2, 25.0, false); }
VOXMOCAP_BENCH("carve/4cam 25mm") { run(4, 25.0, false); }
VOXMOCAP_BENCH("carve/8cam 25mm") { run(8, 25.0, false); }
VOXMOCAP_BENCH("camera/lut build 640x480") {
  const double us = voxmocap::bench::median_us(
      [&] {
        auto c = ring(1);
        (void)c;
      },
      20, 2);
  voxmocap::bench::report("camera/lut build 640x480 (one camera)", us);
}
