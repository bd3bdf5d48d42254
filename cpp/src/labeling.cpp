// Voxel geometry for labeling and model acquisition (Sec. 6.2, 7.1). See labeling.hpp.
#include "voxmocap/labeling.hpp"

#include <omp.h>

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>
#include <stdexcept>

namespace voxmocap {

void check_labels(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels) {
  if (labels.size() != grid.size()) {
    std::ostringstream msg;
    msg << "labels: expected one entry per voxel (" << grid.size() << "), got " << labels.size();
    throw std::invalid_argument(msg.str());
  }
}

namespace {

// The 26 neighbour offsets; the first 6 are the face neighbours.
const std::array<Eigen::Vector3i, 26>& neighbour_offsets() {
  static const std::array<Eigen::Vector3i, 26> offsets = [] {
    std::array<Eigen::Vector3i, 26> o;
    int n = 0;
    for (int a = 0; a < 3; ++a)
      for (int s : {-1, 1}) {
        Eigen::Vector3i d = Eigen::Vector3i::Zero();
        d[a] = s;
        o[n++] = d;
      }
    for (int i = -1; i <= 1; ++i)
      for (int j = -1; j <= 1; ++j)
        for (int k = -1; k <= 1; ++k) {
          int nz = (i != 0) + (j != 0) + (k != 0);
          if (nz >= 2) o[n++] = Eigen::Vector3i(i, j, k);
        }
    return o;
  }();
  return offsets;
}

Eigen::Vector3d orthonormal_to(const Eigen::Vector3d& axis, const Eigen::Vector3d& hint) {
  Eigen::Vector3d w = hint - hint.dot(axis) * axis;
  if (w.norm() < 1e-9) {
    // The hint is parallel to the axis: any perpendicular direction will do.
    w = axis.unitOrthogonal();
  }
  return w.normalized();
}

}  // namespace

bool Cylinder::contains(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d d = p - anchor;
  const double s = d.dot(axis);
  if (s < 0.0 || s > length) return false;
  const double u = d.dot(width_axis) / r_width;
  const double v = d.dot(axis.cross(width_axis)) / r_depth;
  return u * u + v * v <= 1.0;
}

namespace {

// Cylinder::contains with the depth axis (axis x width_axis) computed once by the caller: the
// same arithmetic, for loops over many points.
inline bool contains(const Cylinder& c, const Eigen::Vector3d& depth, const Eigen::Vector3d& p) {
  const Eigen::Vector3d d = p - c.anchor;
  const double s = d.dot(c.axis);
  if (s < 0.0 || s > c.length) return false;
  const double u = d.dot(c.width_axis) / c.r_width;
  const double v = d.dot(depth) / c.r_depth;
  return u * u + v * v <= 1.0;
}

}  // namespace

void OccupancyGrid::assign(const Eigen::Ref<const RowMatrixX3i>& indices,
                           const Eigen::Vector3d& origin, double voxel_size) {
  if (!(voxel_size > 0.0) || !std::isfinite(voxel_size)) {
    throw std::invalid_argument("voxel_size: expected a positive length in mm");
  }
  if (!origin.allFinite()) throw std::invalid_argument("origin: expected finite coordinates");
  voxel_size_ = voxel_size;
  origin_ = origin;
  const Eigen::Index m = indices.rows();
  indices_ = indices;
  if (m == 0) {
    lo_.setZero();
    dims_.setZero();
    cell_.clear();
    centers_.resize(0, 3);
    surface_.clear();
    return;
  }
  const Eigen::Vector3i mn = indices.colwise().minCoeff().transpose();
  const Eigen::Vector3i mx = indices.colwise().maxCoeff().transpose();
  lo_ = mn.array() - 1;
  const Eigen::Vector3i dims = (mx - mn).array() + 3;
  const long long cells = static_cast<long long>(dims.x()) * dims.y() * dims.z();
  if (cells > max_cells) {
    std::ostringstream msg;
    msg << "indices: the voxels span " << dims.x() << "x" << dims.y() << "x" << dims.z()
        << " cells, more than the " << max_cells << " a labeling grid may hold";
    throw std::invalid_argument(msg.str());
  }
  dims_ = dims;
  cell_.assign(static_cast<size_t>(cells), -1);
  for (Eigen::Index v = 0; v < m; ++v) {
    const Eigen::Vector3i c = indices.row(v).transpose() - lo_;
    int& slot = cell_[static_cast<size_t>(
        (static_cast<long long>(c.x()) * dims_.y() + c.y()) * dims_.z() + c.z())];
    if (slot >= 0) {
      std::ostringstream msg;
      msg << "indices: voxel " << v << " repeats voxel " << slot << " at (" << indices(v, 0) << ", "
          << indices(v, 1) << ", " << indices(v, 2) << ")";
      throw std::invalid_argument(msg.str());
    }
    slot = static_cast<int>(v);
  }
  centers_.resize(m, 3);
  surface_.assign(static_cast<size_t>(m), 0);
  const auto& nb = neighbour_offsets();
  for (Eigen::Index v = 0; v < m; ++v) {
    const Eigen::Vector3i c = indices.row(v).transpose();
    centers_.row(v) = (origin_ + voxel_size_ * c.cast<double>()).transpose();
    for (int n = 0; n < 6; ++n) {
      const Eigen::Vector3i q = c + nb[static_cast<size_t>(n)];
      if (at(q.x(), q.y(), q.z()) < 0) {
        surface_[static_cast<size_t>(v)] = 1;
        break;
      }
    }
  }
}

int OccupancyGrid::at_point(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d g = (p - origin_) / voxel_size_;
  return at(static_cast<int>(std::lround(g.x())), static_cast<int>(std::lround(g.y())),
            static_cast<int>(std::lround(g.z())));
}

LabelVector connected_components(const OccupancyGrid& grid,
                                 const Eigen::Ref<const LabelVector>& labels, int select,
                                 int connectivity, std::vector<int>* sizes) {
  check_labels(grid, labels);
  if (connectivity != 6 && connectivity != 26) {
    throw std::invalid_argument("connectivity: expected 6 or 26, got " +
                                std::to_string(connectivity));
  }
  const int m = grid.size();
  const int n_nb = connectivity == 6 ? 6 : 26;
  const auto& nb = neighbour_offsets();
  LabelVector comp = LabelVector::Constant(m, -1);
  std::vector<int> stack;
  std::vector<int> raw_sizes;
  stack.reserve(static_cast<size_t>(m));
  for (int seed = 0; seed < m; ++seed) {
    if (labels[seed] != select || comp[seed] >= 0) continue;
    const int id = static_cast<int>(raw_sizes.size());
    int count = 0;
    comp[seed] = id;
    stack.push_back(seed);
    while (!stack.empty()) {
      const int v = stack.back();
      stack.pop_back();
      ++count;
      const Eigen::Vector3i c = grid.indices().row(v).transpose();
      for (int n = 0; n < n_nb; ++n) {
        const Eigen::Vector3i q = c + nb[static_cast<size_t>(n)];
        const int w = grid.at(q.x(), q.y(), q.z());
        if (w >= 0 && comp[w] < 0 && labels[w] == select) {
          comp[w] = id;
          stack.push_back(w);
        }
      }
    }
    raw_sizes.push_back(count);
  }
  // Renumber by decreasing size (stable: ties keep discovery order).
  std::vector<int> order(raw_sizes.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return raw_sizes[static_cast<size_t>(a)] > raw_sizes[static_cast<size_t>(b)];
  });
  std::vector<int> rank(raw_sizes.size());
  for (size_t r = 0; r < order.size(); ++r)
    rank[static_cast<size_t>(order[r])] = static_cast<int>(r);
  for (int v = 0; v < m; ++v)
    if (comp[v] >= 0) comp[v] = rank[static_cast<size_t>(comp[v])];
  if (sizes) {
    sizes->resize(raw_sizes.size());
    for (size_t r = 0; r < order.size(); ++r)
      (*sizes)[r] = raw_sizes[static_cast<size_t>(order[r])];
  }
  return comp;
}

CrustResult find_crust_center(const OccupancyGrid& grid,
                              const Eigen::Ref<const LabelVector>& labels, int select,
                              double inner_radius, double outer_radius,
                              const Eigen::Vector3d& center, double search_radius) {
  check_labels(grid, labels);
  if (!(inner_radius >= 0.0) || !(outer_radius > inner_radius) || !std::isfinite(outer_radius)) {
    std::ostringstream msg;
    msg << "crust radii: expected 0 <= inner < outer, got inner " << inner_radius << ", outer "
        << outer_radius;
    throw std::invalid_argument(msg.str());
  }
  const bool local = std::isfinite(search_radius);
  if (local && !center.allFinite())
    throw std::invalid_argument("center: expected finite coordinates");
  CrustResult result;
  const int m = grid.size();
  if (m == 0) return result;

  // Integer offsets of the crust, in voxel units (centre-to-centre distances).
  const double vs = grid.voxel_size();
  const double rin = inner_radius / vs, rout = outer_radius / vs;
  const int reach = static_cast<int>(std::ceil(rout));
  std::vector<Eigen::Vector3i> crust;
  for (int i = -reach; i <= reach; ++i)
    for (int j = -reach; j <= reach; ++j)
      for (int k = -reach; k <= reach; ++k) {
        const double r = std::sqrt(double(i * i + j * j + k * k));
        if (r >= rin && r <= rout) crust.emplace_back(i, j, k);
      }
  // Candidate centres first, so the parallel loop is uniform.
  std::vector<int> cand;
  cand.reserve(static_cast<size_t>(m));
  const double r2 = local ? search_radius * search_radius : 0.0;
  for (int v = 0; v < m; ++v) {
    if (labels[v] != select) continue;
    if (local && (grid.centers().row(v).transpose() - center).squaredNorm() > r2) continue;
    cand.push_back(v);
  }
  result.candidates = static_cast<int>(cand.size());
  if (cand.empty()) return result;

  const auto& surface = grid.surface();
  const int nc = static_cast<int>(cand.size());
  const int nthreads = std::max(1, omp_get_max_threads());
  std::vector<std::pair<int, int>> best(static_cast<size_t>(nthreads),
                                        {-1, -1});  // (score, candidate)
#pragma omp parallel num_threads(nthreads)
  {
    std::pair<int, int> mine{-1, -1};
#pragma omp for schedule(static)
    for (int c = 0; c < nc; ++c) {
      const Eigen::Vector3i g = grid.indices().row(cand[static_cast<size_t>(c)]).transpose();
      int score = 0;
      for (const auto& d : crust) {
        const int w = grid.at(g.x() + d.x(), g.y() + d.y(), g.z() + d.z());
        score += (w >= 0 && surface[static_cast<size_t>(w)]);
      }
      if (score > mine.first) mine = {score, c};
    }
    best[static_cast<size_t>(omp_get_thread_num())] = mine;
  }
  std::pair<int, int> top{-1, -1};
  for (const auto& b : best)
    if (b.first > top.first || (b.first == top.first && b.second >= 0 && b.second < top.second))
      top = b;
  if (top.second < 0) return result;
  result.found = true;
  result.voxel = cand[static_cast<size_t>(top.second)];
  result.score = top.first;
  result.center = grid.centers().row(result.voxel).transpose();
  return result;
}

namespace {

std::vector<Eigen::Vector3i> shell_offsets(double rin_vox, double rout_vox) {
  std::vector<Eigen::Vector3i> out;
  const int reach = static_cast<int>(std::ceil(rout_vox));
  for (int i = -reach; i <= reach; ++i)
    for (int j = -reach; j <= reach; ++j)
      for (int k = -reach; k <= reach; ++k) {
        const double r = std::sqrt(double(i * i + j * j + k * k));
        if (r >= rin_vox && r <= rout_vox) out.emplace_back(i, j, k);
      }
  return out;
}

// Surface voxels (6-neighbour outside) of a digital ball of radius r_vox that fall inside the
// crust [rin_vox, rout_vox]: what a perfect head of that size would score.
int ball_surface_in_crust(double r_vox, double rin_vox, double rout_vox) {
  const int reach = static_cast<int>(std::ceil(r_vox)) + 1;
  auto in_ball = [&](int i, int j, int k) {
    return double(i * i + j * j + k * k) <= r_vox * r_vox;
  };
  int n = 0;
  for (int i = -reach; i <= reach; ++i)
    for (int j = -reach; j <= reach; ++j)
      for (int k = -reach; k <= reach; ++k) {
        if (!in_ball(i, j, k)) continue;
        const bool surf = !in_ball(i + 1, j, k) || !in_ball(i - 1, j, k) || !in_ball(i, j + 1, k) ||
                          !in_ball(i, j - 1, k) || !in_ball(i, j, k + 1) || !in_ball(i, j, k - 1);
        const double r = std::sqrt(double(i * i + j * j + k * k));
        n += surf && r >= rin_vox && r <= rout_vox;
      }
  return std::max(n, 1);
}

// The grid's occupancy (bit 0) and surface flag (bit 1) in a dense box padded by `pad` empty
// cells on every side, for probes at fixed linear offsets up to `pad` cells away.
class ProbeVolume {
 public:
  ProbeVolume(const OccupancyGrid& grid, int pad) : grid_(grid) {
    const Eigen::Vector3i d = grid.dense_shape();  // the grid's box already has one empty layer
    lo_ = grid.box_lo().array() - pad;
    ny_ = d.y() + 2 * pad;
    nz_ = d.z() + 2 * pad;
    const long long cells = static_cast<long long>(d.x() + 2 * pad) * ny_ * nz_;
    if (cells > 4 * OccupancyGrid::max_cells)
      throw std::invalid_argument("head search: the crusts reach too far for this grid");
    flags_.assign(static_cast<size_t>(cells), 0);
    const auto& surface = grid.surface();
    for (int v = 0; v < grid.size(); ++v)
      flags_[static_cast<size_t>(linear(v))] =
          static_cast<std::uint8_t>(1 | (surface[static_cast<size_t>(v)] ? 2 : 0));
  }
  std::ptrdiff_t offset(const Eigen::Vector3i& d) const {
    return (static_cast<std::ptrdiff_t>(d.x()) * ny_ + d.y()) * nz_ + d.z();
  }
  const std::uint8_t* at(int v) const { return flags_.data() + linear(v); }

 private:
  std::ptrdiff_t linear(int v) const {
    const Eigen::Vector3i c = grid_.indices().row(v).transpose() - lo_;
    return (static_cast<std::ptrdiff_t>(c.x()) * ny_ + c.y()) * nz_ + c.z();
  }
  const OccupancyGrid& grid_;
  Eigen::Vector3i lo_;
  std::ptrdiff_t ny_ = 0, nz_ = 0;
  std::vector<std::uint8_t> flags_;
};

}  // namespace

std::vector<HeadSearchResult> find_head_candidates(const OccupancyGrid& grid,
                                                   const Eigen::Ref<const LabelVector>& labels,
                                                   int select, const HeadSearchParams& params,
                                                   const Eigen::Vector3d& center,
                                                   double search_radius, int max_results,
                                                   double min_separation) {
  check_labels(grid, labels);
  if (params.radii.empty())
    throw std::invalid_argument("head search: expected at least one radius");
  for (double r : params.radii)
    if (!(r > 0.0) || !std::isfinite(r))
      throw std::invalid_argument("head search: radii must be positive");
  if (!(params.band > 0.0) || !(params.shell_width >= 0.0)) {
    throw std::invalid_argument("head search: expected band > 0 and shell_width >= 0");
  }
  const bool local = std::isfinite(search_radius);
  if (local && !center.allFinite())
    throw std::invalid_argument("center: expected finite coordinates");
  const int m = grid.size();
  if (m == 0) return {};
  const double vs = grid.voxel_size();
  const int nr = static_cast<int>(params.radii.size());
  std::vector<std::vector<Eigen::Vector3i>> crusts(static_cast<size_t>(nr)),
      shells(static_cast<size_t>(nr));
  std::vector<double> expected(static_cast<size_t>(nr));
  for (int q = 0; q < nr; ++q) {
    const double r = params.radii[static_cast<size_t>(q)] / vs, b = params.band / vs;
    crusts[static_cast<size_t>(q)] = shell_offsets(std::max(r - b, 0.0), r + b);
    if (params.shell_width > 0.0)
      shells[static_cast<size_t>(q)] = shell_offsets(r + b + 1e-6, r + b + params.shell_width / vs);
    expected[static_cast<size_t>(q)] = ball_surface_in_crust(r, std::max(r - b, 0.0), r + b);
  }
  // A padded copy of the occupancy (bit 0) and surface (bit 1) flags, so that every crust,
  // shell and depth probe is one byte load at a fixed linear offset, without bounds checks
  // (the searches below are ~10^5-10^7 probes; the same cells and sums as OccupancyGrid::at).
  const int depth = static_cast<int>(std::floor(params.min_depth / vs + 1e-9));
  int pad = std::max(depth, 1);
  for (int q = 0; q < nr; ++q) {
    for (const auto& d : crusts[static_cast<size_t>(q)])
      pad = std::max(pad, d.cwiseAbs().maxCoeff());
    for (const auto& d : shells[static_cast<size_t>(q)])
      pad = std::max(pad, d.cwiseAbs().maxCoeff());
  }
  const ProbeVolume vol(grid, pad);
  std::vector<std::vector<std::ptrdiff_t>> crust_lin(static_cast<size_t>(nr)),
      shell_lin(static_cast<size_t>(nr));
  // Unit directions to the crust offsets and their outer products (isotropy term), in crust order.
  std::vector<std::vector<std::array<double, 6>>> crust_uu(static_cast<size_t>(nr));
  for (int q = 0; q < nr; ++q) {
    for (const auto& d : crusts[static_cast<size_t>(q)]) {
      crust_lin[static_cast<size_t>(q)].push_back(vol.offset(d));
      const Eigen::Vector3d u = d.cast<double>().normalized();
      crust_uu[static_cast<size_t>(q)].push_back({u.x() * u.x(), u.x() * u.y(), u.x() * u.z(),
                                                  u.y() * u.y(), u.y() * u.z(), u.z() * u.z()});
    }
    for (const auto& d : shells[static_cast<size_t>(q)])
      shell_lin[static_cast<size_t>(q)].push_back(vol.offset(d));
  }
  std::vector<int> cand;
  cand.reserve(static_cast<size_t>(m));
  const double r2 = local ? search_radius * search_radius : 0.0;
  const auto& nb = neighbour_offsets();
  std::array<std::ptrdiff_t, 6> face{};
  for (int n = 0; n < 6; ++n) face[static_cast<size_t>(n)] = vol.offset(nb[static_cast<size_t>(n)]);
  for (int v = 0; v < m; ++v) {
    if (labels[v] != select) continue;
    if (local && (grid.centers().row(v).transpose() - center).squaredNorm() > r2) continue;
    const std::uint8_t* base = vol.at(v);
    bool deep = true;
    for (int n = 0; n < 6 && deep; ++n)
      for (int s = 1; s <= depth && deep; ++s) deep = base[s * face[static_cast<size_t>(n)]] & 1;
    if (deep) cand.push_back(v);
  }
  if (cand.empty()) return {};
  const int nc = static_cast<int>(cand.size());
  // Parallel only when the probes outnumber the cost of waking the second thread on a loaded
  // machine (the tracking search near the prediction is ~10^5 probes, the first frame's ~10^7).
  long long probes = 0;
  for (int q = 0; q < nr; ++q)
    probes += static_cast<long long>(crusts[static_cast<size_t>(q)].size());
  const bool parallel = probes * nc > 2000000LL;
  // Stage 1: crust fractions for every candidate and radius.
  std::vector<double> frac(static_cast<size_t>(nc) * static_cast<size_t>(nr));
#pragma omp parallel for schedule(static) if (parallel)
  for (int c = 0; c < nc; ++c) {
    const std::uint8_t* base = vol.at(cand[static_cast<size_t>(c)]);
    for (int q = 0; q < nr; ++q) {
      int score = 0;
      for (const std::ptrdiff_t o : crust_lin[static_cast<size_t>(q)]) score += (base[o] >> 1) & 1;
      frac[static_cast<size_t>(c) * nr + q] =
          std::min(score / expected[static_cast<size_t>(q)], 1.0);
    }
  }
  const double best1 = *std::max_element(frac.begin(), frac.end());
  // Stage 2: the outer-shell and isotropy terms for the promising candidates only; each
  // candidate keeps its best radius.
  std::vector<HeadSearchResult> per(static_cast<size_t>(nc));
#pragma omp parallel for schedule(dynamic, 16) if (parallel)
  for (int c = 0; c < nc; ++c) {
    HeadSearchResult& mine = per[static_cast<size_t>(c)];
    mine.score = -std::numeric_limits<double>::infinity();
    const std::uint8_t* base = vol.at(cand[static_cast<size_t>(c)]);
    for (int q = 0; q < nr; ++q) {
      const double f = frac[static_cast<size_t>(c) * nr + q];
      if (f < params.prefilter * best1) continue;
      double shell = 0.0;
      const auto& sh = shell_lin[static_cast<size_t>(q)];
      if (!sh.empty()) {
        int occ = 0;
        for (const std::ptrdiff_t o : sh) occ += base[o] & 1;
        shell = static_cast<double>(occ) / static_cast<double>(sh.size());
      }
      double iso = 1.0;
      if (params.isotropy) {
        // S = mean of u uᵀ over the surface voxels in the crust (summed in crust order).
        double s00 = 0, s01 = 0, s02 = 0, s11 = 0, s12 = 0, s22 = 0;
        int hits = 0;
        const auto& lin = crust_lin[static_cast<size_t>(q)];
        const auto& uu = crust_uu[static_cast<size_t>(q)];
        for (size_t i = 0; i < lin.size(); ++i) {
          if (!((base[lin[i]] >> 1) & 1)) continue;
          s00 += uu[i][0];
          s01 += uu[i][1];
          s02 += uu[i][2];
          s11 += uu[i][3];
          s12 += uu[i][4];
          s22 += uu[i][5];
          ++hits;
        }
        iso = 0.0;
        if (hits > 0) {
          Eigen::Matrix3d S;
          S << s00, s01, s02, s01, s11, s12, s02, s12, s22;
          Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es;
          es.computeDirect(S / hits, Eigen::EigenvaluesOnly);
          iso = std::clamp(3.0 * es.eigenvalues()(0), 0.0, 1.0);
        }
      }
      const double score = f * iso - params.shell_weight * shell;
      if (score > mine.score) {
        mine.found = true;
        mine.score = score;
        mine.radius = params.radii[static_cast<size_t>(q)];
        mine.crust_fraction = f;
        mine.shell_fraction = shell;
        mine.isotropy = iso;
      }
    }
  }
  // Best first, then non-maximum suppression: candidates closer than min_separation to a
  // better one are dropped.
  std::vector<int> order;
  for (int c = 0; c < nc; ++c)
    if (per[static_cast<size_t>(c)].found) order.push_back(c);
  std::stable_sort(order.begin(), order.end(), [&](int x, int y) {
    return per[static_cast<size_t>(x)].score > per[static_cast<size_t>(y)].score;
  });
  std::vector<HeadSearchResult> out;
  const double sep2 = min_separation * min_separation;
  for (int c : order) {
    if (static_cast<int>(out.size()) >= max_results) break;
    const Eigen::Vector3d p = grid.centers().row(cand[static_cast<size_t>(c)]).transpose();
    bool far = true;
    for (const auto& o : out) far = far && (o.center - p).squaredNorm() >= sep2;
    if (!far) continue;
    HeadSearchResult r = per[static_cast<size_t>(c)];
    r.voxel = cand[static_cast<size_t>(c)];
    r.center = p;
    r.candidates = nc;
    out.push_back(r);
  }
  return out;
}

HeadSearchResult find_head(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                           int select, const HeadSearchParams& params,
                           const Eigen::Vector3d& center, double search_radius) {
  auto all = find_head_candidates(grid, labels, select, params, center, search_radius, 1, 0.0);
  if (all.empty()) {
    HeadSearchResult none;
    return none;
  }
  return all.front();
}

std::vector<int> touching(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                          int a, int b) {
  check_labels(grid, labels);
  const auto& nb = neighbour_offsets();
  std::vector<int> out;
  if (b >= 0 && a != b) {
    // Touching is symmetric: when b is the smaller set (a limb against the torso), mark the
    // a-neighbours of the b voxels instead of searching round every a voxel.
    int na = 0, nb_count = 0;
    for (int v = 0; v < grid.size(); ++v) {
      na += labels[v] == a;
      nb_count += labels[v] == b;
    }
    if (nb_count < na) {
      std::vector<std::uint8_t> mark(static_cast<size_t>(grid.size()), 0);
      for (int v = 0; v < grid.size(); ++v) {
        if (labels[v] != b) continue;
        const Eigen::Vector3i c = grid.indices().row(v).transpose();
        for (const auto& d : nb) {
          const int w = grid.at(c.x() + d.x(), c.y() + d.y(), c.z() + d.z());
          if (w >= 0 && labels[w] == a) mark[static_cast<size_t>(w)] = 1;
        }
      }
      for (int v = 0; v < grid.size(); ++v)
        if (mark[static_cast<size_t>(v)]) out.push_back(v);
      return out;
    }
  }
  for (int v = 0; v < grid.size(); ++v) {
    if (labels[v] != a) continue;
    const Eigen::Vector3i c = grid.indices().row(v).transpose();
    for (const auto& d : nb) {
      const int w = grid.at(c.x() + d.x(), c.y() + d.y(), c.z() + d.z());
      if (w >= 0 && (b == -2 ? labels[w] != a : labels[w] == b)) {
        out.push_back(v);
        break;
      }
    }
  }
  return out;
}

std::vector<int> sphere_border_counts(const OccupancyGrid& grid,
                                      const Eigen::Ref<const LabelVector>& labels, int select,
                                      const Eigen::Ref<const Eigen::VectorXd>& d2,
                                      const std::vector<double>& thresholds) {
  check_labels(grid, labels);
  if (d2.size() != grid.size()) {
    std::ostringstream msg;
    msg << "d2: expected " << grid.size() << " entries (one per voxel), got " << d2.size();
    throw std::invalid_argument(msg.str());
  }
  std::vector<int> counts(thresholds.size(), 0);
  if (thresholds.empty()) return counts;
  const double t_max = *std::max_element(thresholds.begin(), thresholds.end());
  const auto& nb = neighbour_offsets();
  // A voxel inside the sphere d2 <= t touches the outside when its farthest selected
  // neighbour is beyond t: d2[v] <= t < far[v].
  std::vector<std::pair<double, double>> inside;  // (d2, farthest neighbour's d2)
  for (int v = 0; v < grid.size(); ++v) {
    if (labels[v] != select || !(d2[v] <= t_max)) continue;
    const Eigen::Vector3i c = grid.indices().row(v).transpose();
    double far = -std::numeric_limits<double>::infinity();
    for (const auto& d : nb) {
      const int w = grid.at(c.x() + d.x(), c.y() + d.y(), c.z() + d.z());
      if (w >= 0 && labels[w] == select) far = std::max(far, d2[w]);
    }
    inside.emplace_back(d2[v], far);
  }
  for (size_t i = 0; i < thresholds.size(); ++i) {
    const double t = thresholds[i];
    int n = 0;
    for (const auto& [dv, far] : inside) n += dv <= t && far > t;
    counts[i] = n;
  }
  return counts;
}

namespace {

// Centroid of the candidate voxels inside cyl; returns the member count.
int template_centroid(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                      int select, const Cylinder& cyl, Eigen::Vector3d* centroid) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  const Eigen::Vector3d depth = cyl.axis.cross(cyl.width_axis);
  for (int v = 0; v < grid.size(); ++v) {
    if (labels[v] != select) continue;
    const Eigen::Vector3d p = grid.centers().row(v).transpose();
    if (contains(cyl, depth, p)) {
      sum += p;
      ++n;
    }
  }
  if (n > 0) *centroid = sum / n;
  return n;
}

void check_cylinder(const Cylinder& c) {
  if (!c.anchor.allFinite() || !c.axis.allFinite() || !c.width_axis.allFinite() ||
      c.axis.norm() < 1e-9) {
    throw std::invalid_argument("template: anchor and axis must be finite, axis non-zero");
  }
  if (!(c.length > 0.0) || !(c.r_width > 0.0) || !(c.r_depth > 0.0)) {
    throw std::invalid_argument("template: length and radii must be > 0");
  }
}

}  // namespace

FitResult fit_template(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                       int select, const Cylinder& start, int max_iter, double tol) {
  check_labels(grid, labels);
  check_cylinder(start);
  FitResult r;
  r.cylinder = start;
  Cylinder& c = r.cylinder;
  c.axis.normalize();
  c.width_axis = orthonormal_to(c.axis, c.width_axis);
  for (int it = 0; it < max_iter; ++it) {
    Eigen::Vector3d centroid;
    const int n = template_centroid(grid, labels, select, c, &centroid);
    r.members = n;
    r.iterations = it + 1;
    if (n == 0) return r;
    const Eigen::Vector3d d = centroid - c.anchor;
    if (d.norm() < 1e-6) {
      r.converged = true;
      return r;
    }
    const Eigen::Vector3d axis = d.normalized();
    const double moved = std::acos(std::clamp(axis.dot(c.axis), -1.0, 1.0));
    c.axis = axis;
    c.width_axis = orthonormal_to(axis, c.width_axis);
    if (moved < tol) {
      r.converged = true;
      r.members = template_centroid(grid, labels, select, c, &centroid);
      return r;
    }
  }
  return r;
}

Eigen::Vector3d cross_section_axis(const OccupancyGrid& grid,
                                   const Eigen::Ref<const LabelVector>& labels, int select,
                                   const Cylinder& cyl) {
  check_labels(grid, labels);
  const Eigen::Vector3d u = orthonormal_to(cyl.axis, cyl.width_axis);
  const Eigen::Vector3d w = cyl.axis.cross(u);
  const Eigen::Vector3d cyl_depth = cyl.axis.cross(cyl.width_axis);
  Eigen::Vector2d mean = Eigen::Vector2d::Zero();
  Eigen::Matrix2d sxx = Eigen::Matrix2d::Zero();
  int n = 0;
  for (int v = 0; v < grid.size(); ++v) {
    if (labels[v] != select) continue;
    const Eigen::Vector3d p = grid.centers().row(v).transpose();
    if (!contains(cyl, cyl_depth, p)) continue;
    const Eigen::Vector3d d = p - cyl.anchor;
    const Eigen::Vector2d q(d.dot(u), d.dot(w));
    mean += q;
    sxx += q * q.transpose();
    ++n;
  }
  if (n < 3) return u;
  mean /= n;
  const Eigen::Matrix2d cov = sxx / n - mean * mean.transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(cov);
  Eigen::Vector2d e = es.eigenvectors().col(1);  // largest eigenvalue last
  if (e.x() < 0) e = -e;                         // keep the side of the previous width axis
  return (e.x() * u + e.y() * w).normalized();
}

GrowResult grow_template(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                         int select, const Cylinder& start, const GrowParams& params) {
  check_labels(grid, labels);
  check_cylinder(start);
  if (!(params.step > 0.0) ||
      !(params.max_empty_fraction >= 0.0 && params.max_empty_fraction <= 1.0)) {
    throw std::invalid_argument("grow params: expected step > 0 and 0 <= max_empty_fraction <= 1");
  }
  GrowResult r;
  Cylinder c = start;
  c.axis.normalize();
  c.width_axis = orthonormal_to(c.axis, c.width_axis);
  bool active[3] = {params.grow_length, params.grow_width, params.grow_depth};
  const double vs = grid.voxel_size();

  // Fraction of the grid cells inside `bigger` but not inside `smaller` that hold no
  // candidate voxel (the "empty voxels" of Sec. 7.1). Cells are sampled at their centres.
  // Emptiness of the grid cells inside `bigger` but not inside `smaller` (cells sampled at
  // their centres; "empty" = holds no candidate voxel). A length step adds a slab at the
  // far end: its empty fraction. A radius step adds a sleeve along the whole length: the
  // median over axial slices of one voxel, so that a narrow neck at the top or the gap
  // between the legs at the bottom does not stop the growth of the whole side.
  std::vector<long> slice_added, slice_empty;
  std::vector<double> fractions;
  // For a radius step only the cells that the step pushes outward count: those nearer the
  // grown axis (width or depth) than the other, in normalised section coordinates.
  auto empty_fraction = [&](const Cylinder& smaller, const Cylinder& bigger, int dim) {
    const bool sleeve = dim != 0;
    const Eigen::Vector3d depth_axis = bigger.axis.cross(bigger.width_axis);
    const Eigen::Vector3d small_depth = smaller.axis.cross(smaller.width_axis);
    const bool shared = smaller.anchor == bigger.anchor && smaller.axis == bigger.axis &&
                        smaller.width_axis == bigger.width_axis;
    const Eigen::Vector3d e = bigger.anchor + bigger.length * bigger.axis;
    const double rr = std::max(bigger.r_width, bigger.r_depth);
    // A length step adds cells only at the far end, beyond the smaller template's length (the
    // two share anchor, axes and radii): the box round that slab holds them all.
    const Eigen::Vector3d b0 =
        dim == 0 && smaller.length <= bigger.length && smaller.r_width == bigger.r_width &&
                smaller.r_depth == bigger.r_depth && smaller.anchor == bigger.anchor &&
                smaller.axis == bigger.axis && smaller.width_axis == bigger.width_axis
            ? Eigen::Vector3d(bigger.anchor + smaller.length * bigger.axis)
            : bigger.anchor;
    const Eigen::Vector3d lo = b0.cwiseMin(e).array() - rr;
    const Eigen::Vector3d hi = b0.cwiseMax(e).array() + rr;
    const Eigen::Vector3i glo = ((lo - grid.origin()) / vs).array().floor().cast<int>();
    const Eigen::Vector3i ghi = ((hi - grid.origin()) / vs).array().ceil().cast<int>();
    const size_t n_slices = static_cast<size_t>(std::ceil(bigger.length / vs)) + 1;
    slice_added.assign(n_slices, 0);
    slice_empty.assign(n_slices, 0);
    long added = 0, empty = 0;
    for (int i = glo.x(); i <= ghi.x(); ++i)
      for (int j = glo.y(); j <= ghi.y(); ++j)
        for (int k = glo.z(); k <= ghi.z(); ++k) {
          const Eigen::Vector3d p = grid.origin() + vs * Eigen::Vector3d(i, j, k);
          const Eigen::Vector3d d = p - bigger.anchor;
          double dw, dd;
          if (shared) {
            // Both templates from the same frame: the projections once, the same tests.
            const double s = d.dot(bigger.axis);
            if (s < 0.0 || s > bigger.length) continue;
            dw = d.dot(bigger.width_axis);
            dd = d.dot(depth_axis);
            const double ub = dw / bigger.r_width, vb = dd / bigger.r_depth;
            if (!(ub * ub + vb * vb <= 1.0)) continue;
            if (s <= smaller.length) {
              const double us = dw / smaller.r_width, vs_ = dd / smaller.r_depth;
              if (us * us + vs_ * vs_ <= 1.0) continue;
            }
          } else {
            if (!contains(bigger, depth_axis, p) || contains(smaller, small_depth, p)) continue;
            dw = d.dot(bigger.width_axis);
            dd = d.dot(depth_axis);
          }
          {
            const double u = std::abs(dw) / bigger.r_width;
            const double v = std::abs(dd) / bigger.r_depth;
            if ((dim == 1 && u < v) || (dim == 2 && v < u)) continue;
            // A length step is judged on the core of the new slab: a body part that tapers
            // (a waist) empties the rim first, the parting of the legs empties the core.
            if (dim == 0 && u * u + v * v > params.length_core * params.length_core) continue;
          }
          const int w = grid.at(i, j, k);
          const bool is_empty = (w < 0 || labels[w] != select);
          ++added;
          empty += is_empty;
          const size_t sl =
              std::min(n_slices - 1, static_cast<size_t>(std::max(0.0, d.dot(bigger.axis) / vs)));
          ++slice_added[sl];
          slice_empty[sl] += is_empty;
        }
    if (added == 0) return 0.0;
    if (!sleeve) return static_cast<double>(empty) / static_cast<double>(added);
    fractions.clear();
    std::vector<double>& fr = fractions;
    for (size_t sl = 0; sl < n_slices; ++sl)
      if (slice_added[sl] > 0)
        fr.push_back(static_cast<double>(slice_empty[sl]) / static_cast<double>(slice_added[sl]));
    std::nth_element(fr.begin(), fr.begin() + static_cast<long>(fr.size() / 2), fr.end());
    return fr[fr.size() / 2];
  };

  const int max_steps =
      4 * static_cast<int>(std::ceil((params.max_length + 2 * params.max_radius) / params.step));
  // A dimension that cannot grow now may grow after another one has (an elliptic section
  // grows in depth only once it is wide enough, and the other way round): growth stops when
  // no dimension can take a step without taking in empty cells (Fig. 10d).
  while ((active[0] || active[1] || active[2]) && r.steps < max_steps) {
    bool grew = false;
    for (int dim = 0; dim < 3; ++dim) {
      if (!active[dim]) continue;
      Cylinder g = c;
      double& value = dim == 0 ? g.length : dim == 1 ? g.r_width : g.r_depth;
      const double limit = dim == 0 ? params.max_length : params.max_radius;
      if (value + params.step > limit) {
        active[dim] = false;
        r.hit_limit = true;
        continue;
      }
      value += params.step;
      if (empty_fraction(c, g, dim) <= params.max_empty_fraction) {
        c = g;
        grew = true;
      }
    }
    if (!grew) break;
    // Re-orient at every growing step (Fig. 10c) so the growth follows the body part.
    if (params.reorient_iterations > 0) {
      c = fit_template(grid, labels, select, c, params.reorient_iterations, 1e-3).cylinder;
    }
    if (params.estimate_cross_axes && c.r_width != c.r_depth) {
      c.width_axis = cross_section_axis(grid, labels, select, c);
    }
    ++r.steps;
  }
  r.cylinder = c;
  Eigen::Vector3d centroid;
  r.members = template_centroid(grid, labels, select, c, &centroid);
  return r;
}

void assign_mahalanobis(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                        int select, const Eigen::Ref<const RowMatrixX3d>& centers,
                        const Eigen::Ref<const RowMatrixXd>& rotations,
                        const Eigen::Ref<const RowMatrixX3d>& sigmas, double max_d2,
                        Eigen::Ref<LabelVector> out) {
  check_labels(grid, labels);
  const Eigen::Index k = centers.rows();
  if (rotations.rows() != k || rotations.cols() != 9 || sigmas.rows() != k) {
    std::ostringstream msg;
    msg << "parts: expected centers (K,3), rotations (K,9), sigmas (K,3) with the same K; got K = "
        << k << ", rotations (" << rotations.rows() << "," << rotations.cols() << "), sigmas ("
        << sigmas.rows() << ",3)";
    throw std::invalid_argument(msg.str());
  }
  if (out.size() != grid.size()) throw std::invalid_argument("out: expected one entry per voxel");
  if ((sigmas.array() <= 0.0).any())
    throw std::invalid_argument("sigmas: expected positive values");
  const int m = grid.size();
#pragma omp parallel for schedule(static)
  for (int v = 0; v < m; ++v) {
    if (labels[v] != select) {
      out[v] = -1;
      continue;
    }
    const Eigen::Vector3d p = grid.centers().row(v).transpose();
    double best = std::numeric_limits<double>::infinity();
    int arg = -1;
    for (Eigen::Index q = 0; q < k; ++q) {
      const Eigen::Vector3d d = p - centers.row(q).transpose();
      double d2 = 0.0;
      for (int a = 0; a < 3; ++a) {
        // Column a of the part→world rotation is the part's local axis a in world.
        const double l =
            rotations(q, a) * d.x() + rotations(q, 3 + a) * d.y() + rotations(q, 6 + a) * d.z();
        const double s = l / sigmas(q, a);
        d2 += s * s;
      }
      if (d2 < best) {
        best = d2;
        arg = static_cast<int>(q);
      }
    }
    out[v] = best <= max_d2 ? arg : -1;
  }
}

namespace {

// A PartShape with its frame precomputed once per call (unit axis z, width axis w, depth
// axis x = z × w): the distance is then a handful of dot products per voxel.
struct PartFrame {
  Eigen::Vector3d start, end, z, w, x;
  double len, r_width, r_depth;
  bool rounded;

  // A bounding sphere: distance(p) >= |p - mid| - bound for every p (the surface lies
  // inside the sphere, and inside the part the distance is at least -max radius).
  Eigen::Vector3d mid;
  double bound;
  double r_max;

  // True when distance(p) > b for sure: distance(p) >= |p - segment| - r_max (the surface is
  // within r_max of the axis, and inside the distance is >= -r_max), with 1 µm of slack for
  // rounding. No square root: the parts that cannot win are skipped for a few products.
  bool cannot_beat(const Eigen::Vector3d& p, double b) const {
    const double t = b + r_max + 1e-3;
    if (t <= 0.0) return true;
    // First the bounding sphere (|p - segment| >= |p - mid| - len / 2), then the segment.
    const double ts = t + 0.5 * len;
    if ((p - mid).squaredNorm() >= ts * ts) return true;
    const Eigen::Vector3d d = p - start;
    const double s = d.dot(z);
    const double along = std::max({-s, s - len, 0.0});
    const double c2 = d.squaredNorm() - s * s;
    return along * along + c2 >= t * t;
  }

  explicit PartFrame(const PartShape& q)
      : start(q.start), end(q.end), r_width(q.r_width), r_depth(q.r_depth), rounded(q.rounded) {
    const Eigen::Vector3d seg = end - start;
    len = seg.norm();
    mid = 0.5 * (start + end);
    bound = 0.5 * len + 2.0 * std::max(r_width, r_depth);
    r_max = std::max(r_width, r_depth);
    z = len > 1e-9 ? Eigen::Vector3d(seg / len) : Eigen::Vector3d(0, 0, -1);
    w = q.width_axis - q.width_axis.dot(z) * z;
    const double wn = w.norm();
    w = wn > 1e-9 ? Eigen::Vector3d(w / wn) : z.unitOrthogonal();
    x = z.cross(w);
  }

  double distance(const Eigen::Vector3d& p) const {
    const Eigen::Vector3d d = p - start;
    const double s = d.dot(z);
    // Beyond a rounded end: distance to the end cap (a hemisphere of radius r_width).
    if (rounded && s > len) return (p - end).norm() - r_width;
    const double u = d.dot(w), v = d.dot(x);
    const double c = std::sqrt(u * u + v * v);
    const double a = u / r_width, b = v / r_depth;
    const double rho = std::sqrt(a * a + b * b);
    // Along the ray from the axis through p the ellipse is at c / rho.
    const double d_cross = rho > 1e-12 ? c * (1.0 - 1.0 / rho) : -std::min(r_width, r_depth);
    const double d_along = std::max(-s, s - len);
    if (d_along > 0.0 && d_cross > 0.0) return std::sqrt(d_along * d_along + d_cross * d_cross);
    return std::max(d_cross, d_along);
  }
};

}  // namespace

double PartShape::distance(const Eigen::Vector3d& p) const { return PartFrame(*this).distance(p); }

void assign_nearest_surface(const OccupancyGrid& grid, const Eigen::Ref<const LabelVector>& labels,
                            int select, const std::vector<PartShape>& parts, double max_distance,
                            Eigen::Ref<LabelVector> out, Eigen::Ref<Eigen::VectorXd> best,
                            Eigen::Ref<Eigen::VectorXd> second) {
  check_labels(grid, labels);
  const int m = grid.size();
  if (out.size() != m || best.size() != m || second.size() != m)
    throw std::invalid_argument("out, best, second: expected one entry per voxel");
  for (const PartShape& q : parts)
    if (!(q.r_width > 0.0) || !(q.r_depth > 0.0))
      throw std::invalid_argument("parts: expected positive radii");
  const int k = static_cast<int>(parts.size());
  std::vector<PartFrame> frames;
  frames.reserve(parts.size());
  for (const PartShape& q : parts) frames.emplace_back(q);
  constexpr double inf = std::numeric_limits<double>::infinity();
#pragma omp parallel for schedule(static)
  for (int v = 0; v < m; ++v) {
    out[v] = -1;
    best[v] = second[v] = inf;
    if (labels[v] != select) continue;
    const Eigen::Vector3d p = grid.centers().row(v).transpose();
    double b1 = inf, b2 = inf;
    int arg = -1;
    for (int q = 0; q < k; ++q) {
      const PartFrame& f = frames[static_cast<size_t>(q)];
      // Cannot beat the runner-up: skip (most voxels are far from most parts).
      if ((p - f.mid).squaredNorm() >= (b2 + f.bound) * (b2 + f.bound) && b2 + f.bound > 0.0)
        continue;
      const double dq = f.distance(p);
      if (dq < b1) {
        b2 = b1;
        b1 = dq;
        arg = q;
      } else if (dq < b2) {
        b2 = dq;
      }
    }
    best[v] = b1;
    second[v] = b2;
    out[v] = b1 <= max_distance ? arg : -1;
  }
}

}  // namespace voxmocap

namespace voxmocap {

namespace {

// The nearest part for point p (or -1 beyond max_distance) and its distance, trying part
// `first` (the previous pass's, or -1) before the others so that most parts are skipped by
// their bounds. Ties go to the lower part index, as in assign_nearest_surface's loop in index
// order, so the argmin is the same. `cached` (or NaN) is the distance to the last part,
// which does not move between passes (the torso); *last receives it when computed.
inline int nearest_one(const std::vector<PartFrame>& frames, const Eigen::Vector3d& p,
                       double max_distance, int first, double cached, double* best, double* last) {
  double b1 = std::numeric_limits<double>::infinity();
  int arg = -1;
  const int k = static_cast<int>(frames.size());
  auto consider = [&](int q) {
    const PartFrame& f = frames[static_cast<size_t>(q)];
    double dq;
    if (q == k - 1 && !std::isnan(cached)) {
      dq = cached;
    } else {
      if (f.cannot_beat(p, b1)) return;
      dq = f.distance(p);
      if (q == k - 1) *last = dq;
    }
    if (dq < b1 || (dq == b1 && q < arg)) {
      b1 = dq;
      arg = q;
    }
  };
  if (first >= 0) consider(first);
  for (int q = 0; q < k; ++q)
    if (q != first) consider(q);
  *best = b1;
  return b1 <= max_distance ? arg : -1;
}

// Whether the runner-up to part `arg` (distance best) is more than margin farther:
// assign_nearest_surface's second - best > margin, computing only the parts that could be
// nearer than best + margin (the others are, by their bounds, and cannot decide it).
inline bool runner_up_beyond(const std::vector<PartFrame>& frames, const Eigen::Vector3d& p,
                             int arg, double best, double margin) {
  const int k = static_cast<int>(frames.size());
  double b2 = std::numeric_limits<double>::infinity();
  for (int q = 0; q < k; ++q) {
    if (q == arg) continue;
    const PartFrame& f = frames[static_cast<size_t>(q)];
    if (f.cannot_beat(p, best + margin)) continue;
    b2 = std::min(b2, f.distance(p));
  }
  return b2 - best > margin;
}

// Rows of v scaled to unit length, zero rows kept (labeling.py _units; same arithmetic).
inline Eigen::Vector3d unit_or_zero(const Eigen::Vector3d& v) {
  const double n = std::sqrt(v.x() * v.x() + v.y() * v.y() + v.z() * v.z());
  const double s = n > 1e-12 ? n : 1.0;
  return Eigen::Vector3d(v.x() / s, v.y() / s, v.z() / s);
}

}  // namespace

void label_by_chains(const OccupancyGrid& grid, Eigen::Ref<LabelVector> labels, int keep,
                     std::vector<PartShape>& parts, const std::vector<double>& lengths,
                     const std::vector<int>& part_labels, int unlabeled,
                     const ChainParams& params) {
  check_labels(grid, labels);
  const int k = static_cast<int>(parts.size());
  if (k < 1 || k % 2 != 1 || static_cast<int>(lengths.size()) != k - 1 ||
      static_cast<int>(part_labels.size()) != k) {
    std::ostringstream msg;
    msg << "chains: expected 2C + 1 parts (C chains and the torso), 2C lengths and 2C + 1 part "
           "labels; got "
        << k << " parts, " << lengths.size() << " lengths, " << part_labels.size() << " labels";
    throw std::invalid_argument(msg.str());
  }
  for (const PartShape& q : parts)
    if (!(q.r_width > 0.0) || !(q.r_depth > 0.0))
      throw std::invalid_argument("parts: expected positive radii");
  if (params.iterations < 0) throw std::invalid_argument("chains: expected iterations >= 0");
  const int m = grid.size();
  const int n_limb = k - 1;
  const auto& centers = grid.centers();
  std::vector<int> part(static_cast<size_t>(m), -1);
  std::vector<std::uint8_t> fixed(static_cast<size_t>(m), 0);
  // The torso does not move between passes: its distances are kept.
  std::vector<double> torso_distance(static_cast<size_t>(m),
                                     std::numeric_limits<double>::quiet_NaN());
  std::vector<PartFrame> frames;
  frames.reserve(static_cast<size_t>(k));
  std::vector<long> count(static_cast<size_t>(k));
  std::vector<Eigen::Vector3d> sum(static_cast<size_t>(k));
  std::vector<Eigen::Vector3d> moved_end(static_cast<size_t>(k), Eigen::Vector3d::Zero());
  std::vector<std::uint8_t> head_competes(static_cast<size_t>(k), 0);
  for (int it = 0; it <= params.iterations; ++it) {
    frames.clear();
    for (const PartShape& q : parts) frames.emplace_back(q);
    // The head competes with a part of head_mask only while the part points to the head's
    // side of its joint (an arm raised beside the head, not one hanging or swung in front).
    for (int q = 0; q < k; ++q) {
      const PartShape& s = parts[static_cast<size_t>(q)];
      head_competes[static_cast<size_t>(q)] =
          q < n_limb && q < 32 && ((params.head_mask >> q) & 1u) &&
          (s.end - s.start).dot(params.head_center - s.start) > 0.0;
    }
    // Parallel only for fine grids: at 25 mm (~4000 voxels) a pass is ~0.1 ms, less than
    // waking a second thread costs on a loaded machine.
#pragma omp parallel for schedule(static) if (m > 20000)
    for (int v = 0; v < m; ++v) {
      int& pv = part[static_cast<size_t>(v)];
      if (labels[v] == keep) {
        pv = -1;
        continue;
      }
      if (fixed[static_cast<size_t>(v)]) {
        pv = n_limb;
        continue;
      }
      const Eigen::Vector3d p = centers.row(v).transpose();
      double& dt = torso_distance[static_cast<size_t>(v)];
      double best = 0.0;
      pv = nearest_one(frames, p, params.max_distance, it == 0 ? n_limb : pv, dt, &best, &dt);
      // A voxel outside a raised part of head_mask and nearer the head sphere: the hull
      // between them.
      if (pv >= 0 && head_competes[static_cast<size_t>(pv)] && best > 0.0 &&
          (p - params.head_center).norm() - params.head_radius < best)
        pv = -1;
      // Torso voxels with every limb surface far away stay torso in the later passes.
      if (it == 0 && pv == n_limb && runner_up_beyond(frames, p, pv, best, params.fixed_margin))
        fixed[static_cast<size_t>(v)] = 1;
    }
    if (it == params.iterations) break;
    // Centroid of each part's voxels, summed in voxel order (as numpy's bincount).
    std::fill(count.begin(), count.end(), 0L);
    std::fill(sum.begin(), sum.end(), Eigen::Vector3d::Zero());
    for (int v = 0; v < m; ++v) {
      const int pv = part[static_cast<size_t>(v)];
      if (pv < 0) continue;
      ++count[static_cast<size_t>(pv)];
      Eigen::Vector3d& s = sum[static_cast<size_t>(pv)];
      s.x() += centers(v, 0);
      s.y() += centers(v, 1);
      s.z() += centers(v, 2);
    }
    // Upper parts turn about their fixed joint, then the lower parts start at the re-aimed
    // middle joint of their chain and turn about it (Fig. 7's re-centring, one part at a time).
    for (int j = 0; j < 2; ++j) {
      if (j == 1 && params.hold_toward) {
        // the held parts' ends as their chains moved them this pass, before any re-aims
        for (int q = 1; q < n_limb && q < 32; q += 2)
          if ((params.hold_mask >> q) & 1u) {
            const PartShape& s = parts[static_cast<size_t>(q)];
            moved_end[static_cast<size_t>(q)] =
                s.end + (parts[static_cast<size_t>(q - 1)].end - s.start);
          }
      }
      for (int q = j; q < n_limb; q += 2) {
        PartShape& s = parts[static_cast<size_t>(q)];
        if (j == 1) {
          const Eigen::Vector3d shift = parts[static_cast<size_t>(q - 1)].end - s.start;
          s.start += shift;
          s.end += shift;
        }
        const double n = static_cast<double>(std::max(count[static_cast<size_t>(q)], 1L));
        const Eigen::Vector3d& t = sum[static_cast<size_t>(q)];
        const Eigen::Vector3d mean(t.x() / n, t.y() / n, t.z() / n);
        const Eigen::Vector3d old_dir = unit_or_zero(s.end - s.start);
        const Eigen::Vector3d new_dir = unit_or_zero(mean - s.start);
        const double c =
            old_dir.x() * new_dir.x() + old_dir.y() * new_dir.y() + old_dir.z() * new_dir.z();
        bool held = q < 32 && ((params.hold_mask >> q) & 1u) != 0;
        const double l = lengths[static_cast<size_t>(q)];
        const Eigen::Vector3d aimed(s.start.x() + l * new_dir.x(), s.start.y() + l * new_dir.y(),
                                    s.start.z() + l * new_dir.z());
        if (held && params.hold_toward && j == 1) {
          // held only when the re-aiming turns the part toward another held part's end
          double from = std::numeric_limits<double>::infinity(), to = from;
          for (int o = 1; o < n_limb && o < 32; o += 2) {
            if (o == q || ((params.hold_mask >> o) & 1u) == 0) continue;
            const Eigen::Vector3d& other = moved_end[static_cast<size_t>(o)];
            const double d_from = (s.end - other).norm();
            if (d_from < from) {
              from = d_from;
              to = (aimed - other).norm();
            }
          }
          held = to < from;
        }
        if (!held && count[static_cast<size_t>(q)] >= params.min_part_voxels &&
            c >= params.cos_max_turn)
          s.end = aimed;
      }
    }
  }
  for (int v = 0; v < m; ++v) {
    if (labels[v] == keep) continue;
    const int pv = part[static_cast<size_t>(v)];
    labels[v] = pv >= 0 ? part_labels[static_cast<size_t>(pv)] : unlabeled;
  }
}

}  // namespace voxmocap
