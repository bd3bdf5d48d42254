#include "voxmocap/carve.hpp"

#include <omp.h>

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>

namespace voxmocap {

namespace {

constexpr int kTile = 8;
constexpr int kVoxelwise = 4;    // a range this small (voxels per side) is carved voxel by voxel
constexpr int kMaxCameras = 64;  // the hot loop keeps per-camera state in a 64-bit mask          //
                                 // silhouette tiles for pruning are 8×8 pixels
constexpr double kNear = 1e-9;   // mm; closer to the camera plane counts as behind
constexpr double kUnbounded = 1e5;  // mm; half-size of the start box without any bound

enum BlockState { kUnknown = 0, kEmpty = 1, kFull = 2 };

inline bool has_zero_byte(std::uint64_t x) {
  return ((x - 0x0101010101010101ull) & ~x & 0x8080808080808080ull) != 0;
}

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

// Sum of a summed-area table over tiles [x0, x1] × [y0, y1] (inclusive).
inline int sat_sum(const std::vector<int>& sat, int tiles_x, int x0, int y0, int x1, int y1) {
  const int w = tiles_x + 1;
  return sat[(y1 + 1) * w + x1 + 1] - sat[y0 * w + x1 + 1] - sat[(y1 + 1) * w + x0] +
         sat[y0 * w + x0];
}

void build_sat(const std::vector<std::uint8_t>& v, int tx, int ty, std::vector<int>& sat) {
  const int w = tx + 1;
  sat.assign(static_cast<std::size_t>(w) * (ty + 1), 0);
  for (int y = 0; y < ty; ++y)
    for (int x = 0; x < tx; ++x)
      sat[(y + 1) * w + x + 1] =
          v[y * tx + x] + sat[y * w + x + 1] + sat[(y + 1) * w + x] - sat[y * w + x];
}

}  // namespace

// Everything the per-sample test needs about one camera in this frame: xc = R·x + t written
// incrementally over the grid, xc(i, j, k) = base + i·ax + j·ay + k·az.
struct Carver::CameraFrame {
  double base[3], ax[3], ay[3], az[3];
  const double* off = nullptr;  // K×3 sample offsets in the camera frame
  const NormalizedLut* lut = nullptr;
  const std::uint8_t* bits = nullptr;  // Silhouette::bits
  int bits_stride = 0;                 // bytes per row of bits
  int w = 0, h = 0;
  const Silhouette* sil = nullptr;
};

RowMatrixX3d uniform_samples(int n0, int n1, int n2) {
  if (n0 < 1 || n1 < 1 || n2 < 1) throw std::invalid_argument("samples: each count must be >= 1");
  RowMatrixX3d s(static_cast<Eigen::Index>(n0) * n1 * n2, 3);
  Eigen::Index r = 0;
  for (int a = 0; a < n0; ++a)
    for (int b = 0; b < n1; ++b)
      for (int c = 0; c < n2; ++c, ++r)
        s.row(r) << (a + 0.5) / n0 - 0.5, (b + 0.5) / n1 - 0.5, (c + 0.5) / n2 - 0.5;
  return s;
}

Carver::Carver(std::vector<Camera> cameras, CarveOptions options)
    : cameras_(std::move(cameras)), opt_(std::move(options)) {
  if (cameras_.empty()) throw std::invalid_argument("cameras: need at least one camera");
  if (cameras_.size() > static_cast<std::size_t>(kMaxCameras))
    throw std::invalid_argument("cameras: at most " + std::to_string(kMaxCameras) + " cameras");
  if (!(opt_.voxel_size > 0) || !std::isfinite(opt_.voxel_size))
    throw std::invalid_argument("voxel_size must be a positive number of mm, got " +
                                std::to_string(opt_.voxel_size));
  if (opt_.samples.rows() == 0) opt_.samples = uniform_samples(2, 2, 2);
  if (opt_.samples.rows() > 4096)
    throw std::invalid_argument("samples: at most 4096 samples per voxel");
  if (!opt_.samples.allFinite() || opt_.samples.cwiseAbs().maxCoeff() > 0.5)
    throw std::invalid_argument(
        "samples: offsets must lie in [-0.5, 0.5] (units of the voxel size)");
  if (opt_.max_misses < 0 || opt_.max_misses >= std::max<int>(1, static_cast<int>(cameras_.size())))
    throw std::invalid_argument("max_misses must be between 0 and the number of cameras - 1, got " +
                                std::to_string(opt_.max_misses));
  if (opt_.min_views < 0 || opt_.min_views > static_cast<int>(cameras_.size()))
    throw std::invalid_argument("min_views must be between 0 and the number of cameras (" +
                                std::to_string(cameras_.size()) + "), got " +
                                std::to_string(opt_.min_views));
  if (opt_.has_volume) {
    if (!opt_.volume_min.allFinite() || !opt_.volume_max.allFinite() ||
        !(opt_.volume_min.array() < opt_.volume_max.array()).all()) {
      std::ostringstream s;
      s << "volume: expected finite ((xmin, ymin, zmin), (xmax, ymax, zmax)) with min < max, got (("
        << opt_.volume_min.transpose() << "), (" << opt_.volume_max.transpose() << "))";
      throw std::invalid_argument(s.str());
    }
  } else if (!opt_.bound_from_silhouettes) {
    throw std::invalid_argument("bound=False (carve the whole volume) needs a volume");
  }
  if (opt_.block < 0 || opt_.block > 64)
    throw std::invalid_argument("block must be between 0 and 64");
  // About 200 mm blocks, 2..8 voxels on a side: most of the bounding volume is empty, and
  // one test per 200 mm block (then per octant) prunes it with fewer tests than 100 mm ones.
  if (opt_.block == 0)
    opt_.block = std::clamp(static_cast<int>(std::lround(200.0 / opt_.voxel_size)), 2, 8);
  sil_.resize(cameras_.size());
  frame_.resize(cameras_.size());
}

Carver::~Carver() = default;

void Carver::analyse(const MaskView& m, Silhouette& s) const {
  const int w = m.width, h = m.height;
  s.tiles_x = (w + kTile - 1) / kTile;
  s.tiles_y = (h + kTile - 1) / kTile;
  const std::size_t nt = static_cast<std::size_t>(s.tiles_x) * s.tiles_y;
  s.any.assign(nt, 0);
  s.full.assign(nt, 1);
  s.bits.resize(static_cast<std::size_t>(h) * s.tiles_x);
  s.count = 0;
  s.sum_u = s.sum_v = 0;
  s.umin = w;
  s.umax = -1;
  s.vmin = h;
  s.vmax = -1;
  for (int v = 0; v < h; ++v) {
    const std::uint8_t* row = m.data + v * m.stride;
    std::uint8_t* any = s.any.data() + static_cast<std::size_t>(v / kTile) * s.tiles_x;
    std::uint8_t* full = s.full.data() + static_cast<std::size_t>(v / kTile) * s.tiles_x;
    std::uint8_t* bits = s.bits.data() + static_cast<std::size_t>(v) * s.tiles_x;
    long row_count = 0;
    for (int tx = 0; tx < s.tiles_x; ++tx) {
      const int u0 = tx * kTile, n = std::min(kTile, w - u0);
      std::uint64_t word = 0, pad = 0;
      std::memcpy(&word, row + u0, static_cast<std::size_t>(n));
      if (n < kTile) pad = ~0ull << (8 * n);  // little-endian: bytes beyond the image
      if (word == 0) {
        full[tx] = 0;
        bits[tx] = 0;
        continue;
      }
      any[tx] = 1;
      if (!has_zero_byte(word | pad)) {  // all n pixels foreground
        bits[tx] = static_cast<std::uint8_t>((1u << n) - 1);
        row_count += n;
        s.sum_u += n * u0 + 0.5 * n * (n - 1);
        s.umin = std::min(s.umin, u0);
        s.umax = std::max(s.umax, u0 + n - 1);
        continue;
      }
      full[tx] = 0;
      unsigned tile_bits = 0;
      for (int b = 0; b < n; ++b)
        if (row[u0 + b]) {
          tile_bits |= 1u << b;
          ++row_count;
          s.sum_u += u0 + b;
          s.umin = std::min(s.umin, u0 + b);
          s.umax = std::max(s.umax, u0 + b);
        }
      bits[tx] = static_cast<std::uint8_t>(tile_bits);
    }
    if (row_count) {
      s.count += row_count;
      s.sum_v += static_cast<double>(row_count) * v;
      s.vmin = std::min(s.vmin, v);
      s.vmax = v;
    }
  }
  s.empty = s.count == 0;
  build_sat(s.any, s.tiles_x, s.tiles_y, s.any_sat);
  build_sat(s.full, s.tiles_x, s.tiles_y, s.full_sat);
}

// Sec. 4: the bounding volume of the person from the silhouettes' bounding boxes and
// centroids. Each bounding box is a pyramid of four planes through its camera's centre; the
// centroid rays meet (least squares) near the person's centre, which caps the volume at
// person_radius. The axis-aligned box of the intersection comes from enumerating the
// vertices of the polytope (a few dozen planes, so brute force is cheap and robust).
bool Carver::bounding_volume(std::array<long, 3>& lo, std::array<long, 3>& hi, CarveStats& st) {
  const double vs = opt_.voxel_size;
  const Eigen::Vector3d anchor = opt_.has_volume ? opt_.volume_min : Eigen::Vector3d::Zero();
  std::array<long, 3> n_full{{0, 0, 0}};
  if (opt_.has_volume)
    for (int d = 0; d < 3; ++d)
      n_full[d] = std::max(
          1L, static_cast<long>(std::ceil((opt_.volume_max[d] - opt_.volume_min[d]) / vs - 1e-9)));
  if (!opt_.bound_from_silhouettes) {
    for (int d = 0; d < 3; ++d) {
      lo[d] = 0;
      hi[d] = n_full[d] - 1;
    }
    st.bound_min = opt_.volume_min;
    st.bound_max = opt_.volume_max;
    return true;
  }

  // Centroid rays of the cameras whose silhouette is whole (does not touch the border).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  int rays = 0;
  const std::size_t nc = cameras_.size();
  auto touches = [&](std::size_t c) {
    const Silhouette& s = sil_[c];
    return s.umin == 0 || s.vmin == 0 || s.umax == cameras_[c].width() - 1 ||
           s.vmax == cameras_[c].height() - 1;
  };
  for (std::size_t c = 0; c < nc; ++c) {
    const Silhouette& s = sil_[c];
    if (s.empty || touches(c)) continue;
    double xn, yn;
    if (!cameras_[c].pixel_to_normalized(s.sum_u / s.count, s.sum_v / s.count, xn, yn)) continue;
    const Eigen::Vector3d d =
        (cameras_[c].R().transpose() * Eigen::Vector3d(xn, yn, 1.0)).normalized();
    const Eigen::Matrix3d P = Eigen::Matrix3d::Identity() - d * d.transpose();
    A += P;
    b += P * cameras_[c].center();
    ++rays;
  }
  Eigen::Vector3d box_min = Eigen::Vector3d::Constant(-kUnbounded),
                  box_max = Eigen::Vector3d::Constant(kUnbounded);
  bool bounded = false;
  if (opt_.has_volume) {
    box_min = opt_.volume_min;
    box_max = opt_.volume_max;
    bounded = true;
  }
  if (rays >= 2) {
    Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(A);
    if (es.eigenvalues()[0] > 1e-6 * es.eigenvalues()[2]) {
      st.centroid = A.ldlt().solve(b);
      st.has_centroid = true;
      if (opt_.person_radius > 0) {
        box_min = box_min.cwiseMax((st.centroid.array() - opt_.person_radius).matrix());
        box_max = box_max.cwiseMin((st.centroid.array() + opt_.person_radius).matrix());
        bounded = true;
      }
    }
  }
  if (!(box_min.array() < box_max.array()).all()) return false;

  std::vector<Eigen::Vector4d>& planes = planes_;  // workspace
  planes.clear();
  for (int d = 0; d < 3; ++d) {
    Eigen::Vector4d p = Eigen::Vector4d::Zero();
    p[d] = 1;
    p[3] = box_max[d];
    planes.push_back(p);
    p[d] = -1;
    p[3] = -box_min[d];
    planes.push_back(p);
  }
  for (std::size_t c = 0; c < nc; ++c) {
    const Silhouette& s = sil_[c];
    const Camera& cam = cameras_[c];
    // Empty silhouettes give no box; with the Ignore policy a box cut by the image border
    // does not bound the person (parts outside the image are not carved by this camera).
    if (s.empty || (opt_.outside == OutsidePolicy::Ignore && touches(c))) continue;
    // Pixel i covers [i - 0.5, i + 0.5); one more pixel of margin for the table's error.
    const double ul = s.umin - 1.5, uh = s.umax + 1.5, vl = s.vmin - 1.5, vh = s.vmax + 1.5;
    double xmin = std::numeric_limits<double>::infinity(), xmax = -xmin, ymin = xmin, ymax = -xmin;
    bool ok = true;
    auto add = [&](double u, double v) {
      double x, y;
      if (!cam.pixel_to_normalized(u, v, x, y)) {
        ok = false;
        return;
      }
      xmin = std::min(xmin, x);
      xmax = std::max(xmax, x);
      ymin = std::min(ymin, y);
      ymax = std::max(ymax, y);
    };
    // The box's edges are curves in normalized coordinates: sample them every <= 8 px.
    const int nu = std::max(1, static_cast<int>(std::ceil((uh - ul) / 8.0)));
    const int nv = std::max(1, static_cast<int>(std::ceil((vh - vl) / 8.0)));
    for (int i = 0; i <= nu; ++i) {
      const double u = ul + (uh - ul) * i / nu;
      add(u, vl);
      add(u, vh);
    }
    for (int i = 1; i < nv; ++i) {
      const double v = vl + (vh - vl) * i / nv;
      add(ul, v);
      add(uh, v);
    }
    if (!ok) continue;
    // x_c / z_c <= xmax  ⇔  (R₀ - xmax R₂)·x <= -(t₀ - xmax t₂), and likewise for the others.
    const Eigen::Matrix3d& R = cam.R();
    const Eigen::Vector3d& t = cam.t();
    auto add_plane = [&](int row, double bound, double sign) {
      const Eigen::Vector3d n = sign * (R.row(row).transpose() - bound * R.row(2).transpose());
      const double d = -sign * (t[row] - bound * t[2]);
      const double len = n.norm();
      planes.emplace_back(n.x() / len, n.y() / len, n.z() / len, d / len);
    };
    add_plane(0, xmax, 1.0);
    add_plane(0, xmin, -1.0);
    add_plane(1, ymax, 1.0);
    add_plane(1, ymin, -1.0);
  }

  // Vertices of {x : n·x <= d}: every feasible intersection of three planes.
  Eigen::Vector3d bmin = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d bmax = -bmin;
  const long np = static_cast<long>(planes.size());
  const Eigen::Vector4d* pl = planes.data();
  // A few thousand triples, each checked against every plane: ~0.3 ms serial, so the rows
  // are shared between threads (min/max merge in any order: the result is the same).
#pragma omp parallel if (np > 12)
  {
    Eigen::Vector3d tmin = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d tmax = -tmin;
    long cut = 0;
#pragma omp for schedule(dynamic, 1) nowait
    for (long i = 0; i < np; ++i)
      for (long j = i + 1; j < np; ++j) {
        const Eigen::Vector3d ni = pl[i].head<3>(), nj = pl[j].head<3>();
        const Eigen::Vector3d nij = ni.cross(nj);
        if (nij.squaredNorm() < 1e-18) continue;
        for (long k = j + 1; k < np; ++k) {
          const Eigen::Vector3d nk = pl[k].head<3>();
          const double det = nk.dot(nij);
          if (std::abs(det) < 1e-12) continue;
          const Eigen::Vector3d x =
              (pl[i][3] * nj.cross(nk) + pl[j][3] * nk.cross(ni) + pl[k][3] * nij) / det;
          // The plane that cut the last candidate usually cuts this one too: test it first.
          auto outside = [&](long q) {
            return pl[q].head<3>().dot(x) > pl[q][3] + 1e-7 * (1.0 + std::abs(pl[q][3]));
          };
          if (outside(cut)) continue;
          bool feasible = true;
          for (long q = 0; q < np; ++q)
            if (q != cut && outside(q)) {
              cut = q;
              feasible = false;
              break;
            }
          if (!feasible) continue;
          tmin = tmin.cwiseMin(x);
          tmax = tmax.cwiseMax(x);
        }
      }
#pragma omp critical(voxmocap_carve_bound)
    {
      bmin = bmin.cwiseMin(tmin);
      bmax = bmax.cwiseMax(tmax);
    }
  }
  if (!(bmin.array() <= bmax.array()).all()) return false;  // no feasible vertex: empty
  if (!bounded &&
      ((bmax.array() > 0.99 * kUnbounded).any() || (bmin.array() < -0.99 * kUnbounded).any()))
    throw std::invalid_argument(
        "the silhouettes do not bound the person (a single camera, or views that do not "
        "intersect): "
        "pass a volume of interest");
  st.bound_min = bmin;
  st.bound_max = bmax;
  for (int d = 0; d < 3; ++d) {
    lo[d] = static_cast<long>(std::floor((bmin[d] - anchor[d]) / vs));
    hi[d] = static_cast<long>(std::floor((bmax[d] - anchor[d]) / vs));
    if (opt_.has_volume) {
      lo[d] = std::max(lo[d], 0L);
      hi[d] = std::min(hi[d], n_full[d] - 1);
    }
    if (lo[d] > hi[d]) return false;
  }
  return true;
}

CarveResult Carver::carve(const std::vector<MaskView>& masks) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::size_t nc = cameras_.size();
  if (masks.size() != nc)
    throw std::invalid_argument("masks: got " + std::to_string(masks.size()) + " masks for " +
                                std::to_string(nc) + " cameras");
  for (std::size_t c = 0; c < nc; ++c) {
    const MaskView& m = masks[c];
    const Camera& cam = cameras_[c];
    if (m.width != cam.width() || m.height != cam.height()) {
      std::ostringstream s;
      s << "masks[" << c << "] (camera '" << cam.name() << "'): shape (" << m.height << ", "
        << m.width << ") does not match the camera's size " << cam.width() << "x" << cam.height()
        << " (expected (" << cam.height() << ", " << cam.width() << "))";
      throw std::invalid_argument(s.str());
    }
    if (!m.data || m.stride < m.width)
      throw std::invalid_argument("masks[" + std::to_string(c) + "]: bad memory layout");
  }

  CarveResult res;
  CarveStats& st = res.stats;
  // One pass over each mask (~0.05-0.1 ms per VGA mask, a third of the serial bound time
  // for six cameras): one camera per thread.
#pragma omp parallel for schedule(dynamic, 1) if (nc > 1)
  for (long c = 0; c < static_cast<long>(nc); ++c) analyse(masks[c], sil_[c]);
  bool all_empty = true;
  for (const Silhouette& s : sil_) all_empty = all_empty && s.empty;
  std::array<long, 3> lo{}, hi{};
  if (all_empty || !bounding_volume(lo, hi, st)) {
    st.ms_bound = ms_since(t0);
    return res;  // empty silhouettes (or disjoint views): an empty set
  }
  const double vs = opt_.voxel_size;
  const int nx = static_cast<int>(hi[0] - lo[0] + 1), ny = static_cast<int>(hi[1] - lo[1] + 1),
            nz = static_cast<int>(hi[2] - lo[2] + 1);
  const double n_vox = static_cast<double>(nx) * ny * nz;
  if (n_vox > opt_.max_voxels) {
    std::ostringstream s;
    s << "the carving grid would have " << nx << "x" << ny << "x" << nz
      << " voxels (more than max_voxels = " << opt_.max_voxels
      << "): use a larger voxel_size or a smaller volume";
    throw std::invalid_argument(s.str());
  }
  const Eigen::Vector3d anchor = opt_.has_volume ? opt_.volume_min : Eigen::Vector3d::Zero();
  res.origin = anchor + vs * (Eigen::Vector3d(lo[0], lo[1], lo[2]).array() + 0.5).matrix();
  res.shape = {{nx, ny, nz}};
  st.candidates = static_cast<long>(n_vox);

  // Per-camera constants of this frame.
  const int K = static_cast<int>(opt_.samples.rows());
  offsets_.resize(nc * K * 3);
  for (std::size_t c = 0; c < nc; ++c) {
    const Camera& cam = cameras_[c];
    CameraFrame& f = frame_[c];
    const Eigen::Vector3d base = cam.R() * res.origin + cam.t();
    for (int d = 0; d < 3; ++d) {
      f.base[d] = base[d];
      f.ax[d] = cam.R()(d, 0) * vs;
      f.ay[d] = cam.R()(d, 1) * vs;
      f.az[d] = cam.R()(d, 2) * vs;
    }
    for (int s = 0; s < K; ++s) {
      const Eigen::Vector3d o = cam.R() * (opt_.samples.row(s).transpose() * vs);
      for (int d = 0; d < 3; ++d) offsets_[(c * K + s) * 3 + d] = o[d];
    }
    f.off = offsets_.data() + c * K * 3;
    f.lut = &cam.lut();
    f.bits = sil_[c].bits.data();
    f.bits_stride = sil_[c].tiles_x;
    f.w = cam.width();
    f.h = cam.height();
    f.sil = &sil_[c];
  }
  st.ms_bound = ms_since(t0);

  const auto t1 = std::chrono::steady_clock::now();
  grid_.resize(static_cast<std::size_t>(n_vox));
  const int B = opt_.block;
  const int bx = (nx + B - 1) / B, by = (ny + B - 1) / B, bz = (nz + B - 1) / B;
  const long n_blocks = static_cast<long>(bx) * by * bz;
  const int need = K / 2 + 1;  // strict majority of the samples (Sec. 4)
  const bool carve_outside = opt_.outside == OutsidePolicy::Carve;
  const int min_views = opt_.min_views;
  const int max_misses = opt_.max_misses;
  const int n_cams = static_cast<int>(nc);
  const CameraFrame* frames = frame_.data();
  std::uint8_t* grid = grid_.data();
  long blocks_empty = 0, blocks_full = 0;

  // Conservative state of a block in one camera: its eight corners bound its projection in
  // normalized coordinates (perspective keeps convex hulls), the table's nodes around that
  // rectangle bound the interpolated pixels, and the tile tables answer "any / all
  // foreground" over the pixel rectangle.
  auto block_state = [&](const CameraFrame& f, const double (&ic)[2], const double (&jc)[2],
                         const double (&kc)[2]) -> int {
    double xmin = 1e300, xmax = -1e300, ymin = 1e300, ymax = -1e300;
    for (double i : ic)
      for (double j : jc)
        for (double k : kc) {
          const double x = f.base[0] + i * f.ax[0] + j * f.ay[0] + k * f.az[0];
          const double y = f.base[1] + i * f.ax[1] + j * f.ay[1] + k * f.az[1];
          const double z = f.base[2] + i * f.ax[2] + j * f.ay[2] + k * f.az[2];
          if (!(z > kNear)) return kUnknown;
          const double iz = 1.0 / z;
          xmin = std::min(xmin, x * iz);
          xmax = std::max(xmax, x * iz);
          ymin = std::min(ymin, y * iz);
          ymax = std::max(ymax, y * iz);
        }
    const NormalizedLut& L = *f.lut;
    const int outside_state = carve_outside ? kEmpty : kUnknown;
    const double fx0 = (xmin - L.x0) * L.inv_h, fx1 = (xmax - L.x0) * L.inv_h;
    const double fy0 = (ymin - L.y0) * L.inv_h, fy1 = (ymax - L.y0) * L.inv_h;
    if (!(fx1 >= 0 && fy1 >= 0 && fx0 < L.nx - 1 && fy0 < L.ny - 1))
      return outside_state;  // never seen
    // Pixels of the rectangle: within the box of its four corners' pixels, widened by the
    // map's curvature over the rectangle (Taylor remainder, with a factor 2 of safety), the
    // table's interpolation error twice, and half a pixel for the samples' linearization.
    double umin = 1e300, umax = -1e300, vmin = 1e300, vmax = -1e300;
    const double xs[2] = {xmin, xmax}, ys[2] = {ymin, ymax};
    for (double y : ys)
      for (double x : xs) {
        double u, v;
        if (!L.lookup(x, y, u, v)) return kUnknown;  // reaches beyond the table
        umin = std::min(umin, u);
        umax = std::max(umax, u);
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
      }
    const double wx = xmax - xmin, wy = ymax - ymin;
    const double margin =
        0.25 * (L.curv_xx * wx * wx + L.curv_yy * wy * wy + 2.0 * L.curv_xy * wx * wy) +
        2.0 * L.max_error_px + 0.5;
    umin -= margin;
    umax += margin;
    vmin -= margin;
    vmax += margin;
    bool partial = false;
    long iu0 = static_cast<long>(std::floor(umin + 0.5)),
         iu1 = static_cast<long>(std::floor(umax + 0.5));
    long iv0 = static_cast<long>(std::floor(vmin + 0.5)),
         iv1 = static_cast<long>(std::floor(vmax + 0.5));
    if (iu0 < 0 || iv0 < 0 || iu1 >= f.w || iv1 >= f.h) {
      if (!carve_outside) return kUnknown;
      partial = true;
      iu0 = std::max(iu0, 0L);
      iv0 = std::max(iv0, 0L);
      iu1 = std::min(iu1, static_cast<long>(f.w) - 1);
      iv1 = std::min(iv1, static_cast<long>(f.h) - 1);
      if (iu0 > iu1 || iv0 > iv1) return kEmpty;
    }
    const Silhouette& s = *f.sil;
    const int tx0 = static_cast<int>(iu0 / kTile), tx1 = static_cast<int>(iu1 / kTile);
    const int ty0 = static_cast<int>(iv0 / kTile), ty1 = static_cast<int>(iv1 / kTile);
    if (sat_sum(s.any_sat, s.tiles_x, tx0, ty0, tx1, ty1) == 0) return kEmpty;
    if (!partial &&
        sat_sum(s.full_sat, s.tiles_x, tx0, ty0, tx1, ty1) == (tx1 - tx0 + 1) * (ty1 - ty0 + 1))
      return kFull;
    return kUnknown;
  };

  // State of a range of voxels over all cameras: empty as soon as more than max_misses
  // cameras show no foreground under it; full when every sample is on foreground in all but
  // at most max_misses cameras. `empty` and `full` (bit c: camera c) hold what the enclosing
  // range already established (it holds for every sample inside it too): those cameras are
  // not tested again, and the ones found here are added for the sub-ranges and voxels.
  auto range_state = [&](int i0, int i1, int j0, int j1, int k0, int k1, std::uint64_t& empty,
                         std::uint64_t& full) {
    const double ic[2] = {i0 - 0.5, i1 - 0.5}, jc[2] = {j0 - 0.5, j1 - 0.5},
                 kc[2] = {k0 - 0.5, k1 - 0.5};
    int n_empty = __builtin_popcountll(empty), n_full = __builtin_popcountll(full);
    for (int c = 0; c < n_cams; ++c) {
      const std::uint64_t bit = 1ull << c;
      if ((empty | full) & bit) continue;
      const int s = block_state(frames[c], ic, jc, kc);
      if (s == kEmpty) {
        empty |= bit;
        if (++n_empty > max_misses) return static_cast<int>(kEmpty);
      } else if (s == kFull) {
        full |= bit;
        ++n_full;
      }
    }
    return n_cams - n_full <= max_misses && n_full >= min_views ? static_cast<int>(kFull)
                                                                : static_cast<int>(kUnknown);
  };

  // One voxel, Sec. 4: a strict majority of its samples must land on foreground in every
  // camera that sees them. Per camera the voxel centre goes world → camera → normalized →
  // pixel through the table once, with the derivative of that map; the samples (a few mm
  // apart) then use its first-order expansion, whose error (second order in the sample
  // offset, ~1e-3 px at 25 mm and 2 m) is far below the table's own. Near the camera or the
  // table's edge each sample is mapped on its own.
  struct Linear {
    double u, v, m[6];  // pixel of the centre and d(u, v)/d(x_cam)
    int mode;           // 0 not computed, 1 linear, 2 per sample
  };
  const double voxel_radius = 0.87 * vs;  // half the voxel diagonal
  // `order` lists the cameras to test (those not settled by the enclosing range), the ones
  // that rejected recent samples first: neighbouring samples tend to fall off the same
  // silhouettes, and the answer does not depend on the order. `views0` and `misses0` count
  // the cameras the range settled (every sample on foreground, resp. on background).
  auto carve_voxel = [&](int i, int j, int k, int* order, int n_order, int views0, int misses0,
                         Linear* lin) -> std::uint8_t {
    for (int q = 0; q < n_order; ++q) lin[order[q]].mode = 0;
    int inside = 0, rejected = 0;
    for (int s = 0; s < K; ++s) {
      bool reject = false;
      int views = views0, misses = misses0;
      for (int q = 0; q < n_order; ++q) {
        const int c = order[q];
        const CameraFrame& f = frames[c];
        Linear& L = lin[c];
        const double* o = f.off + 3 * s;
        double xc[3];
        if (L.mode != 1) {
          for (int d = 0; d < 3; ++d) xc[d] = f.base[d] + i * f.ax[d] + j * f.ay[d] + k * f.az[d];
        }
        if (L.mode == 0) {
          L.mode = 2;
          if (xc[2] > 4.0 * voxel_radius) {
            const double iz = 1.0 / xc[2], xn = xc[0] * iz, yn = xc[1] * iz;
            double g[4];
            if (f.lut->lookup_grad(xn, yn, L.u, L.v, g)) {
              L.m[0] = iz * g[0];
              L.m[1] = iz * g[1];
              L.m[2] = -iz * (g[0] * xn + g[1] * yn);
              L.m[3] = iz * g[2];
              L.m[4] = iz * g[3];
              L.m[5] = -iz * (g[2] * xn + g[3] * yn);
              L.mode = 1;
            }
          }
        }
        double u, v;
        bool mapped;
        if (L.mode == 1) {
          u = L.u + L.m[0] * o[0] + L.m[1] * o[1] + L.m[2] * o[2];
          v = L.v + L.m[3] * o[0] + L.m[4] * o[1] + L.m[5] * o[2];
          mapped = true;
        } else {
          const double z = xc[2] + o[2];
          mapped = z > kNear && f.lut->lookup((xc[0] + o[0]) / z, (xc[1] + o[1]) / z, u, v);
        }
        int r = -1;  // -1 not seen, 0 background, 1 foreground
        if (mapped && u >= -0.5 && v >= -0.5) {
          // Pixel i covers [i - 0.5, i + 0.5): truncation is floor here (u + 0.5 >= 0).
          const int iu = static_cast<int>(u + 0.5), iv = static_cast<int>(v + 0.5);
          if (iu < f.w && iv < f.h) r = (f.bits[iv * f.bits_stride + (iu >> 3)] >> (iu & 7)) & 1;
        }
        if (r == 1) {
          ++views;
        } else if (r == 0 || carve_outside) {
          for (int p = q; p > 0; --p) order[p] = order[p - 1];  // to the front
          order[0] = c;
          if (++misses > max_misses) {
            reject = true;
            break;
          }
        }
      }
      if (!reject && views >= min_views)
        ++inside;
      else
        ++rejected;
      if (inside >= need) return 1;
      if (rejected > K - need) return 0;
    }
    return inside >= need;
  };

  auto fill = [&](int i0, int i1, int j0, int j1, int k0, int k1, std::uint8_t value) {
    for (int i = i0; i < i1; ++i)
      for (int j = j0; j < j1; ++j)
        std::memset(grid + (static_cast<std::size_t>(i) * ny + j) * nz + k0, value,
                    static_cast<std::size_t>(k1 - k0));
  };

#pragma omp parallel reduction(+ : blocks_empty, blocks_full)
  {
    // Cameras by how recently they rejected a sample (move to front; see carve_voxel).
    int recent[kMaxCameras];
    for (int c = 0; c < n_cams; ++c) recent[c] = c;
    Linear lin[kMaxCameras];
    struct Range {
      int i0, i1, j0, j1, k0, k1;
      std::uint64_t empty, full;  // cameras settled by the enclosing ranges (range_state)
    };
    Range stack[64];  // coarse-to-fine: a block, then its octants while undecided
    // Blocks cost very different amounts (pruned vs. carved), hence dynamic scheduling.
#pragma omp for schedule(dynamic, 4)
    for (long b = 0; b < n_blocks; ++b) {
      const int bi = static_cast<int>(b / (static_cast<long>(by) * bz));
      const int bj = static_cast<int>((b / bz) % by);
      const int bk = static_cast<int>(b % bz);
      int top = 0;
      stack[top++] = {bi * B, std::min(bi * B + B, nx), bj * B, std::min(bj * B + B, ny),
                      bk * B, std::min(bk * B + B, nz), 0,      0};
      while (top > 0) {
        Range r = stack[--top];
        const int ni = r.i1 - r.i0, nj = r.j1 - r.j0, nk = r.k1 - r.k0;
        const bool leaf = ni * nj * nk == 1;
        const int state = leaf ? static_cast<int>(kUnknown)
                               : range_state(r.i0, r.i1, r.j0, r.j1, r.k0, r.k1, r.empty, r.full);
        if (state != kUnknown) {
          fill(r.i0, r.i1, r.j0, r.j1, r.k0, r.k1, state == kFull ? 1 : 0);
          (state == kFull ? blocks_full : blocks_empty) += 1;
          continue;
        }
        if (std::max({ni, nj, nk}) <= kVoxelwise) {  // small enough: voxel by voxel
          int order[kMaxCameras], n_order = 0;
          for (int q = 0; q < n_cams; ++q)
            if (!((r.empty | r.full) >> recent[q] & 1)) order[n_order++] = recent[q];
          const int views0 = __builtin_popcountll(r.full), misses0 = __builtin_popcountll(r.empty);
          for (int i = r.i0; i < r.i1; ++i)
            for (int j = r.j0; j < r.j1; ++j)
              for (int k = r.k0; k < r.k1; ++k)
                grid[(static_cast<std::size_t>(i) * ny + j) * nz + k] =
                    carve_voxel(i, j, k, order, n_order, views0, misses0, lin);
          // Keep the order learnt here for the next range (settled cameras after it).
          int n = 0;
          for (int q = 0; q < n_order; ++q) recent[n++] = order[q];
          for (int c = 0; c < n_cams; ++c)
            if ((r.empty | r.full) >> c & 1) recent[n++] = c;
          continue;
        }
        const int mi = r.i0 + (ni + 1) / 2, mj = r.j0 + (nj + 1) / 2, mk = r.k0 + (nk + 1) / 2;
        const int is[3] = {r.i0, mi, r.i1}, js[3] = {r.j0, mj, r.j1}, ks[3] = {r.k0, mk, r.k1};
        for (int a = 0; a < 2; ++a)
          for (int bb = 0; bb < 2; ++bb)
            for (int cc = 0; cc < 2; ++cc)
              if (is[a] < is[a + 1] && js[bb] < js[bb + 1] && ks[cc] < ks[cc + 1])
                stack[top++] = {is[a],  is[a + 1],  js[bb],  js[bb + 1],
                                ks[cc], ks[cc + 1], r.empty, r.full};
      }
    }
  }
  st.blocks = n_blocks;
  st.blocks_empty = blocks_empty;
  st.blocks_full = blocks_full;
  st.ms_carve = ms_since(t1);

  // Occupied voxels in C order of the grid, with the surface flag (an empty 6-neighbour;
  // outside the grid counts as empty).
  const auto t2 = std::chrono::steady_clock::now();
  const std::size_t n = grid_.size();
  std::size_t m = 0;
  for (std::size_t idx = 0; idx < n; ++idx) m += grid[idx];
  res.indices.resize(static_cast<Eigen::Index>(m), 3);
  res.surface.resize(m);
  const std::ptrdiff_t sy = nz, sx = static_cast<std::ptrdiff_t>(ny) * nz;
  std::size_t r = 0;
  for (int i = 0; i < nx && r < m; ++i)
    for (int j = 0; j < ny; ++j) {
      const std::uint8_t* line = grid + i * sx + j * sy;
      for (int k = 0; k < nz; ++k) {
        if (!line[k]) continue;
        res.indices(static_cast<Eigen::Index>(r), 0) = i;
        res.indices(static_cast<Eigen::Index>(r), 1) = j;
        res.indices(static_cast<Eigen::Index>(r), 2) = k;
        const bool interior = i > 0 && i < nx - 1 && j > 0 && j < ny - 1 && k > 0 && k < nz - 1 &&
                              line[k - 1] && line[k + 1] && line[k - sy] && line[k + sy] &&
                              line[k - sx] && line[k + sx];
        res.surface[r++] = !interior;
      }
    }
  st.ms_extract = ms_since(t2);
  return res;
}

}  // namespace voxmocap
