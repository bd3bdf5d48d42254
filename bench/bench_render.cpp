// Synthetic studio ray caster: silhouettes of a 23-primitive standing figure in 6 pinhole
// cameras of 640x480 around it (the Python bench, bench/synth_render.py, uses the real rig
// with lens distortion and a walking subject).
#include <Eigen/Geometry>
#include <cmath>
#include <cstdint>
#include <vector>

#include "bench.hpp"
#include "voxmocap/parallel.hpp"
#include "voxmocap/render.hpp"

namespace {

using voxmocap::Primitive;
using voxmocap::PrimitiveKind;

Primitive cone(Eigen::Vector3d a, Eigen::Vector3d b, double ra, double rb) {
  Primitive p;
  p.kind = PrimitiveKind::RoundCone;
  p.p0 = a, p.p1 = b, p.ra = ra, p.rb = rb;
  return p;
}

Primitive ellipsoid(Eigen::Vector3d c, Eigen::Vector3d r) {
  Primitive p;
  p.kind = PrimitiveKind::Ellipsoid;
  p.p0 = c, p.p1 = r;
  return p;
}

std::vector<Primitive> figure() {
  std::vector<Primitive> f = {
      ellipsoid({0, 0, 980}, {110, 170, 130}),  ellipsoid({0, 0, 1180}, {100, 145, 130}),
      ellipsoid({6, 0, 1390}, {115, 165, 130}), cone({0, 150, 1480}, {0, -150, 1480}, 55, 55),
      cone({0, 0, 1500}, {8, 0, 1600}, 58, 52), ellipsoid({14, 0, 1710}, {100, 78, 105}),
      ellipsoid({-10, 0, 1740}, {85, 80, 80})};
  for (double s : {1.0, -1.0}) {
    f.push_back(cone({0, s * 182, 1480}, {0, s * 200, 1150}, 52, 38));
    f.push_back(cone({0, s * 200, 1150}, {60, s * 210, 900}, 38, 28));
    f.push_back(ellipsoid({80, s * 212, 810}, {44, 30, 96}));
    f.push_back(cone({0, s * 90, 910}, {0, s * 95, 460}, 88, 55));
    f.push_back(cone({0, s * 95, 460}, {-10, s * 95, 320}, 55, 58));
    f.push_back(cone({-10, s * 95, 320}, {0, s * 95, 80}, 58, 36));
    f.push_back(cone({-20, s * 95, 39}, {180, s * 105, 23}, 39, 23));
    f.push_back(ellipsoid({50, s * 95, 40}, {85, 45, 43}));
  }
  return f;
}

voxmocap::StudioRenderer studio(int n_cams) {
  voxmocap::StudioRenderer r;
  const int w = 640, h = 480;
  const double f = 492.0;
  voxmocap::RowMatrixX2d n(w * h, 2);
  for (int v = 0; v < h; ++v)
    for (int u = 0; u < w; ++u) n.row(v * w + u) << (u - 319.5) / f, (v - 239.5) / f;
  for (int i = 0; i < n_cams; ++i) {
    const double az = 2.0 * M_PI * i / n_cams;
    const Eigen::Vector3d c(3600 * std::cos(az), 3600 * std::sin(az), 2500);
    Eigen::Vector3d z = (Eigen::Vector3d(0, 0, 950) - c).normalized();
    Eigen::Vector3d x = z.cross(Eigen::Vector3d::UnitZ()).normalized();
    Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d R;
    R.row(0) = x.transpose(), R.row(1) = y.transpose(), R.row(2) = z.transpose();
    r.add_camera(w, h, R, -R * c, n);
  }
  return r;
}

}  // namespace

VOXMOCAP_BENCH("render/masks 6x640x480") {
  auto r = studio(6);
  const auto prims = figure();
  std::vector<std::vector<std::uint8_t>> buf(6, std::vector<std::uint8_t>(640 * 480));
  std::vector<std::uint8_t*> out;
  for (auto& b : buf) out.push_back(b.data());
  for (int threads : {1, 2}) {
    voxmocap::set_num_threads(threads);
    const double us = voxmocap::bench::median_us([&] { r.render_masks(prims, out); }, 50, 5);
    voxmocap::bench::report("render/masks 6x640x480, threads=" + std::to_string(threads), us);
  }
  voxmocap::set_num_threads(0);
}
