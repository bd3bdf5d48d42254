// Multi-camera voxel carving (shape from silhouettes), Sec. 4.
//
// For each candidate voxel in the person's bounding volume, sample points are mapped world →
// camera → undistorted normalized coordinates and through each camera's lookup table to a
// pixel. A sample is inside when it lands on a foreground pixel in every camera that sees it;
// the voxel is occupied when a strict majority of its samples are inside.
//
// A Carver holds the constant part (cameras with their tables, options) and a workspace
// that carve() reuses from frame to frame.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <vector>

#include "voxmocap/camera.hpp"
#include "voxmocap/types.hpp"

namespace voxmocap {

// A borrowed 8-bit mask: rows of `width` bytes, `stride` bytes apart; nonzero = person.
struct MaskView {
  const std::uint8_t* data = nullptr;
  int width = 0, height = 0;
  std::ptrdiff_t stride = 0;
};

// What a camera does with a sample that does not land in its image (outside it, behind it,
// or beyond the range of its lookup table).
enum class OutsidePolicy {
  Ignore,  // the camera does not carve it (default): the person may leave one camera's view
  Carve,   // the camera rejects it: only what every camera sees can be reconstructed
};

struct CarveOptions {
  double voxel_size = 25.0;  // mm
  // Sample offsets inside a voxel in units of the voxel size, each coordinate in [-0.5, 0.5];
  // empty → the uniform 2×2×2 pattern.
  RowMatrixX3d samples;
  OutsidePolicy outside = OutsidePolicy::Ignore;
  int min_views = 1;  // a sample must also land on foreground in at least this many cameras
  // A sample off the silhouette in at most this many cameras still counts as inside: 0 is
  // Sec. 4's intersection; 1 keeps a body part that one camera's segmentation missed.
  int max_misses = 0;
  // Restrict the candidates to the bounding volume of the silhouettes (Sec. 4); false carves
  // the whole volume of interest (which is then required).
  bool bound_from_silhouettes = true;
  bool has_volume = false;  // volume of interest, world mm
  Eigen::Vector3d volume_min = Eigen::Vector3d::Zero(), volume_max = Eigen::Vector3d::Zero();
  // Half-size of the box around the triangulated silhouette centroid that bounds the person
  // (mm, <= 0: no such cap).
  double person_radius = 2500.0;
  int block = 0;            // pruning block edge in voxels; 0 = about 200 mm, 1 = no pruning
  double max_voxels = 4e8;  // refuse grids larger than this
};

struct CarveStats {
  Eigen::Vector3d bound_min = Eigen::Vector3d::Zero(), bound_max = Eigen::Vector3d::Zero();
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  bool has_centroid = false;
  long candidates = 0;  // voxels in the carved grid
  long blocks = 0, blocks_empty = 0, blocks_full = 0;
  double ms_bound = 0, ms_carve = 0, ms_extract = 0;
};

struct CarveResult {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();  // centre of voxel (0, 0, 0), mm
  std::array<int, 3> shape{{0, 0, 0}};               // grid (nx, ny, nz) the indices live in
  RowMatrixX3i indices;                              // M×3 occupied voxels, C order of the grid
  std::vector<std::uint8_t> surface;                 // M: 1 when a 6-neighbour is empty
  CarveStats stats;
};

// Uniform n0×n1×n2 pattern of sample offsets (voxel units): cell centres of the subdivision.
RowMatrixX3d uniform_samples(int n0, int n1, int n2);

class Carver {
 public:
  // Throws std::invalid_argument for bad options (no cameras, voxel_size <= 0, bad samples,
  // an empty volume, bound_from_silhouettes=false without a volume).
  Carver(std::vector<Camera> cameras, CarveOptions options);
  ~Carver();
  Carver(const Carver&) = delete;
  Carver& operator=(const Carver&) = delete;

  // One mask per camera, each of its camera's size (checked; throws std::invalid_argument).
  CarveResult carve(const std::vector<MaskView>& masks);

  const std::vector<Camera>& cameras() const { return cameras_; }
  const CarveOptions& options() const { return opt_; }

 private:
  // Per camera, per frame: silhouette bounding box, centroid and tile tables for pruning.
  struct Silhouette {
    bool empty = true;
    int umin = 0, umax = -1, vmin = 0, vmax = -1;
    double sum_u = 0, sum_v = 0;
    long count = 0;
    int tiles_x = 0, tiles_y = 0;
    std::vector<int> any_sat, full_sat;  // summed-area tables over 8×8 tiles, (ty+1)×(tx+1)
    std::vector<std::uint8_t> any, full;
    // The mask as bits, one byte per tile row (bit b: pixel 8 tx + b), tiles_x bytes per row:
    // the voxel samples' lookups read 38 KB per VGA camera instead of 300 KB.
    std::vector<std::uint8_t> bits;
  };

  void analyse(const MaskView& m, Silhouette& s) const;
  bool bounding_volume(std::array<long, 3>& lo, std::array<long, 3>& hi, CarveStats& st);

  struct CameraFrame;  // per camera, per frame constants of the hot loop (carve.cpp)

  std::vector<Camera> cameras_;
  CarveOptions opt_;
  // Workspace reused across frames (capacity is kept, so steady-state frames allocate only
  // the returned arrays).
  std::vector<Silhouette> sil_;
  std::vector<CameraFrame> frame_;
  std::vector<double> offsets_;  // camera-frame sample offsets, camera × sample × 3
  std::vector<std::uint8_t> grid_;
  std::vector<Eigen::Vector4d> planes_;
};

}  // namespace voxmocap
