// Exact silhouettes of a synthetic subject by ray casting (the synthetic studio).
//
// The subject's surface is a union of convex primitives (ellipsoids and round cones, i.e. the
// convex hull of two spheres). Every camera pixel carries its undistorted ray, precomputed once
// from the camera's lens model, so the silhouettes are exact for a distorted lens too. A frame
// is cheap because each 16x16 tile of pixels only tests the primitives whose projected camera-
// frame bounding box overlaps the tile's ray bounds.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "voxmocap/types.hpp"

namespace voxmocap {

// One primitive per row of a (P, kPrimitiveCols) float64 array:
//   [kind, p0 (3), p1 (3), r (2), R (9, row-major)]
// kind 0 ellipsoid:  p0 = centre (mm), p1 = semi-axes (mm), R = R_world_local (axes as columns).
// kind 1 round cone: p0 = a, p1 = b (end centres, mm), r = (radius at a, radius at b); R unused.
constexpr int kPrimitiveCols = 18;
constexpr int kMaxPrimitives = 64;  // tiles keep a 64-bit mask of candidate primitives

enum class PrimitiveKind : int { Ellipsoid = 0, RoundCone = 1 };

struct Primitive {
  PrimitiveKind kind = PrimitiveKind::Ellipsoid;
  Eigen::Vector3d p0 = Eigen::Vector3d::Zero();
  Eigen::Vector3d p1 = Eigen::Vector3d::Ones();
  double ra = 0.0, rb = 0.0;
  Eigen::Matrix3d R_world_local = Eigen::Matrix3d::Identity();
};

using PrimitiveArray = Eigen::Matrix<double, Eigen::Dynamic, kPrimitiveCols, Eigen::RowMajor>;

// Parse and validate a primitive array (throws std::invalid_argument naming the bad row).
std::vector<Primitive> parse_primitives(const Eigen::Ref<const PrimitiveArray>& rows);

// First hit of the ray o + s d (|d| = 1) with a primitive for s > s_min; returns false when the
// ray misses. The world normal at the hit is written when `normal` is not null.
bool intersect(const Primitive& prim, const Eigen::Vector3d& o, const Eigen::Vector3d& d,
               double s_min, double* s_hit, Eigen::Vector3d* normal);

// Signed distance-like value of a point to a primitive: < 0 inside, exact for round cones and
// scaled by the smallest semi-axis for ellipsoids (used for part labels).
double signed_distance(const Primitive& prim, const Eigen::Vector3d& p);

// The pixel rays of one camera (constant) and the per-tile bounds of their normalized
// coordinates (constant), built once per camera.
struct CameraRays {
  int width = 0, height = 0;
  Eigen::Matrix3d R_cam_world = Eigen::Matrix3d::Identity();
  Eigen::Vector3d t_cam_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d center_world = Eigen::Vector3d::Zero();
  std::vector<float> dir_world;  // 3 per pixel, unit world directions, row-major pixels
  int tiles_x = 0, tiles_y = 0;
  std::vector<float> tile_bounds;  // 4 per tile: xmin, xmax, ymin, ymax of normalized coords
};

// Renders silhouettes (and optionally primitive ids, depth, normals) of the same subject in
// several cameras. Owns its per-frame workspace, so one renderer serves one thread of callers.
class StudioRenderer {
 public:
  static constexpr int kTile = 16;

  // normalized: per camera, (width*height, 2) undistorted normalized coordinates of the
  // pixels in row-major order (pixel (u, v) at row v*width + u).
  void add_camera(int width, int height, const Eigen::Matrix3d& R_cam_world,
                  const Eigen::Vector3d& t_cam_world,
                  const Eigen::Ref<const RowMatrixX2d>& normalized);
  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  const CameraRays& camera(int i) const { return cameras_.at(static_cast<size_t>(i)); }

  // masks[i] points to camera i's width*height bytes: 255 where a ray hits the subject.
  void render_masks(const std::vector<Primitive>& prims, const std::vector<std::uint8_t*>& masks);

  // Nearest hit per pixel: ids (-1 background), depth along the ray (mm, +inf background),
  // world normals (3 floats per pixel, zero background). Any of the output vectors may hold
  // null pointers for cameras (or outputs) not wanted.
  void render_hits(const std::vector<Primitive>& prims, const std::vector<std::int16_t*>& ids,
                   const std::vector<float*>& depth, const std::vector<float*>& normals);

 private:
  void prepare(const std::vector<Primitive>& prims);

  std::vector<CameraRays> cameras_;
  // Workspace (Data): per camera and tile, the mask of candidate primitives of this frame.
  std::vector<std::uint64_t> tile_masks_;
  std::vector<size_t> tile_offsets_;  // first tile of each camera in tile_masks_
};

// For every origin, whether the segment origin -> light_point is blocked by a primitive
// (cast shadows). occluded must hold origins.rows() bytes.
void occlusion(const std::vector<Primitive>& prims, const Eigen::Ref<const RowMatrixX3d>& origins,
               const Eigen::Vector3d& light_point, std::uint8_t* occluded);

// Per point: index of the primitive with the smallest signed distance, and that distance.
void nearest_primitive(const std::vector<Primitive>& prims,
                       const Eigen::Ref<const RowMatrixX3d>& points, std::int32_t* index,
                       double* distance);

}  // namespace voxmocap
