#include "voxmocap/render.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

namespace voxmocap {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Axis-aligned bounds of a primitive in a frame given by (R, t): x_frame = R x_world + t.
void frame_bounds(const Primitive& p, const Eigen::Matrix3d& R, const Eigen::Vector3d& t,
                  Eigen::Vector3d* lo, Eigen::Vector3d* hi) {
  if (p.kind == PrimitiveKind::Ellipsoid) {
    // Exact box of an ellipsoid: half extent along axis i is |row_i(M) * diag(radii)|.
    const Eigen::Matrix3d M = R * p.R_world_local;
    const Eigen::Vector3d c = R * p.p0 + t;
    Eigen::Vector3d h;
    for (int i = 0; i < 3; ++i) h[i] = (M.row(i).transpose().cwiseProduct(p.p1)).norm();
    *lo = c - h;
    *hi = c + h;
  } else {
    // The convex hull of two balls has the union of their boxes as its box.
    const Eigen::Vector3d a = R * p.p0 + t, b = R * p.p1 + t;
    *lo = (a.array() - p.ra).min(b.array() - p.rb).matrix();
    *hi = (a.array() + p.ra).max(b.array() + p.rb).matrix();
  }
}

// Ray / ellipsoid: solve |o' + s d'|^2 = 1 in the frame where the ellipsoid is the unit sphere.
bool intersect_ellipsoid(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                         double s_min, double* s_hit, Eigen::Vector3d* normal) {
  const Eigen::Vector3d ol = (p.R_world_local.transpose() * (o - p.p0)).cwiseQuotient(p.p1);
  const Eigen::Vector3d dl = (p.R_world_local.transpose() * d).cwiseQuotient(p.p1);
  const double a = dl.squaredNorm(), b = ol.dot(dl), c = ol.squaredNorm() - 1.0;
  const double disc = b * b - a * c;
  if (disc < 0.0) return false;
  const double sq = std::sqrt(disc);
  double s = (-b - sq) / a;
  if (s <= s_min) s = (-b + sq) / a;
  if (s <= s_min) return false;
  *s_hit = s;
  if (normal) {
    const Eigen::Vector3d q = ol + s * dl;
    *normal = (p.R_world_local * q.cwiseQuotient(p.p1)).normalized();
  }
  return true;
}

// Ray / round cone (convex hull of the balls (a, ra) and (b, rb)): the analytic solution of
// I. Quilez ("intersectors", round cone): the tangent cone first, then the two end spheres.
bool intersect_round_cone(const Primitive& p, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
                          double s_min, double* s_hit, Eigen::Vector3d* normal) {
  const Eigen::Vector3d ba = p.p1 - p.p0, oa = o - p.p0, ob = o - p.p1;
  const double ra = p.ra, rb = p.rb, rr = ra - rb;
  const double m0 = ba.dot(ba), m1 = ba.dot(oa), m2 = ba.dot(d), m3 = d.dot(oa);
  const double m5 = oa.dot(oa), m6 = ob.dot(d), m7 = ob.dot(ob);
  const double d2 = m0 - rr * rr;
  const double k2 = d2 - m2 * m2;
  const double k1 = d2 * m3 - m1 * m2 + m2 * rr * ra;
  const double k0 = d2 * m5 - m1 * m1 + m1 * rr * ra * 2.0 - m0 * ra * ra;
  const double h = k1 * k1 - k0 * k2;
  if (h < 0.0) return false;
  if (k2 != 0.0) {
    const double s = (-std::sqrt(h) - k1) / k2;
    const double y = m1 - ra * rr + s * m2;
    if (y > 0.0 && y < d2 && s > s_min) {
      *s_hit = s;
      if (normal) *normal = (d2 * (oa + s * d) - ba * y).normalized();
      return true;
    }
  }
  const double h1 = m3 * m3 - m5 + ra * ra;
  const double h2 = m6 * m6 - m7 + rb * rb;
  double best = kInf;
  int which = -1;
  if (h1 > 0.0) {
    const double s = -m3 - std::sqrt(h1);
    if (s > s_min) best = s, which = 0;
  }
  if (h2 > 0.0) {
    const double s = -m6 - std::sqrt(h2);
    if (s > s_min && s < best) best = s, which = 1;
  }
  if (which < 0) return false;
  *s_hit = best;
  if (normal) *normal = which == 0 ? ((oa + best * d) / ra).eval() : ((ob + best * d) / rb).eval();
  return true;
}

}  // namespace

std::vector<Primitive> parse_primitives(const Eigen::Ref<const PrimitiveArray>& rows) {
  if (rows.rows() > kMaxPrimitives) {
    std::ostringstream msg;
    msg << "primitives: at most " << kMaxPrimitives << " rows, got " << rows.rows();
    throw std::invalid_argument(msg.str());
  }
  std::vector<Primitive> prims(static_cast<size_t>(rows.rows()));
  for (Eigen::Index i = 0; i < rows.rows(); ++i) {
    Primitive& p = prims[static_cast<size_t>(i)];
    std::ostringstream msg;
    msg << "primitives row " << i << ": ";
    if (!rows.row(i).allFinite()) throw std::invalid_argument(msg.str() + "non-finite value");
    const double kind = rows(i, 0);
    p.p0 = rows.row(i).segment<3>(1).transpose();
    p.p1 = rows.row(i).segment<3>(4).transpose();
    p.ra = rows(i, 7);
    p.rb = rows(i, 8);
    if (kind == 0.0) {
      p.kind = PrimitiveKind::Ellipsoid;
      if (p.p1.minCoeff() <= 0.0) throw std::invalid_argument(msg.str() + "semi-axes must be > 0");
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) p.R_world_local(r, c) = rows(i, 9 + 3 * r + c);
      const double err =
          (p.R_world_local.transpose() * p.R_world_local - Eigen::Matrix3d::Identity())
              .cwiseAbs()
              .maxCoeff();
      if (err > 1e-6) throw std::invalid_argument(msg.str() + "R is not a rotation");
    } else if (kind == 1.0) {
      p.kind = PrimitiveKind::RoundCone;
      if (p.ra <= 0.0 || p.rb <= 0.0) throw std::invalid_argument(msg.str() + "radii must be > 0");
      if ((p.p1 - p.p0).norm() <= std::abs(p.ra - p.rb))
        throw std::invalid_argument(msg.str() + "one end sphere contains the other");
    } else {
      throw std::invalid_argument(msg.str() + "kind must be 0 (ellipsoid) or 1 (round cone)");
    }
  }
  return prims;
}

bool intersect(const Primitive& prim, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
               double s_min, double* s_hit, Eigen::Vector3d* normal) {
  return prim.kind == PrimitiveKind::Ellipsoid
             ? intersect_ellipsoid(prim, o, d, s_min, s_hit, normal)
             : intersect_round_cone(prim, o, d, s_min, s_hit, normal);
}

double signed_distance(const Primitive& prim, const Eigen::Vector3d& q) {
  if (prim.kind == PrimitiveKind::Ellipsoid) {
    const Eigen::Vector3d l = prim.R_world_local.transpose() * (q - prim.p0);
    return (l.cwiseQuotient(prim.p1).norm() - 1.0) * prim.p1.minCoeff();
  }
  // Exact distance to a round cone (I. Quilez, "distance functions", sdRoundCone).
  const Eigen::Vector3d ba = prim.p1 - prim.p0, pa = q - prim.p0;
  const double l2 = ba.dot(ba), rr = prim.ra - prim.rb, a2 = l2 - rr * rr, il2 = 1.0 / l2;
  const double y = pa.dot(ba), z = y - l2;
  const double x2 = (pa * l2 - ba * y).squaredNorm();
  const double y2 = y * y * l2, z2 = z * z * l2;
  const double k = (rr > 0 ? 1.0 : rr < 0 ? -1.0 : 0.0) * rr * rr * x2;
  const double sz = z > 0 ? 1.0 : z < 0 ? -1.0 : 0.0, sy = y > 0 ? 1.0 : y < 0 ? -1.0 : 0.0;
  if (sz * a2 * z2 > k) return std::sqrt(x2 + z2) * il2 - prim.rb;
  if (sy * a2 * y2 < k) return std::sqrt(x2 + y2) * il2 - prim.ra;
  return (std::sqrt(x2 * a2 * il2) + y * rr) * il2 - prim.ra;
}

void StudioRenderer::add_camera(int width, int height, const Eigen::Matrix3d& R_cam_world,
                                const Eigen::Vector3d& t_cam_world,
                                const Eigen::Ref<const RowMatrixX2d>& normalized) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("camera size must be positive");
  if (normalized.rows() != static_cast<Eigen::Index>(width) * height) {
    std::ostringstream msg;
    msg << "normalized: expected " << static_cast<long>(width) * height
        << " rows (width*height), got " << normalized.rows();
    throw std::invalid_argument(msg.str());
  }
  if (!normalized.allFinite()) throw std::invalid_argument("normalized: non-finite ray");
  CameraRays cam;
  cam.width = width;
  cam.height = height;
  cam.R_cam_world = R_cam_world;
  cam.t_cam_world = t_cam_world;
  cam.center_world = -R_cam_world.transpose() * t_cam_world;
  cam.dir_world.resize(static_cast<size_t>(width) * height * 3);
  const Eigen::Matrix3d R_world_cam = R_cam_world.transpose();
  for (Eigen::Index i = 0; i < normalized.rows(); ++i) {
    const Eigen::Vector3d d =
        (R_world_cam * Eigen::Vector3d(normalized(i, 0), normalized(i, 1), 1.0)).normalized();
    for (int k = 0; k < 3; ++k)
      cam.dir_world[static_cast<size_t>(3 * i + k)] = static_cast<float>(d[k]);
  }
  cam.tiles_x = (width + kTile - 1) / kTile;
  cam.tiles_y = (height + kTile - 1) / kTile;
  cam.tile_bounds.assign(static_cast<size_t>(cam.tiles_x) * cam.tiles_y * 4, 0.0f);
  for (int ty = 0; ty < cam.tiles_y; ++ty) {
    for (int tx = 0; tx < cam.tiles_x; ++tx) {
      float b[4] = {std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest(),
                    std::numeric_limits<float>::max(), std::numeric_limits<float>::lowest()};
      for (int v = ty * kTile; v < std::min(height, (ty + 1) * kTile); ++v) {
        for (int u = tx * kTile; u < std::min(width, (tx + 1) * kTile); ++u) {
          const Eigen::Index i = static_cast<Eigen::Index>(v) * width + u;
          const float x = static_cast<float>(normalized(i, 0)),
                      y = static_cast<float>(normalized(i, 1));
          b[0] = std::min(b[0], x), b[1] = std::max(b[1], x);
          b[2] = std::min(b[2], y), b[3] = std::max(b[3], y);
        }
      }
      std::copy(b, b + 4,
                cam.tile_bounds.begin() + 4 * (static_cast<size_t>(ty) * cam.tiles_x + tx));
    }
  }
  cameras_.push_back(std::move(cam));
  tile_offsets_.clear();
  size_t total = 0;
  for (const CameraRays& c : cameras_) {
    tile_offsets_.push_back(total);
    total += static_cast<size_t>(c.tiles_x) * c.tiles_y;
  }
  tile_offsets_.push_back(total);
  tile_masks_.assign(total, 0);
}

// Per frame: which primitives can a tile's rays hit? Bounds of each primitive in the
// normalized image plane come from its camera-frame box (projected corners, all in front).
// Serial on purpose: a few hundred thousand comparisons, cheaper than another parallel
// region's barrier on a loaded machine.
void StudioRenderer::prepare(const std::vector<Primitive>& prims) {
  const int n_cams = num_cameras();
  const int P = static_cast<int>(prims.size());
  for (int c = 0; c < n_cams; ++c) {
    const CameraRays& cam = cameras_[static_cast<size_t>(c)];
    double rect[kMaxPrimitives][4];
    bool any[kMaxPrimitives];
    for (int k = 0; k < P; ++k) {
      Eigen::Vector3d lo, hi;
      frame_bounds(prims[static_cast<size_t>(k)], cam.R_cam_world, cam.t_cam_world, &lo, &hi);
      any[k] = hi.z() > 1e-6;
      if (lo.z() <= 1e-6) {  // straddles the camera plane: every ray may hit it
        rect[k][0] = rect[k][2] = -kInf;
        rect[k][1] = rect[k][3] = kInf;
      } else {
        rect[k][0] = std::min(lo.x() / lo.z(), lo.x() / hi.z());
        rect[k][1] = std::max(hi.x() / lo.z(), hi.x() / hi.z());
        rect[k][2] = std::min(lo.y() / lo.z(), lo.y() / hi.z());
        rect[k][3] = std::max(hi.y() / lo.z(), hi.y() / hi.z());
      }
    }
    const size_t n_tiles = static_cast<size_t>(cam.tiles_x) * cam.tiles_y;
    for (size_t t = 0; t < n_tiles; ++t) {
      const float* b = &cam.tile_bounds[4 * t];
      std::uint64_t mask = 0;
      for (int k = 0; k < P; ++k) {
        if (any[k] && rect[k][0] <= b[1] && rect[k][1] >= b[0] && rect[k][2] <= b[3] &&
            rect[k][3] >= b[2])
          mask |= std::uint64_t{1} << k;
      }
      tile_masks_[tile_offsets_[static_cast<size_t>(c)] + t] = mask;
    }
  }
}

namespace {
// Which camera a global tile index belongs to (a handful of cameras: linear scan).
inline int camera_of_tile(const std::vector<size_t>& offsets, size_t tile) {
  int c = 0;
  while (tile >= offsets[static_cast<size_t>(c) + 1]) ++c;
  return c;
}

// The camera and pixel range [u0, u1) x [v0, v1) of global tile g.
struct TileRange {
  int c, u0, u1, v0, v1;
};

inline TileRange tile_range(const std::vector<size_t>& offsets,
                            const std::vector<CameraRays>& cameras, long g) {
  constexpr int kTile = StudioRenderer::kTile;
  const int c = camera_of_tile(offsets, static_cast<size_t>(g));
  const CameraRays& cam = cameras[static_cast<size_t>(c)];
  const size_t t = static_cast<size_t>(g) - offsets[static_cast<size_t>(c)];
  const int tx = static_cast<int>(t % static_cast<size_t>(cam.tiles_x));
  const int ty = static_cast<int>(t / static_cast<size_t>(cam.tiles_x));
  return {c, tx * kTile, std::min(cam.width, (tx + 1) * kTile), ty * kTile,
          std::min(cam.height, (ty + 1) * kTile)};
}
}  // namespace

void StudioRenderer::render_masks(const std::vector<Primitive>& prims,
                                  const std::vector<std::uint8_t*>& masks) {
  if (masks.size() != cameras_.size())
    throw std::invalid_argument("render_masks: one output per camera expected");
  if (prims.size() > static_cast<size_t>(kMaxPrimitives))
    throw std::invalid_argument("render_masks: too many primitives");
  if (cameras_.empty()) return;
  prepare(prims);
  const long total = static_cast<long>(tile_offsets_.back());
  // Dynamic schedule: tiles covering the subject cost far more than empty ones.
#pragma omp parallel for schedule(dynamic, 16)
  for (long g = 0; g < total; ++g) {
    const TileRange r = tile_range(tile_offsets_, cameras_, g);
    const int c = r.c;
    const CameraRays& cam = cameras_[static_cast<size_t>(c)];
    const std::uint64_t mask = tile_masks_[static_cast<size_t>(g)];
    std::uint8_t* out = masks[static_cast<size_t>(c)];
    for (int v = r.v0; v < r.v1; ++v) {
      for (int u = r.u0; u < r.u1; ++u) {
        const size_t i = static_cast<size_t>(v) * cam.width + u;
        std::uint8_t hit = 0;
        if (mask) {
          const float* df = &cam.dir_world[3 * i];
          const Eigen::Vector3d d(df[0], df[1], df[2]);
          double s;
          for (std::uint64_t m = mask; m && !hit; m &= m - 1) {
            const int k = __builtin_ctzll(m);
            if (intersect(prims[static_cast<size_t>(k)], cam.center_world, d, 0.0, &s, nullptr))
              hit = 255;
          }
        }
        out[i] = hit;
      }
    }
  }
}

void StudioRenderer::render_hits(const std::vector<Primitive>& prims,
                                 const std::vector<std::int16_t*>& ids,
                                 const std::vector<float*>& depth,
                                 const std::vector<float*>& normals) {
  if (ids.size() != cameras_.size() || depth.size() != cameras_.size() ||
      normals.size() != cameras_.size())
    throw std::invalid_argument("render_hits: one output (or null) per camera expected");
  if (prims.size() > static_cast<size_t>(kMaxPrimitives))
    throw std::invalid_argument("render_hits: too many primitives");
  if (cameras_.empty()) return;
  prepare(prims);
  const long total = static_cast<long>(tile_offsets_.back());
#pragma omp parallel for schedule(dynamic, 16)
  for (long g = 0; g < total; ++g) {
    const TileRange r = tile_range(tile_offsets_, cameras_, g);
    const int c = r.c;
    const CameraRays& cam = cameras_[static_cast<size_t>(c)];
    const std::uint64_t mask = tile_masks_[static_cast<size_t>(g)];
    std::int16_t* out_id = ids[static_cast<size_t>(c)];
    float* out_depth = depth[static_cast<size_t>(c)];
    float* out_n = normals[static_cast<size_t>(c)];
    for (int v = r.v0; v < r.v1; ++v) {
      for (int u = r.u0; u < r.u1; ++u) {
        const size_t i = static_cast<size_t>(v) * cam.width + u;
        int best_k = -1;
        double best_s = kInf;
        Eigen::Vector3d best_n = Eigen::Vector3d::Zero();
        if (mask) {
          const float* df = &cam.dir_world[3 * i];
          const Eigen::Vector3d d(df[0], df[1], df[2]);
          for (std::uint64_t m = mask; m; m &= m - 1) {
            const int k = __builtin_ctzll(m);
            double s;
            Eigen::Vector3d n;
            if (intersect(prims[static_cast<size_t>(k)], cam.center_world, d, 0.0, &s, &n) &&
                s < best_s)
              best_s = s, best_k = k, best_n = n;
          }
        }
        if (out_id) out_id[i] = static_cast<std::int16_t>(best_k);
        if (out_depth) out_depth[i] = static_cast<float>(best_s);
        if (out_n)
          for (int k = 0; k < 3; ++k) out_n[3 * i + k] = static_cast<float>(best_n[k]);
      }
    }
  }
}

void occlusion(const std::vector<Primitive>& prims, const Eigen::Ref<const RowMatrixX3d>& origins,
               const Eigen::Vector3d& light_point, std::uint8_t* occluded) {
  // Bounding spheres (one per primitive, one for all) reject most shadow rays cheaply.
  const int P = static_cast<int>(prims.size());
  std::vector<Eigen::Vector3d> centre(prims.size());
  std::vector<double> radius(prims.size());
  Eigen::Vector3d all_lo = Eigen::Vector3d::Constant(kInf), all_hi = -all_lo;
  for (int k = 0; k < P; ++k) {
    Eigen::Vector3d lo, hi;
    frame_bounds(prims[static_cast<size_t>(k)], Eigen::Matrix3d::Identity(),
                 Eigen::Vector3d::Zero(), &lo, &hi);
    centre[static_cast<size_t>(k)] = 0.5 * (lo + hi);
    radius[static_cast<size_t>(k)] = 0.5 * (hi - lo).norm();
    all_lo = all_lo.cwiseMin(lo);
    all_hi = all_hi.cwiseMax(hi);
  }
  const Eigen::Vector3d all_c = 0.5 * (all_lo + all_hi);
  const double all_r = 0.5 * (all_hi - all_lo).norm();
  auto misses_sphere = [](const Eigen::Vector3d& o, const Eigen::Vector3d& d, double len,
                          const Eigen::Vector3d& c, double r) {
    const double s = std::clamp((c - o).dot(d), 0.0, len);
    return (o + s * d - c).squaredNorm() > r * r;
  };
  const long n = static_cast<long>(origins.rows());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    const Eigen::Vector3d o = origins.row(i).transpose();
    Eigen::Vector3d d = light_point - o;
    const double len = d.norm();
    std::uint8_t hit = 0;
    if (P > 0 && len > 0.0) {
      d /= len;
      if (!misses_sphere(o, d, len, all_c, all_r)) {
        for (int k = 0; k < P && !hit; ++k) {
          if (misses_sphere(o, d, len, centre[static_cast<size_t>(k)],
                            radius[static_cast<size_t>(k)]))
            continue;
          double s;
          if (intersect(prims[static_cast<size_t>(k)], o, d, 1e-6, &s, nullptr) && s < len) hit = 1;
        }
      }
    }
    occluded[i] = hit;
  }
}

void nearest_primitive(const std::vector<Primitive>& prims,
                       const Eigen::Ref<const RowMatrixX3d>& points, std::int32_t* index,
                       double* distance) {
  const long n = static_cast<long>(points.rows());
  const int P = static_cast<int>(prims.size());
#pragma omp parallel for schedule(static)
  for (long i = 0; i < n; ++i) {
    const Eigen::Vector3d q = points.row(i).transpose();
    int best = -1;
    double best_d = kInf;
    for (int k = 0; k < P; ++k) {
      const double dk = signed_distance(prims[static_cast<size_t>(k)], q);
      if (dk < best_d) best_d = dk, best = k;
    }
    index[i] = best;
    distance[i] = best_d;
  }
}

}  // namespace voxmocap
