// Table 2 measurement points from labeled voxels (Sec. 6.2, 7.1). See labeling.hpp.
//
// The arithmetic follows labeling.py's numpy formulation step by step (sums in voxel order,
// the same selections and thresholds), so that the points agree with it to rounding.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "voxmocap/labeling.hpp"

namespace voxmocap {

namespace {

constexpr int kTorso = 0;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// v / |v|, or (0, 0, -1) for a zero vector (labeling.py _unit).
Eigen::Vector3d unit_or_down(const Eigen::Vector3d& v) {
  const double n = std::sqrt(v.x() * v.x() + v.y() * v.y() + v.z() * v.z());
  if (!(n > 1e-12)) return Eigen::Vector3d(0.0, 0.0, -1.0);
  return Eigen::Vector3d(v.x() / n, v.y() / n, v.z() / n);
}

double dot3(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return a.x() * b.x() + a.y() * b.y() + a.z() * b.z();
}

// Sequential sum of the voxel centres in `ids` order (numpy's mean over axis 0).
struct Accumulator {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  long n = 0;
  void add(const RowMatrixX3d& c, int v) {
    sum.x() += c(v, 0);
    sum.y() += c(v, 1);
    sum.z() += c(v, 2);
    ++n;
  }
  Eigen::Vector3d mean() const {
    const double d = static_cast<double>(n);
    return Eigen::Vector3d(sum.x() / d, sum.y() / d, sum.z() / d);
  }
};

}  // namespace

PointMeasurements measure_points(const OccupancyGrid& grid,
                                 const Eigen::Ref<const LabelVector>& labels,
                                 const std::vector<LimbPoints>& limbs, const RowMatrixX3d* joints,
                                 int min_voxels, double knee_min_sin) {
  using PM = PointMeasurements;
  check_labels(grid, labels);
  for (const LimbPoints& l : limbs) {
    const bool parts_ok = l.upper >= 2 && l.upper < PM::n_parts && l.lower >= 2 &&
                          l.lower < PM::n_parts && l.upper != l.lower;
    const bool points_ok = std::min({l.joint, l.middle, l.end}) >= 0 &&
                           std::max({l.joint, l.middle, l.end}) < PM::n_points;
    if (!parts_ok || !points_ok)
      throw std::invalid_argument("limbs: expected limb parts in 2..9 and points in 0..22");
  }
  if (joints && joints->rows() != PM::n_points) {
    std::ostringstream msg;
    msg << "joints: expected shape (23, 3), got (" << joints->rows() << ", 3)";
    throw std::invalid_argument(msg.str());
  }
  PM out;
  out.bend_cos.assign(limbs.size(), kNaN);
  const int m = grid.size();
  const RowMatrixX3d& centers = grid.centers();
  const double vs = grid.voxel_size();

  // Part centroids (points 0..9), and each part's voxels in voxel order.
  std::array<Accumulator, PM::n_parts> part_sum;
  std::array<std::vector<int>, PM::n_parts> ids;
  for (int v = 0; v < m; ++v) {
    const int l = labels[v];
    if (l < 0 || l >= PM::n_parts) continue;
    part_sum[static_cast<size_t>(l)].add(centers, v);
    ids[static_cast<size_t>(l)].push_back(v);
  }
  for (int p = 0; p < PM::n_parts; ++p) {
    const Accumulator& a = part_sum[static_cast<size_t>(p)];
    out.counts[static_cast<size_t>(p)] = static_cast<int>(a.n);
    if (a.n >= min_voxels && a.n > 0) {
      out.points.row(p) = a.mean().transpose();
      out.valid[static_cast<size_t>(p)] = true;
    }
  }
  auto valid = [&](int p) { return out.valid[static_cast<size_t>(p)]; };
  auto point = [&](int p) -> Eigen::Vector3d { return out.points.row(p).transpose(); };
  auto set_point = [&](int p, const Eigen::Vector3d& x) {
    out.points.row(p) = x.transpose();
    out.valid[static_cast<size_t>(p)] = true;
  };

  // Which parts each voxel's 26-neighbours belong to (bit p: part p), for the limb voxels and
  // the voxels next to them: every border below has a limb part on one side, and touching is
  // symmetric. "Voxels of part a touching part b" is then a mask test (OccupancyGrid::touching).
  std::vector<std::uint16_t> near(static_cast<size_t>(m), 0);
  {
    static const std::array<Eigen::Vector3i, 26> nb = [] {
      std::array<Eigen::Vector3i, 26> o;
      int n = 0;
      for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
          for (int k = -1; k <= 1; ++k)
            if (i || j || k) o[static_cast<size_t>(n++)] = Eigen::Vector3i(i, j, k);
      return o;
    }();
    const Eigen::Vector3i dims = grid.dense_shape(), lo = grid.box_lo();
    const std::ptrdiff_t ny = dims.y(), nz = dims.z();
    std::array<std::ptrdiff_t, 26> off{};
    for (size_t n = 0; n < nb.size(); ++n) off[n] = (nb[n].x() * ny + nb[n].y()) * nz + nb[n].z();
    const std::vector<int>& cells = grid.cells();
    // The box has an empty layer round the voxels: every neighbour cell is inside it.
    for (int p = 2; p < PM::n_parts; ++p)
      for (const int v : ids[static_cast<size_t>(p)]) {
        const Eigen::Vector3i c = grid.indices().row(v).transpose() - lo;
        const std::ptrdiff_t base = (c.x() * ny + c.y()) * nz + c.z();
        std::uint16_t bits = 0;
        for (const std::ptrdiff_t o : off) {
          const int w = cells[static_cast<size_t>(base + o)];
          if (w < 0) continue;
          const int l = labels[w];
          if (l < 0 || l >= PM::n_parts) continue;
          bits |= static_cast<std::uint16_t>(1u << l);
          near[static_cast<size_t>(w)] |= static_cast<std::uint16_t>(1u << p);
        }
        near[static_cast<size_t>(v)] |= bits;
      }
  }
  // Centroid of the voxels of a touching b, then those of b touching a (in voxel order each).
  auto border = [&](int a, int b) {
    Accumulator acc;
    for (const int v : ids[static_cast<size_t>(a)])
      if ((near[static_cast<size_t>(v)] >> b) & 1) acc.add(centers, v);
    for (const int v : ids[static_cast<size_t>(b)])
      if ((near[static_cast<size_t>(v)] >> a) & 1) acc.add(centers, v);
    return acc;
  };

  for (size_t li = 0; li < limbs.size(); ++li) {
    const LimbPoints& L = limbs[li];
    if (joints && valid(kTorso)) {
      set_point(L.joint, joints->row(L.joint).transpose());
    } else if (valid(kTorso) && valid(L.upper)) {
      const Accumulator acc = border(L.upper, kTorso);
      if (acc.n) set_point(L.joint, acc.mean());
    }
    if (!(valid(L.upper) && valid(L.lower))) continue;
    const Accumulator knee = border(L.upper, L.lower);
    if (knee.n == 0) continue;
    const Eigen::Vector3d mid = knee.mean();
    set_point(L.middle, mid);
    const std::vector<int>& lower_ids = ids[static_cast<size_t>(L.lower)];
    auto rel = [&](int v) {
      return Eigen::Vector3d(centers(v, 0) - mid.x(), centers(v, 1) - mid.y(),
                             centers(v, 2) - mid.z());
    };
    auto dist = [&](int v) {
      const Eigen::Vector3d d = rel(v);
      return std::sqrt(d.x() * d.x() + d.y() * d.y() + d.z() * d.z());
    };
    Eigen::Vector3d tip;
    Eigen::Vector3d axis;
    if (L.arm) {
      // Fingertips: the voxels farthest from the elbow, half a voxel further out.
      double dmax = -std::numeric_limits<double>::infinity();
      for (int v : lower_ids) dmax = std::max(dmax, dist(v));
      Accumulator far;
      for (int v : lower_ids)
        if (dist(v) >= dmax - vs) far.add(centers, v);
      tip = far.mean();
      const Eigen::Vector3d direction = unit_or_down(tip - mid);
      tip = Eigen::Vector3d(tip.x() + 0.5 * vs * direction.x(), tip.y() + 0.5 * vs * direction.y(),
                            tip.z() + 0.5 * vs * direction.z());
    } else {
      // Feet: the far end along the axis from the knee through the half of the calf nearer it.
      axis = unit_or_down(point(L.lower) - mid);
      double dmax = -std::numeric_limits<double>::infinity();
      for (int v : lower_ids) dmax = std::max(dmax, dot3(rel(v), axis));
      Accumulator shank;
      for (int v : lower_ids)
        if (dot3(rel(v), axis) <= 0.5 * dmax) shank.add(centers, v);
      if (shank.n >= min_voxels) {
        axis = unit_or_down(shank.mean() - mid);
        dmax = -std::numeric_limits<double>::infinity();
        for (int v : lower_ids) dmax = std::max(dmax, dot3(rel(v), axis));
      }
      Accumulator far;
      for (int v : lower_ids)
        if (dot3(rel(v), axis) >= dmax - vs) far.add(centers, v);
      const Eigen::Vector3d t = far.mean();
      const double s = dot3(t - mid, axis) + 0.5 * vs;
      tip = Eigen::Vector3d(mid.x() + axis.x() * s, mid.y() + axis.y() * s, mid.z() + axis.z() * s);
    }
    // The end point, the lengths and the bend (from the border's middle joint).
    const Eigen::Vector3d direction = unit_or_down(tip - mid);
    set_point(L.end, tip);
    const Eigen::Vector3d lower_dir = tip - mid;
    out.lengths[static_cast<size_t>(L.lower)] = std::sqrt(dot3(lower_dir, lower_dir));
    if (valid(L.joint)) {
      const Eigen::Vector3d upper_dir = mid - point(L.joint);
      out.lengths[static_cast<size_t>(L.upper)] = std::sqrt(dot3(upper_dir, upper_dir));
      out.bend_cos[li] = dot3(unit_or_down(upper_dir), direction);
    }
    if (L.arm || !std::isfinite(knee_min_sin) || !valid(L.joint)) continue;
    // A clearly bent knee: the midpoint of the closest approach of the thigh's axis (hip
    // through its centroid) and the shank's principal axis (calf voxels nearer the knee than
    // 0.6 of the farthest); the border voxels spread into the fold behind the knee.
    const Eigen::Vector3d J = point(L.joint);
    const Eigen::Vector3d u = unit_or_down(point(L.upper) - J);
    double dmax = -std::numeric_limits<double>::infinity();
    for (int v : lower_ids) dmax = std::max(dmax, dist(v));
    Accumulator shank;
    for (int v : lower_ids)
      if (dist(v) <= 0.6 * dmax) shank.add(centers, v);
    if (shank.n < 4) continue;
    const Eigen::Vector3d c = shank.mean();
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    for (int v : lower_ids)
      if (dist(v) <= 0.6 * dmax) {
        const Eigen::Vector3d d = centers.row(v).transpose() - c;
        scatter.noalias() += d * d.transpose();
      }
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(scatter);
    const Eigen::Vector3d w = es.eigenvectors().col(2);  // the largest spread
    const Eigen::Vector3d uxw = u.cross(w);
    if (std::sqrt(dot3(uxw, uxw)) < knee_min_sin) continue;
    const double b = dot3(u, w), d = dot3(u, J - c), e = dot3(w, J - c);
    const double den = 1.0 - b * b;
    const double s_ = (b * e - d) / den, t_ = (e - b * d) / den;
    out.points.row(L.middle) = (0.5 * (J + s_ * u + c + t_ * w)).transpose();
  }
  return out;
}

std::vector<int> label_sphere(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels, int select,
                              int label, const Eigen::Vector3d& center, double radius,
                              Eigen::Vector3d* centroid, Eigen::Vector3d* neck, bool* has_neck) {
  check_labels(grid, labels);
  if (label == select) throw std::invalid_argument("label: expected a label other than select");
  const RowMatrixX3d& centers = grid.centers();
  const double r2 = radius * radius;
  std::vector<int> ids;
  Accumulator inside;
  for (int v = 0; v < grid.size(); ++v) {
    if (labels[v] != select) continue;
    const double dx = centers(v, 0) - center.x(), dy = centers(v, 1) - center.y(),
                 dz = centers(v, 2) - center.z();
    if (!(dx * dx + dy * dy + dz * dz <= r2)) continue;
    ids.push_back(v);
    inside.add(centers, v);
  }
  for (const int v : ids) labels[v] = label;
  *centroid = ids.empty() ? Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN())
                          : inside.mean();
  // The neck: the head voxels next to the rest of the body (OccupancyGrid::touching).
  Accumulator border;
  const Eigen::Vector3i dims = grid.dense_shape(), lo = grid.box_lo();
  const std::ptrdiff_t ny = dims.y(), nz = dims.z();
  const std::vector<int>& cells = grid.cells();
  for (const int v : ids) {
    const Eigen::Vector3i c = grid.indices().row(v).transpose() - lo;
    const std::ptrdiff_t base = (c.x() * ny + c.y()) * nz + c.z();
    bool touches = false;
    for (int i = -1; i <= 1 && !touches; ++i)
      for (int j = -1; j <= 1 && !touches; ++j)
        for (int k = -1; k <= 1 && !touches; ++k) {
          const int w = cells[static_cast<size_t>(base + (i * ny + j) * nz + k)];
          touches = w >= 0 && labels[w] == select;
        }
    if (touches) border.add(centers, v);
  }
  *has_neck = border.n > 0;
  if (*has_neck) *neck = border.mean();
  return ids;
}

Cylinder make_cylinder(const Eigen::Vector3d& anchor, const Eigen::Vector3d& axis,
                       const Eigen::Vector3d& width_axis, double length, double r_width,
                       double r_depth) {
  if (!(axis.norm() > 1e-12)) throw std::invalid_argument("axis: expected a non-zero vector");
  Cylinder c;
  c.anchor = anchor;
  c.axis = axis.normalized();
  const Eigen::Vector3d w = width_axis - width_axis.dot(c.axis) * c.axis;
  c.width_axis = w.norm() > 1e-9 ? Eigen::Vector3d(w.normalized()) : c.axis.unitOrthogonal();
  c.length = length;
  c.r_width = r_width;
  c.r_depth = std::isnan(r_depth) ? r_width : r_depth;
  return c;
}

Eigen::Vector3d recenter_torso(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels,
                               int torso_label, int free_label, const Eigen::Vector3d& t_head,
                               const Eigen::Vector3d& up, const Eigen::Vector3d& width_axis,
                               const Eigen::Vector3d& neck_offset, double length, double r_width,
                               double r_depth, double core_halfwidth, double max_shift,
                               int iterations, int min_voxels) {
  check_labels(grid, labels);
  if (iterations < 0) throw std::invalid_argument("iterations: expected >= 0");
  const int m = grid.size();
  const RowMatrixX3d& centers = grid.centers();
  Eigen::Vector3d t_new = t_head;
  std::vector<int> torso;
  torso.reserve(static_cast<size_t>(m));
  for (int it = 0; it <= iterations; ++it) {
    torso.clear();
    Accumulator all;
    for (int v = 0; v < m; ++v)
      if (labels[v] == torso_label) {
        torso.push_back(v);
        all.add(centers, v);
      }
    if (static_cast<int>(torso.size()) < min_voxels || torso.empty()) break;
    // Only the core across the width: arms against the body fall inside the template at
    // its top and pulled the centroid up.
    const Eigen::Vector3d mean = all.mean();
    Accumulator core;
    for (const int v : torso) {
      const Eigen::Vector3d d(centers(v, 0) - mean.x(), centers(v, 1) - mean.y(),
                              centers(v, 2) - mean.z());
      if (std::abs(dot3(d, width_axis)) <= core_halfwidth) core.add(centers, v);
    }
    const Eigen::Vector3d t_c = (core.n >= min_voxels ? core : all).mean();
    const Eigen::Vector3d rel = t_c - t_head;
    const double along = dot3(rel, up);
    const double shift = std::clamp(along, -max_shift, max_shift);
    t_new = Eigen::Vector3d(t_c.x() - along * up.x() + shift * up.x(),
                            t_c.y() - along * up.y() + shift * up.y(),
                            t_c.z() - along * up.z() + shift * up.z());
    if (it == iterations) break;
    for (const int v : torso) labels[v] = free_label;
    const Cylinder moved =
        make_cylinder(t_new + neck_offset, -up, width_axis, length, r_width, r_depth);
    for (int v = 0; v < m; ++v)
      if (labels[v] == free_label && moved.contains(centers.row(v).transpose()))
        labels[v] = torso_label;
  }
  return t_new;
}

}  // namespace voxmocap
