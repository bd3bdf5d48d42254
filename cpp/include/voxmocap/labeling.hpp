// Voxel geometry for labeling and model acquisition (Sec. 6.2 and 7.1): a dense occupancy
// workspace over a voxel set, connected components, the spherical-crust head search (Fig. 6),
// template fitting anchored at a joint (Fig. 7), template growing (Fig. 10) and the
// Mahalanobis assignment of voxels to predicted parts.
//
// Voxels are given as integer grid indices (M,3) with the grid's origin (centre of voxel
// 0,0,0, mm) and voxel size (mm), as in VoxelSet. Per-voxel labels are int32 arrays of length
// M owned by the caller; functions select voxels by label value ("candidates": labels[i] ==
// select) so that the Python orchestration can run the paper's steps in order.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <limits>
#include <vector>

#include "voxmocap/types.hpp"

namespace voxmocap {

using LabelVector = Eigen::Matrix<std::int32_t, Eigen::Dynamic, 1>;

// A template of Sec. 6.2/7.1: an elliptic cylinder whose base centre is `anchor` (the neck for
// the torso, the shoulder/hip for an upper arm/thigh), axis `axis` (unit, pointing away from
// the anchor), cross-section semi-axes r_width along `width_axis` and r_depth along
// axis x width_axis. The torso template of Sec. 6.2 is circular (r_width == r_depth).
struct Cylinder {
  Eigen::Vector3d anchor = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d(0, 0, -1);
  Eigen::Vector3d width_axis = Eigen::Vector3d(0, 1, 0);
  double length = 0.0;
  double r_width = 0.0;
  double r_depth = 0.0;

  // True when point p (mm) lies inside.
  bool contains(const Eigen::Vector3d& p) const;
};

// A Cylinder with its axis normalised and its width axis made perpendicular to it (any
// perpendicular when the given one is parallel), as the Python Template constructor does.
Cylinder make_cylinder(const Eigen::Vector3d& anchor, const Eigen::Vector3d& axis,
                       const Eigen::Vector3d& width_axis, double length, double r_width,
                       double r_depth);

struct CrustResult {
  bool found = false;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // mm, a voxel centre
  int voxel = -1;                                    // index of that voxel
  int score = 0;                                     // surface voxels inside the crust
  int candidates = 0;                                // centres evaluated
};

// Parameters of the normalised multi-size crust search (our refinement of Fig. 6, see
// find_head): one crust per candidate head radius, radius ± band; the outer shell is the
// `shell_width` beyond the crust.
struct HeadSearchParams {
  std::vector<double> radii{70.0, 82.5, 95.0, 107.5, 120.0};  // mm
  double band = 18.75;                                        // mm
  double shell_width = 25.0;                                  // mm; 0 disables the shell term
  double shell_weight = 1.0;
  double prefilter = 0.6;  // shell term only for candidates within this fraction of the best
  // A candidate centre must have occupied cells up to min_depth (mm) away along all six axis
  // directions: a head centre lies deep inside the head, a thin limb's axis does not.
  double min_depth = 50.0;
  // The surface found in the crust must surround the centre: the score is multiplied by
  // 3 λ_min of the mean outer product of the unit directions to those surface voxels (1 for a
  // full sphere, small for the side band of a limb); the crust fraction is capped at 1.
  bool isotropy = true;
};

struct HeadSearchResult {
  bool found = false;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // mm, a voxel centre
  int voxel = -1;
  double radius = 0.0;          // the best head radius (mm)
  double score = 0.0;           // crust_fraction - shell_weight * shell_fraction
  double crust_fraction = 0.0;  // surface voxels in the crust / those of a digital ball
  double isotropy = 1.0;        // 3 λ_min of the direction scatter (1: all round)
  double shell_fraction = 0.0;  // occupied fraction of the outer shell
  int candidates = 0;
};

struct FitResult {
  Cylinder cylinder;
  int members = 0;     // candidate voxels inside the final template
  int iterations = 0;  // re-centring iterations run
  bool converged = false;
};

struct GrowParams {
  double step = 25.0;               // mm added to a dimension per growing step
  double max_length = 1200.0;       // mm
  double max_radius = 300.0;        // mm
  double max_empty_fraction = 0.3;  // a step whose new cells are emptier than this stops
  int reorient_iterations = 3;      // Fig. 7 re-centring iterations after every step
  bool grow_length = true;
  bool grow_width = true;
  bool grow_depth = true;
  bool estimate_cross_axes = true;  // re-estimate width_axis from the members (PCA)
  double length_core = 0.6;         // a length step looks at this core of the new slab
};

struct GrowResult {
  Cylinder cylinder;
  int members = 0;
  int steps = 0;
  bool hit_limit = false;  // some dimension stopped at its maximum, not at empty voxels
};

// Dense occupancy workspace (a constant voxel set, rebuilt per frame without reallocating
// when the grid does not grow). The dense box is the bounding box of the indices plus one
// empty cell on every side.
class OccupancyGrid {
 public:
  OccupancyGrid() = default;
  OccupancyGrid(const Eigen::Ref<const RowMatrixX3i>& indices, const Eigen::Vector3d& origin,
                double voxel_size) {
    assign(indices, origin, voxel_size);
  }

  // Throws std::invalid_argument on a non-positive voxel size, duplicate indices or a
  // bounding box of more than max_cells cells.
  void assign(const Eigen::Ref<const RowMatrixX3i>& indices, const Eigen::Vector3d& origin,
              double voxel_size);

  static constexpr long long max_cells = 64LL * 1024 * 1024;

  int size() const { return static_cast<int>(indices_.rows()); }
  double voxel_size() const { return voxel_size_; }
  const Eigen::Vector3d& origin() const { return origin_; }
  const RowMatrixX3i& indices() const { return indices_; }
  const RowMatrixX3d& centers() const { return centers_; }
  // 1 where a voxel has an empty 6-neighbour (Sec. 6.2: the head search counts these).
  const std::vector<std::uint8_t>& surface() const { return surface_; }
  Eigen::Vector3i dense_shape() const { return dims_; }
  // Grid index of the dense box's first cell (the voxels' minimum index minus one).
  Eigen::Vector3i box_lo() const { return lo_; }
  // Dense cells (voxel id or -1) of the box, cell (i, j, k) at (i * ny + j) * nz + k.
  const std::vector<int>& cells() const { return cell_; }

  // Voxel id at grid index (i, j, k), or -1 when the cell is empty or outside the box.
  int at(int i, int j, int k) const {
    i -= lo_.x();
    j -= lo_.y();
    k -= lo_.z();
    if (i < 0 || j < 0 || k < 0 || i >= dims_.x() || j >= dims_.y() || k >= dims_.z()) return -1;
    return cell_[static_cast<size_t>((static_cast<long long>(i) * dims_.y() + j) * dims_.z() + k)];
  }
  // Voxel id of the cell containing point p (mm), or -1.
  int at_point(const Eigen::Vector3d& p) const;

 private:
  double voxel_size_ = 1.0;
  Eigen::Vector3d origin_ = Eigen::Vector3d::Zero();
  Eigen::Vector3i lo_ = Eigen::Vector3i::Zero();
  Eigen::Vector3i dims_ = Eigen::Vector3i::Zero();
  std::vector<int> cell_;
  RowMatrixX3i indices_;
  RowMatrixX3d centers_;
  std::vector<std::uint8_t> surface_;
};

// std::invalid_argument unless labels holds one entry per voxel of the grid.
void check_labels(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels);

// Connected components of the voxels with labels == select, with 6- or 26-connectivity.
// Returns per-voxel component ids (-1 for voxels not selected), numbered by decreasing size
// (0 = largest); `sizes` receives the size of each component.
LabelVector connected_components(const OccupancyGrid& grid,
                                 const Eigen::Ref<const LabelVector>& labels, int select,
                                 int connectivity, std::vector<int>* sizes);

// Spherical-crust head search (Fig. 6): over candidate centres (voxels with labels ==
// select, within search_radius of `center` when search_radius is finite), the centre whose
// crust inner_radius <= |x - c| <= outer_radius holds the most surface voxels. Surface voxels
// of any label are counted. Throws std::invalid_argument unless 0 <= inner < outer.
CrustResult find_crust_center(const OccupancyGrid& grid,
                              const Eigen::Ref<const LabelVector>& labels, int select,
                              double inner_radius, double outer_radius,
                              const Eigen::Vector3d& center, double search_radius);

// Head search used by labeling and acquisition: like find_crust_center, but with one crust
// per candidate radius, each scored by the fraction of a digital ball's surface voxels it
// finds (so sizes compare fairly), minus shell_weight times the occupied fraction of the
// shell just outside the crust, times how evenly that surface surrounds the centre. The head is the
// one part that is a closed ball with little around it; the torso's front and back or a thigh's
// sides also fill a wide crust (Sec. 7.1's single wide crust finds a chest on 28 of 40 of our
// synthetic first frames).
HeadSearchResult find_head(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                           int select, const HeadSearchParams& params,
                           const Eigen::Vector3d& center, double search_radius);

// The best max_results head candidates of find_head, best first, at least min_separation (mm)
// apart (non-maximum suppression), so that a caller can check each against the torso.
std::vector<HeadSearchResult> find_head_candidates(const OccupancyGrid& grid,
                                                   const Eigen::Ref<const LabelVector>& labels,
                                                   int select, const HeadSearchParams& params,
                                                   const Eigen::Vector3d& center,
                                                   double search_radius, int max_results,
                                                   double min_separation);

// Voxels with label a that have a 26-neighbour with label b (b == -2: any other occupied
// voxel whose label differs from a). Used for the neck (head voxels touching the body) and
// the shoulders/hips (torso voxels touching a limb, Sec. 7.1). Returns the voxel ids.
std::vector<int> touching(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                          int a, int b);

// Fig. 6c-d: the voxels with labels == select inside the sphere |x - center| <= radius become
// `label`; returns their ids (voxel order). *centroid receives their mean and *neck the mean of
// those that touch (26-neighbours) a voxel still labeled select; *has_neck is false when none
// does.
std::vector<int> label_sphere(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels, int select,
                              int label, const Eigen::Vector3d& center, double radius,
                              Eigen::Vector3d* centroid, Eigen::Vector3d* neck, bool* has_neck);

// The head cut of Fig. 6 for several sphere sizes at once: for each threshold t (mm², a squared
// radius) the number of voxels with labels == select and d2 <= t that have a 26-neighbour
// with labels == select and d2 > t (the head voxels that touch the rest of the body when the
// head is the sphere d2 <= t). d2 (M,): the caller's squared distances to the sphere centre.
std::vector<int> sphere_border_counts(const OccupancyGrid& grid,
                                      const Eigen::Ref<const LabelVector>& labels, int select,
                                      const Eigen::Ref<const Eigen::VectorXd>& d2,
                                      const std::vector<double>& thresholds);

// Fig. 7: keep the base at cyl.anchor, point the axis at the centroid of the candidate voxels
// inside the template, repeat until the axis moves less than tol (rad) or max_iter.
// The width axis is carried along (kept perpendicular to the axis).
FitResult fit_template(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                       int select, const Cylinder& start, int max_iter, double tol);

// Fig. 10: grow `start` in length and in both cross-section radii, one step at a time, while
// the cells each step adds are not mostly empty (a cell is "empty" when it holds no candidate
// voxel); re-orient with fit_template after every step.
GrowResult grow_template(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                         int select, const Cylinder& start, const GrowParams& params);

// Width axis of the candidate voxels inside `cyl`: the principal direction of their spread
// perpendicular to cyl.axis, with the sign of cyl.width_axis. Unchanged when fewer than 3.
Eigen::Vector3d cross_section_axis(const OccupancyGrid& grid,
                                   const Eigen::Ref<const LabelVector>& labels, int select,
                                   const Cylinder& cyl);

// Mahalanobis assignment (Sec. 6.2): every voxel with labels == select goes to the part k of
// smallest d² = |diag(1/sigma_k) R_kᵀ (x - c_k)|², or -1 when that d² exceeds max_d2.
// centers (K,3) mm, rotations (K,9) row-major part→world, sigmas (K,3) mm along the part's
// local x, y, z. Writes into out (M,). Throws std::invalid_argument on size mismatch.
void assign_mahalanobis(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                        int select, const Eigen::Ref<const RowMatrixX3d>& centers,
                        const Eigen::Ref<const RowMatrixXd>& rotations,
                        const Eigen::Ref<const RowMatrixX3d>& sigmas, double max_d2,
                        Eigen::Ref<LabelVector> out);

// A predicted body part for the nearest-surface assignment: the segment start→end (mm),
// cross-section radii r_width along width_axis and r_depth along (end-start) x width_axis:
// an elliptic cylinder, flat at start (the joint it hangs from: the torso, or the upper part,
// owns what lies beyond), flat at end too unless rounded (a hemisphere of radius r_width:
// hands and feet).
struct PartShape {
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d end = Eigen::Vector3d(0, 0, -1);
  Eigen::Vector3d width_axis = Eigen::Vector3d(0, 1, 0);
  double r_width = 1.0;
  double r_depth = 1.0;
  bool rounded = true;

  // Approximate signed distance (mm) from p to the part's surface (negative inside): along
  // the ray from the axis across, exact for a circular cross-section.
  double distance(const Eigen::Vector3d& p) const;
};

// Nearest-surface assignment (our refinement of Sec. 6.2's Mahalanobis step): every voxel
// with labels == select goes to the part whose surface is nearest (signed distance, so inside
// a part beats beside another), or -1 when that distance exceeds max_distance. The parts are
// predicted limbs as segments with their radii rather than centroids with spreads: a long
// forearm hanging beside the torso is nearer its own axis than the torso's centroid ellipsoid
// suggests. out (M,) part index, best (M,) its distance, second (M,) the runner-up's distance
// (+inf when K == 1) so that a caller can leave ambiguous voxels out. Throws
// std::invalid_argument on size mismatch or non-positive radii.
void assign_nearest_surface(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                            int select, const std::vector<PartShape>& parts, double max_distance,
                            Eigen::Ref<LabelVector> out, Eigen::Ref<Eigen::VectorXd> best,
                            Eigen::Ref<Eigen::VectorXd> second);

// Sec. 6.2 torso placement at the centroid of its voxels (labeling.py label_voxels,
// torso_from_centroid): `iterations` + 1 times, the centroid t_c of the torso voxels (labels ==
// torso) within core_halfwidth of their mean across width_axis (all of them when fewer than
// min_voxels), moved along `up` by at most max_shift from t_head: t = t_c - ((t_c - t_head)·up)
// up + clip((t_c - t_head)·up) up; between placements the torso voxels are freed (label
// free_label) and those inside the torso template moved there (anchor t + neck_offset, axis
// -up, width_axis, length, radii) are torso again. Stops early (keeping the last placement)
// when fewer than min_voxels are torso. Returns the placement (t_head if none).
Eigen::Vector3d recenter_torso(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels,
                               int torso_label, int free_label, const Eigen::Vector3d& t_head,
                               const Eigen::Vector3d& up, const Eigen::Vector3d& width_axis,
                               const Eigen::Vector3d& neck_offset, double length, double r_width,
                               double r_depth, double core_halfwidth, double max_shift,
                               int iterations, int min_voxels);

// Parameters of label_by_chains (labeling.py LabelingParams: chain_iter, chain_max_turn,
// min_part_voxels, fixed_margin, surface_max_distance).
struct ChainParams {
  int iterations = 3;           // re-aiming passes before the final assignment
  double cos_max_turn = 0.0;    // a part turns only by angles whose cosine is >= this
  int min_part_voxels = 3;      // a part with fewer voxels keeps its direction
  double fixed_margin = 100.0;  // mm: torso voxels this much nearer the torso than any limb
                                // stay torso after the first pass
  double max_distance = 150.0;  // mm: voxels farther outside every part stay unlabeled
  unsigned hold_mask = 0;       // bit q set: limb part q keeps its direction (moved with its
                                // chain only): clasped hands, whose voxels merge
  bool hold_toward = false;     // a part of hold_mask is held in a pass only when its
                                // re-aiming would bring its end nearer the nearest end of the
                                // mask's other parts (the hand the merged hull drags it to);
                                // else it re-aims as any part
  // The head competes with the limb parts of head_mask (bit q: limb part q; 0: off) as the
  // sphere |x - head_center| <= head_radius: in every pass a voxel whose nearest part is one
  // of them, pointing to the head's side of its joint ((end - start)·(head_center - start) >
  // 0: raised), outside that part's surface and nearer the sphere's surface than the part's
  // is left out of the part (unlabeled): the visual hull between an arm raised beside the
  // head and the head (carving's ghost volume) pulled the upper arm's re-aiming and elbow.
  unsigned head_mask = 0;
  Eigen::Vector3d head_center = Eigen::Vector3d::Zero();
  double head_radius = 0.0;
};

// Sec. 6.2 limb labeling by the nearest predicted part surface, the arm and leg chains
// re-aimed at their voxels first (labeling.py ``_label_limbs_by_surface``). parts: K = 2C + 1
// shapes, rows 2c and 2c + 1 the upper and lower part of chain c (its start the joint, the
// lower part's start the upper part's end), the last row the torso, which does not move.
// Each pass assigns every voxel whose label is not `keep` to its nearest part surface (as
// assign_nearest_surface), then turns each upper part about its joint towards the centroid
// of its voxels, moves the lower part's start to the new end of the upper part and turns it
// the same way (at most acos(cos_max_turn) per pass, lengths[q] kept). After the first pass
// the torso voxels whose nearest limb is more than fixed_margin farther stay torso. With a
// head_mask, the voxels the head sphere wins from those parts are unlabeled in every pass. The
// final assignment writes part_labels[part] (or `unlabeled`) into labels for every voxel not
// `keep`; parts receives the re-aimed shapes. Throws std::invalid_argument on size mismatch.
void label_by_chains(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels, int keep,
                     std::vector<PartShape>& parts, const std::vector<double>& lengths,
                     const std::vector<int>& part_labels, int unlabeled, const ChainParams& params);

// One limb of Table 2: its parts (Fig. 17) and points (Table 2 indices).
struct LimbPoints {
  int upper = 0, lower = 0;            // part indices
  int joint = 0, middle = 0, end = 0;  // shoulder/hip, elbow/knee, fingertips/foot
  bool arm = false;                    // the end is the fingertips (farthest voxels from the elbow)
};

// Table 2 measurements from labeled voxels (labeling.py ``measure_points``; the part indices
// are 0 torso, 1 head, 2..9 limbs, labels outside 0..9 are not a part).
struct PointMeasurements {
  static constexpr int n_points = 23, n_parts = 10;
  RowMatrixX3d points =
      RowMatrixX3d::Constant(n_points, 3, std::numeric_limits<double>::quiet_NaN());
  std::array<bool, n_points> valid{};
  std::array<int, n_parts> counts{};
  std::array<double, n_parts> lengths;  // per part, mm, NaN when not measured
  std::vector<double> bend_cos;         // per limb: cosine of the bend, NaN when unknown
  PointMeasurements() { lengths.fill(std::numeric_limits<double>::quiet_NaN()); }
};

// Part centroids (points 0..9, valid with at least min_voxels voxels); per limb: the joint
// from `joints` (rows of the 23 points, when given and the torso is valid) or the centroid of
// the voxels where the upper part and the torso touch (26-neighbours, Sec. 7.1); the middle
// joint where the upper and lower parts touch; the end (arms: the voxels farthest from the
// elbow, pushed out half a voxel; legs: the far end along the part's axis from its half
// nearer the knee); the lengths and bend; and with knee_min_sin finite, a knee bent by more
// than asin(knee_min_sin) where the thigh and shank axes meet. The neck is the caller's.
PointMeasurements measure_points(const OccupancyGrid& grid,
                                 const Eigen::Ref<const LabelVector>& labels,
                                 const std::vector<LimbPoints>& limbs, const RowMatrixX3d* joints,
                                 int min_voxels, double knee_min_sin);

}  // namespace voxmocap
