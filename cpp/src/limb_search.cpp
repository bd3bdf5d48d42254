#include "voxmocap/limb_search.hpp"

#include <omp.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <string>

namespace voxmocap::limbs {

std::uint8_t Evidence::value_at(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d q = (p - origin) / voxel_size;
  const int i = static_cast<int>(std::floor(q.x())) - lo.x();
  const int j = static_cast<int>(std::floor(q.y())) - lo.y();
  const int k = static_cast<int>(std::floor(q.z())) - lo.z();
  if (i < 0 || j < 0 || k < 0 || i >= shape.x() || j >= shape.y() || k >= shape.z()) return 0;
  return near[(static_cast<size_t>(i) * shape.y() + j) * shape.z() + k];
}

bool Evidence::near_at(const Eigen::Vector3d& p) const { return value_at(p) != 0; }

namespace {

double segment_distance2(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                         const Eigen::Vector3d& ab, double ab2) {
  const double t = ab2 > 1e-9 ? std::clamp((p - a).dot(ab) / ab2, 0.0, 1.0) : 0.0;
  return (p - (a + t * ab)).squaredNorm();
}

}  // namespace

bool Obstacles::inside(const Eigen::Vector3d& p, const std::vector<const Segment*>& of) const {
  const Eigen::Vector3d l =
      torso.topLeftCorner<3, 3>().transpose() * (p - torso.topRightCorner<3, 1>());
  const double ex = l.x() / torso_half.x(), ey = l.y() / torso_half.y();
  if (ex * ex + ey * ey <= 1.0 && std::abs(l.z()) <= torso_half.z()) return true;
  if ((p - head).squaredNorm() <= 0.64 * head_radius * head_radius) return true;
  for (const Segment* s : of) {
    const Eigen::Vector3d ab = s->b - s->a;
    if (segment_distance2(p, s->a, ab, ab.squaredNorm()) <= 0.64 * s->radius * s->radius)
      return true;
  }
  return false;
}

bool Obstacles::inside(const Eigen::Vector3d& p) const {
  const Eigen::Vector3d l =
      torso.topLeftCorner<3, 3>().transpose() * (p - torso.topRightCorner<3, 1>());
  const double ex = l.x() / torso_half.x(), ey = l.y() / torso_half.y();
  if (ex * ex + ey * ey <= 1.0 && std::abs(l.z()) <= torso_half.z()) return true;
  if ((p - head).squaredNorm() <= 0.64 * head_radius * head_radius) return true;
  for (const Segment& s : limbs) {
    const Eigen::Vector3d ab = s.b - s.a;
    if (segment_distance2(p, s.a, ab, ab.squaredNorm()) <= 0.64 * s.radius * s.radius) return true;
  }
  return false;
}

namespace {

// Samples along a -> b (from `start` mm past a): (empty, inside obstacles) weighted to the
// part's length in half-voxel steps; a sample next to the torso's hull only (cell value 2)
// counts `torso_empty` as empty, and an empty one at t >= `hand_from` (fraction of a -> b)
// counts `hand_empty` times that. `near_limbs` (workspace) gets the obstacle limbs whose
// bounding sphere meets the segment's: the others cannot hold a sample, so the answer is
// Obstacles::inside's with fewer tests.
void axis_terms(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double start, double step,
                const Evidence& ev, const Obstacles& ob, std::vector<const Segment*>& near_limbs,
                double torso_empty, double hand_from, double hand_empty, double& empty,
                double& blocked) {
  const double L = (b - a).norm();
  const int n = std::max(static_cast<int>(L / step), 1);
  const double s0 = std::min(start / std::max(L, 1e-9), 1.0);
  const double per = (L / step) / n;
  const Eigen::Vector3d mid = 0.5 * (a + b);
  near_limbs.clear();
  for (const Segment& s : ob.limbs) {
    const double reach = 0.5 * L + 0.5 * (s.b - s.a).norm() + 0.8 * s.radius + 1e-6;
    if ((0.5 * (s.a + s.b) - mid).squaredNorm() <= reach * reach) near_limbs.push_back(&s);
  }
  double e = 0.0;
  int o = 0;
  for (int i = 0; i < n; ++i) {
    const double t = n == 1 ? 1.0 : s0 + (1.0 - s0) * i / (n - 1);
    const Eigen::Vector3d p = a + t * (b - a);
    const std::uint8_t v = ev.value_at(p);
    const double w = t >= hand_from ? hand_empty : 1.0;
    if (v == 0)
      e += w;
    else if (v == 2)
      e += w * torso_empty;
    if (ob.inside(p, near_limbs)) ++o;
  }
  empty = e * per;
  blocked = o * per;
}

// The pool's voxels binned into cubes of two voxels: a score visits only the cubes that can
// hold a covered voxel (the limb is a few per cent of the pool's volume) and tests their
// voxels exactly as the full loop would, so the count is the same.
struct PoolIndex {
  Eigen::Vector3d lo = Eigen::Vector3d::Zero();
  double cell = 50.0, half_diagonal = 0.0;
  Eigen::Vector3i n = Eigen::Vector3i::Zero();
  std::vector<int> start;      // cell c holds points[start[c] .. start[c + 1])
  std::vector<double> points;  // x, y, z of the pool's voxels in cell order

  PoolIndex(const RowMatrixX3d& pool, double voxel_size) {
    const Eigen::Index m = pool.rows();
    cell = 2.0 * voxel_size;
    half_diagonal = 0.5 * std::sqrt(3.0) * cell;
    if (m == 0) {
      start.assign(1, 0);
      return;
    }
    lo = pool.colwise().minCoeff().transpose();
    const Eigen::Vector3d hi = pool.colwise().maxCoeff().transpose();
    for (int d = 0; d < 3; ++d) n(d) = static_cast<int>((hi(d) - lo(d)) / cell) + 1;
    const std::size_t nc = static_cast<std::size_t>(n.x()) * n.y() * n.z();
    std::vector<int> of(static_cast<std::size_t>(m));
    start.assign(nc + 1, 0);
    for (Eigen::Index i = 0; i < m; ++i) {
      int c[3];
      for (int d = 0; d < 3; ++d)
        c[d] = std::min(static_cast<int>((pool(i, d) - lo(d)) / cell), n(d) - 1);
      of[static_cast<std::size_t>(i)] = (c[0] * n.y() + c[1]) * n.z() + c[2];
      ++start[static_cast<std::size_t>(of[static_cast<std::size_t>(i)]) + 1];
    }
    for (std::size_t c = 0; c < nc; ++c) start[c + 1] += start[c];
    std::vector<int> fill(start.begin(), start.end() - 1);
    points.resize(3 * static_cast<std::size_t>(m));
    for (Eigen::Index i = 0; i < m; ++i) {
      const int k = fill[static_cast<std::size_t>(of[static_cast<std::size_t>(i)])]++;
      for (int d = 0; d < 3; ++d) points[3 * static_cast<std::size_t>(k) + d] = pool(i, d);
    }
  }

  std::size_t cells() const { return start.size() - 1; }
};

struct Scorer {
  const body::Model& model;
  const LimbSpec& limb;
  const Evidence& ev;
  const PoolIndex& pool;
  const Obstacles& ob;
  const SearchParams& p;
  body::Data data;
  double step, w_up, w_lo, reach_up, reach_lo;
  std::vector<int> visited;  // per cell of the pool index: the last score that visited it
  int stamp = 0;
  std::vector<const Segment*> near_limbs;  // axis_terms' workspace

  Scorer(const body::Model& m, const LimbSpec& l, const Evidence& e, const PoolIndex& po,
         const Obstacles& o, const SearchParams& pa)
      : model(m), limb(l), ev(e), pool(po), ob(o), p(pa), data(m), visited(po.cells(), -1) {
    near_limbs.reserve(o.limbs.size());
    const double vs = ev.voxel_size;
    step = 0.5 * vs;
    // voxel volume of one axis sample of each part (a slab of its cross-section)
    w_up = M_PI * limb.upper_radius * limb.upper_radius * step / (vs * vs * vs);
    w_lo = M_PI * limb.lower_radius * limb.lower_radius * step / (vs * vs * vs);
    reach_up = limb.upper_radius + 0.5 * vs;
    reach_lo = limb.lower_radius + 0.5 * vs;
  }

  // Penalty for moving the limb's angles away from x0.
  double moved(const Eigen::VectorXd& x, const Eigen::VectorXd& x0, bool with_lower) const {
    double d = 0.0;
    for (int a : limb.upper_axes) d += std::abs(x(7 + a) - x0(7 + a));
    if (with_lower)
      for (int a : limb.lower_axes) d += std::abs(x(7 + a) - x0(7 + a));
    return p.stay_weight * d;
  }

  // with_lower = false: the upper part alone (the first stage of the search).
  double score(const Eigen::VectorXd& x, bool with_lower) {
    body::forward_kinematics(model, data, x);
    const Eigen::Vector3d J = data.points.row(limb.joint).transpose();
    const Eigen::Vector3d M = data.points.row(limb.middle).transpose();
    const Eigen::Vector3d E = data.points.row(limb.end).transpose();
    double e_up, o_up, e_lo = 0.0, o_lo = 0.0;
    axis_terms(J, M, limb.upper_radius, step, ev, ob, near_limbs, 0.0, 2.0, 1.0, e_up, o_up);
    if (with_lower)
      axis_terms(M, E, 0.0, step, ev, ob, near_limbs, p.torso_empty, 1.0 - kHandFraction,
                 p.hand_empty, e_lo, o_lo);
    const Eigen::Vector3d ab_up = M - J, ab_lo = E - M;
    const double l2_up = ab_up.squaredNorm(), l2_lo = ab_lo.squaredNorm();
    const double r2_up = reach_up * reach_up, r2_lo = reach_lo * reach_lo;
    // Voxels within reach of either part's axis, each counted once: the cells near either
    // axis, each visited once, every voxel in them tested against both.
    ++stamp;
    long covered = 0;
    auto visit_near = [&](const Eigen::Vector3d& a, const Eigen::Vector3d& ab, double l2,
                          double reach) {
      if (pool.points.empty()) return;
      // A voxel within `reach` of the axis lies in a cell whose centre is within
      // reach + half a cell diagonal of it (the margin covers rounding).
      const double r = reach + pool.half_diagonal + 1e-6;
      int c0[3], c1[3];
      for (int d = 0; d < 3; ++d) {
        const double lo_d = std::min(a(d), a(d) + ab(d)) - r,
                     hi_d = std::max(a(d), a(d) + ab(d)) + r;
        c0[d] = std::max(static_cast<int>(std::floor((lo_d - pool.lo(d)) / pool.cell)), 0);
        c1[d] =
            std::min(static_cast<int>(std::floor((hi_d - pool.lo(d)) / pool.cell)), pool.n(d) - 1);
        if (c0[d] > c1[d]) return;
      }
      for (int i = c0[0]; i <= c1[0]; ++i)
        for (int j = c0[1]; j <= c1[1]; ++j)
          for (int k = c0[2]; k <= c1[2]; ++k) {
            const int c = (i * pool.n.y() + j) * pool.n.z() + k;
            const int b = pool.start[static_cast<std::size_t>(c)],
                      e = pool.start[static_cast<std::size_t>(c) + 1];
            if (b == e || visited[static_cast<std::size_t>(c)] == stamp) continue;
            const Eigen::Vector3d centre =
                pool.lo + pool.cell * Eigen::Vector3d(i + 0.5, j + 0.5, k + 0.5);
            if (segment_distance2(centre, a, ab, l2) > r * r) continue;
            visited[static_cast<std::size_t>(c)] = stamp;
            for (int v = b; v < e; ++v) {
              const Eigen::Vector3d q = Eigen::Map<const Eigen::Vector3d>(
                  pool.points.data() + 3 * static_cast<std::size_t>(v));
              if (segment_distance2(q, J, ab_up, l2_up) <= r2_up ||
                  (with_lower && segment_distance2(q, M, ab_lo, l2_lo) <= r2_lo))
                ++covered;
            }
          }
    };
    visit_near(J, ab_up, l2_up, reach_up);
    if (with_lower) visit_near(M, ab_lo, l2_lo, reach_lo);
    return static_cast<double>(covered) - p.empty_weight * (e_up * w_up + e_lo * w_lo) -
           p.torso_weight * (o_up * w_up + o_lo * w_lo);
  }
};

void check(const body::Model& model, const Eigen::VectorXd& x, const LimbSpec& limb,
           const Evidence& ev, const RowMatrixX3d& pool, const SearchParams& p) {
  body::check_state(model, x);
  for (int i : {limb.joint, limb.middle, limb.end})
    if (i < 0 || i >= model.n_points())
      throw std::invalid_argument("limb: point index " + std::to_string(i) + " out of range");
  for (const auto* axes : {&limb.upper_axes, &limb.lower_axes})
    for (int a : *axes)
      if (a < 0 || a >= model.n_axes())
        throw std::invalid_argument("limb: axis index " + std::to_string(a) + " out of range");
  if (limb.upper_axes.size() > 3 || limb.lower_axes.size() > 3)
    throw std::invalid_argument("limb: at most 3 axes per part");
  if (ev.near == nullptr || (ev.shape.array() <= 0).any())
    throw std::invalid_argument("evidence: empty occupancy grid");
  if (!(ev.voxel_size > 0.0)) throw std::invalid_argument("evidence: voxel_size must be > 0");
  if (!(p.torso_empty >= 0.0)) throw std::invalid_argument("params: torso_empty must be >= 0");
  if (!(p.hand_empty >= 0.0)) throw std::invalid_argument("params: hand_empty must be >= 0");
  if (!pool.allFinite()) throw std::invalid_argument("pool: voxel centres must be finite");
  if (p.grid < 2 || p.keep < 1) throw std::invalid_argument("params: grid >= 2 and keep >= 1");
}

// Every combination of `grid` values between the limits of the axes (row-major).
std::vector<Eigen::VectorXd> grid_values(const body::Model& model, const std::vector<int>& axes,
                                         int grid) {
  std::vector<Eigen::VectorXd> out;
  const int n = static_cast<int>(axes.size());
  int total = 1;
  for (int i = 0; i < n; ++i) total *= grid;
  out.reserve(static_cast<size_t>(total));
  for (int c = 0; c < total; ++c) {
    Eigen::VectorXd v(n);
    int r = c;
    for (int i = n - 1; i >= 0; --i) {
      const int a = axes[static_cast<size_t>(i)];
      const double lo = model.lower()(a), hi = model.upper()(a);
      v(i) = lo + (hi - lo) * (r % grid) / (grid - 1);
      r /= grid;
    }
    out.push_back(v);
  }
  return out;
}

}  // namespace

double limb_score(const body::Model& model, const Eigen::VectorXd& x, const LimbSpec& limb,
                  const Evidence& evidence, const RowMatrixX3d& pool, const Obstacles& obstacles,
                  const SearchParams& params) {
  check(model, x, limb, evidence, pool, params);
  const PoolIndex index(pool, evidence.voxel_size);
  Scorer sc(model, limb, evidence, index, obstacles, params);
  return sc.score(x, true);
}

SearchResult search_limb(const body::Model& model, const Eigen::VectorXd& x0, const LimbSpec& limb,
                         const Evidence& evidence, const RowMatrixX3d& pool,
                         const Obstacles& obstacles, const SearchParams& params) {
  check(model, x0, limb, evidence, pool, params);
  const PoolIndex index(pool, evidence.voxel_size);
  // Candidates are independent: one scorer (its FK workspace) per thread; the first also
  // serves the serial steps.
  const int n_threads = std::max(1, omp_get_max_threads());
  std::vector<Scorer> scorers;
  scorers.reserve(static_cast<size_t>(n_threads));
  for (int t = 0; t < n_threads; ++t)
    scorers.emplace_back(model, limb, evidence, index, obstacles, params);
  Scorer& sc = scorers[0];
  SearchResult best{x0, 0.0, 0.0};
  best.start = best.score = sc.score(x0, true);
  auto set_axes = [](Eigen::VectorXd& y, const std::vector<int>& axes, const Eigen::VectorXd& v) {
    for (size_t i = 0; i < axes.size(); ++i) y(7 + axes[i]) = v(static_cast<Eigen::Index>(i));
  };

  // 1. The upper part's direction, the lower part straight (its angles at 0, within limits).
  Eigen::VectorXd x = x0;
  for (int a : limb.lower_axes) x(7 + a) = std::clamp(0.0, model.lower()(a), model.upper()(a));
  const auto ups = grid_values(model, limb.upper_axes, params.grid);
  std::vector<double> s_up(ups.size());
#pragma omp parallel for schedule(static) num_threads(n_threads) if (ups.size() > 16)
  for (long c = 0; c < static_cast<long>(ups.size()); ++c) {
    Scorer& ts = scorers[static_cast<size_t>(omp_get_thread_num())];
    Eigen::VectorXd xc = x;
    set_axes(xc, limb.upper_axes, ups[static_cast<size_t>(c)]);
    s_up[static_cast<size_t>(c)] = ts.score(xc, false) - ts.moved(xc, x0, false);
  }
  std::vector<size_t> order(ups.size());
  std::iota(order.begin(), order.end(), size_t{0});
  const size_t keep = std::min(order.size(), static_cast<size_t>(params.keep));
  std::partial_sort(order.begin(), order.begin() + static_cast<long>(keep), order.end(),
                    [&](size_t a, size_t b) { return s_up[a] > s_up[b]; });

  // 2. The lower part's angles under the best directions (and the searched-from one).
  std::vector<Eigen::VectorXd> tops;
  tops.reserve(keep + 1);
  for (size_t i = 0; i < keep; ++i) tops.push_back(ups[order[i]]);
  if (params.keep_start) {
    Eigen::VectorXd v(static_cast<Eigen::Index>(limb.upper_axes.size()));
    for (size_t i = 0; i < limb.upper_axes.size(); ++i)
      v(static_cast<Eigen::Index>(i)) = x0(7 + limb.upper_axes[i]);
    tops.push_back(v);
  }
  const auto lows = grid_values(model, limb.lower_axes, params.grid);
  const long n2 = static_cast<long>(tops.size() * lows.size());
  auto candidate = [&](long c) {
    Eigen::VectorXd y = x0;
    set_axes(y, limb.upper_axes, tops[static_cast<size_t>(c) / lows.size()]);
    set_axes(y, limb.lower_axes, lows[static_cast<size_t>(c) % lows.size()]);
    return y;
  };
  std::vector<double> s2(static_cast<size_t>(n2)), o2(static_cast<size_t>(n2));
#pragma omp parallel for schedule(static) num_threads(n_threads) if (n2 > 16)
  for (long c = 0; c < n2; ++c) {
    Scorer& ts = scorers[static_cast<size_t>(omp_get_thread_num())];
    const Eigen::VectorXd y = candidate(c);
    s2[static_cast<size_t>(c)] = ts.score(y, true);
    o2[static_cast<size_t>(c)] = s2[static_cast<size_t>(c)] - ts.moved(y, x0, true);
  }
  // The best in candidate order (the same answer for any number of threads).
  double best_objective = best.score - sc.moved(best.state, x0, true);
  for (long c = 0; c < n2; ++c) {
    if (o2[static_cast<size_t>(c)] > best_objective) {
      best_objective = o2[static_cast<size_t>(c)];
      best.state = candidate(c);
      best.score = s2[static_cast<size_t>(c)];
    }
  }
  if (best.score <= best.start) return best;

  // 3. Local refinement of all the limb's angles (coordinate steps of 8, 4, 2 degrees): the
  // grid's 20-degree steps alone left the angles jumping between neighbouring grid values.
  std::vector<int> axes = limb.upper_axes;
  axes.insert(axes.end(), limb.lower_axes.begin(), limb.lower_axes.end());
  Eigen::VectorXd y = best.state;
  double objective = best.score - sc.moved(y, x0, true);
  for (double step_deg : {8.0, 4.0, 2.0}) {
    const double step = step_deg * M_PI / 180.0;
    for (int pass = 0; pass < 8; ++pass) {
      bool improved = false;
      for (int a : axes) {
        for (double d : {-step, step}) {
          const double old = y(7 + a);
          y(7 + a) = std::clamp(old + d, model.lower()(a), model.upper()(a));
          const double s = sc.score(y, true);
          const double o = s - sc.moved(y, x0, true);
          if (o > objective + 1e-9) {
            objective = o;
            best.score = s;
            improved = true;
          } else {
            y(7 + a) = old;
          }
        }
      }
      if (!improved) break;
    }
  }
  best.state = y;
  return best;
}

}  // namespace voxmocap::limbs

namespace voxmocap::limbs {

NearGrid near_grid(const Eigen::Ref<const RowMatrixX3l>& indices) {
  if (indices.rows() == 0) throw std::invalid_argument("voxels: no voxels to search against");
  NearGrid g;
  g.lo = indices.colwise().minCoeff().transpose().array() - 1;
  g.shape = indices.colwise().maxCoeff().transpose() - g.lo;
  g.shape.array() += 2;
  g.near.assign(static_cast<std::size_t>(g.shape.prod()), 0);
  const std::int64_t ny = g.shape.y(), nz = g.shape.z();
  // Every voxel marks its 27 cells (the border cell all round keeps them inside the grid):
  // the 3x3x3 dilation, thin parts carved in pieces read as present next to a voxel.
  for (Eigen::Index v = 0; v < indices.rows(); ++v) {
    const std::int64_t i = indices(v, 0) - g.lo.x(), j = indices(v, 1) - g.lo.y(),
                       k = indices(v, 2) - g.lo.z();
    for (std::int64_t di = -1; di <= 1; ++di)
      for (std::int64_t dj = -1; dj <= 1; ++dj) {
        std::uint8_t* row = g.near.data() + ((i + di) * ny + (j + dj)) * nz + k;
        row[-1] = row[0] = row[1] = 1;
      }
  }
  return g;
}

namespace {

// Distance from p to the segment a-b, computed as numpy did before this moved to C++ (the
// same operations in the same order, so the same voxels fall inside).
double point_segment_distance(const Eigen::Vector3d& p, const Eigen::Vector3d& a,
                              const Eigen::Vector3d& b) {
  const double ab0 = b.x() - a.x(), ab1 = b.y() - a.y(), ab2 = b.z() - a.z();
  const double l2 = std::max(ab0 * ab0 + ab1 * ab1 + ab2 * ab2, 1e-9);
  const double d = (p.x() - a.x()) * ab0 + (p.y() - a.y()) * ab1 + (p.z() - a.z()) * ab2;
  const double t = std::clamp(d / l2, 0.0, 1.0);
  const double e0 = p.x() - (a.x() + t * ab0), e1 = p.y() - (a.y() + t * ab1),
               e2 = p.z() - (a.z() + t * ab2);
  return std::sqrt(e0 * e0 + e1 * e1 + e2 * e2);
}

double distance(const Eigen::Vector3d& p, const Eigen::Vector3d& q) {
  const double d0 = p.x() - q.x(), d1 = p.y() - q.y(), d2 = p.z() - q.z();
  return std::sqrt(d0 * d0 + d1 * d1 + d2 * d2);
}

}  // namespace

RowMatrixX3d limb_pool(const Eigen::Ref<const RowMatrixX3d>& centers, const PoolRegion& region) {
  const Eigen::Matrix3d R = region.torso.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = region.torso.topRightCorner<3, 1>();
  std::vector<Eigen::Index> keep;
  keep.reserve(static_cast<std::size_t>(centers.rows()));
  for (Eigen::Index v = 0; v < centers.rows(); ++v) {
    const Eigen::Vector3d p = centers.row(v).transpose();
    if (!(distance(p, region.joint) <= region.reach)) continue;
    // the torso's frame: (p - t) R, as numpy's row vectors
    const double d0 = p.x() - t.x(), d1 = p.y() - t.y(), d2 = p.z() - t.z();
    const double lx = d0 * R(0, 0) + d1 * R(1, 0) + d2 * R(2, 0);
    const double ly = d0 * R(0, 1) + d1 * R(1, 1) + d2 * R(2, 1);
    const double lz = d0 * R(0, 2) + d1 * R(1, 2) + d2 * R(2, 2);
    const double ex = lx / region.torso_a, ey = ly / region.torso_b;
    if (ex * ex + ey * ey <= 1.0 && std::abs(lz) <= region.torso_half_length) continue;
    if (distance(p, region.head) <= region.head_reach) continue;
    bool taken = false;
    for (const Segment& s : region.limbs)
      if (point_segment_distance(p, s.a, s.b) <= s.radius) {
        taken = true;
        break;
      }
    if (!taken) keep.push_back(v);
  }
  RowMatrixX3d out(static_cast<Eigen::Index>(keep.size()), 3);
  for (std::size_t i = 0; i < keep.size(); ++i)
    out.row(static_cast<Eigen::Index>(i)) = centers.row(keep[i]);
  return out;
}

}  // namespace voxmocap::limbs
