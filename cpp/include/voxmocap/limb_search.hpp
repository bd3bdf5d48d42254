// Limb search: a limb's joint angles scored directly against a frame's occupancy (see
// python/voxmocap/limb_search.py for the method and its motivation).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "voxmocap/body_model.hpp"
#include "voxmocap/types.hpp"

namespace voxmocap::limbs {

// Dense occupancy of one frame, dilated by one cell: cell (i, j, k) of the voxel grid is
// near[((i - lo.x) * ny + (j - lo.y)) * nz + (k - lo.z)].
struct Evidence {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  double voxel_size = 25.0;
  Eigen::Vector3i lo = Eigen::Vector3i::Zero();
  Eigen::Vector3i shape = Eigen::Vector3i::Zero();
  const std::uint8_t* near = nullptr;  // shape.prod() cells, not owned: 0 empty, 1 near a
                                       // voxel, 2 near only the torso's hull (see value_at)

  bool near_at(const Eigen::Vector3d& p) const;
  // The cell's value at p (0 outside the grid).
  std::uint8_t value_at(const Eigen::Vector3d& p) const;
};

struct Segment {
  Eigen::Vector3d a, b;
  double radius;
};

// What the searched limb may not run through: the torso (an elliptic cylinder in its part
// frame), the head (a sphere) and the other limbs' parts (capsules, their core radius).
struct Obstacles {
  Eigen::Matrix4d torso = Eigen::Matrix4d::Identity();
  Eigen::Vector3d torso_half = Eigen::Vector3d::Ones();  // half depth (x), width (y), length (z)
  Eigen::Vector3d head = Eigen::Vector3d::Zero();
  double head_radius = 0.0;
  std::vector<Segment> limbs;

  bool inside(const Eigen::Vector3d& p) const;
  // The same, testing only the limbs in `of` (the caller knows the others are too far).
  bool inside(const Eigen::Vector3d& p, const std::vector<const Segment*>& of) const;
};

struct LimbSpec {
  int joint = 0, middle = 0, end = 0;  // measurement points (Table 2)
  std::vector<int> upper_axes;         // theta indices that direct the upper part
  std::vector<int> lower_axes;         // the lower part's (rotation and elbow, or knee)
  double upper_radius = 40.0, lower_radius = 30.0;
};

struct SearchParams {
  double empty_weight = 2.0;
  double torso_weight = 2.0;
  int grid = 13;
  int keep = 3;
  // Score lost per radian of the limb's angles away from the state searched from: of
  // configurations that explain the voxels equally (a straight arm's humeral rotation) the
  // nearest wins, instead of whichever the grid met first.
  double stay_weight = 30.0;
  // Search the lower part's angles under the searched-from upper direction too, besides the
  // `keep` best straight-limb directions: a bent arm whose upper part the fit has right (its
  // elbow within 40 mm) but whose forearm points the wrong way (CMU walk and salsa: the hand
  // 400-700 mm off) loses the straight-limb stage to directions that explain more voxels.
  bool keep_start = false;
  // An axis sample of the lower part in a cell of value 2 (next to voxels of the torso's
  // hull only) counts this much as empty: a forearm laid along the chest's hull explained
  // voxels no other part did without any empty sample (CMU walk), and outscored the true
  // forearm whose thin hand the carving had partly lost.
  double torso_empty = 0.0;
  // An empty axis sample on the hand (the lower part's last kHandFraction of its length)
  // counts this much of an empty one on the forearm: the hand is thinner than the model's
  // forearm cylinder and bent at the wrist, and the carving loses it first (CMU walk frames
  // 28-29: the true arm scored below one laid across the chest, its hand's axis empty).
  double hand_empty = 1.0;
};

// The hand's share of a lower arm, elbow to fingertips (anthropometric tables: hand 0.108,
// forearm 0.146 of the height).
inline constexpr double kHandFraction = 0.4;

struct SearchResult {
  Eigen::VectorXd state;
  double score = 0.0;  // of state
  double start = 0.0;  // of the state searched from
};

// Score of the limb in state x against the voxels in pool (N x 3, mm: the voxels the limb may
// explain). Higher is better.
double limb_score(const body::Model& model, const Eigen::VectorXd& x, const LimbSpec& limb,
                  const Evidence& evidence, const RowMatrixX3d& pool, const Obstacles& obstacles,
                  const SearchParams& params);

// The limb's angles over a grid within the joint limits (upper part's direction first, then
// the lower part's angles under the `keep` best directions); x0 returned when nothing scores
// higher. Throws std::invalid_argument on bad sizes or axis indices.
SearchResult search_limb(const body::Model& model, const Eigen::VectorXd& x0, const LimbSpec& limb,
                         const Evidence& evidence, const RowMatrixX3d& pool,
                         const Obstacles& obstacles, const SearchParams& params);

using RowMatrixX3l = Eigen::Matrix<std::int64_t, Eigen::Dynamic, 3, Eigen::RowMajor>;

// The occupancy of voxel indices (M x 3, M > 0) as a dense grid one cell larger than their box
// all round (lo = min - 1, shape = max - min + 3), dilated by the 3x3x3 cube: the `near` of an
// Evidence. Throws std::invalid_argument when there are no voxels.
struct NearGrid {
  Eigen::Matrix<std::int64_t, 3, 1> lo = Eigen::Matrix<std::int64_t, 3, 1>::Zero();
  Eigen::Matrix<std::int64_t, 3, 1> shape = Eigen::Matrix<std::int64_t, 3, 1>::Zero();
  std::vector<std::uint8_t> near;  // row-major (x slowest)
};
NearGrid near_grid(const Eigen::Ref<const RowMatrixX3l>& indices);

// Where a limb's voxels may be: within `reach` of its joint, and not inside the torso (an
// elliptic cylinder in its part frame: semi-axes a along x, b along y, |z| <= half_length),
// the head's sphere or another limb's part (a capsule of the part's radius).
struct PoolRegion {
  Eigen::Vector3d joint = Eigen::Vector3d::Zero();
  double reach = 0.0;
  Eigen::Matrix4d torso = Eigen::Matrix4d::Identity();
  double torso_a = 1.0, torso_b = 1.0, torso_half_length = 0.0;
  Eigen::Vector3d head = Eigen::Vector3d::Zero();
  double head_reach = 0.0;
  std::vector<Segment> limbs;
};

// The voxel centres (N x 3, mm) in the region, in their order.
RowMatrixX3d limb_pool(const Eigen::Ref<const RowMatrixX3d>& centers, const PoolRegion& region);

}  // namespace voxmocap::limbs
