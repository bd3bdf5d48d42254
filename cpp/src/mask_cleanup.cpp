// Mask clean-up after the Horprasert foreground (see mask_cleanup.hpp), Mikić et al. Sec. 4.
#include "voxmocap/mask_cleanup.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <string>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

namespace voxmocap {

std::vector<std::pair<int, int>> ellipse_rows(int radius) {
  if (radius < 0)
    throw std::invalid_argument("radius: expected >= 0, got " + std::to_string(radius));
  // cv::getStructuringElement(MORPH_ELLIPSE, (2r+1, 2r+1)): row i spans c -+ dx with
  // dx = round(c * sqrt((r^2 - dy^2) / r^2)), dy = i - r (cvRound: round half to even).
  const int n = 2 * radius + 1, r = radius, c = radius;
  const double inv_r2 = r ? 1.0 / (static_cast<double>(r) * r) : 0.0;
  std::vector<std::pair<int, int>> rows(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    const int dy = i - r;
    const int dx = static_cast<int>(std::lrint(c * std::sqrt((r * r - dy * dy) * inv_r2)));
    rows[static_cast<std::size_t>(i)] = {std::max(c - dx, 0), std::min(c + dx + 1, n)};
  }
  return rows;
}

namespace {

// Offsets (dy, dx) of the elliptic element of `radius` (rebuilt into `out`, no allocation
// once its capacity suffices).
void element_offsets(int radius, std::vector<std::pair<int, int>>& out) {
  out.clear();
  const auto rows = ellipse_rows(radius);
  for (int i = 0; i < static_cast<int>(rows.size()); ++i)
    for (int j = rows[static_cast<std::size_t>(i)].first;
         j < rows[static_cast<std::size_t>(i)].second; ++j)
      out.emplace_back(i - radius, j - radius);
}

#if defined(__SSE2__)
// Output pixels [x, cols - radius) of one row, 16 at a time (the last step overlaps the one
// before); x is left at the first pixel not done. N > 0: exactly N taps, copied to locals so
// that they stay in registers (a uint8_t store may alias anything in memory).
template <bool kErode, int N>
void interior(const std::vector<std::pair<const std::uint8_t*, int>>& taps, std::uint8_t* out,
              int& x, int cols, int radius) {
  constexpr int kMax = N > 0 ? N : 1;
  const std::uint8_t* row[kMax];
  int dx[kMax];
  if constexpr (N > 0)
    for (int k = 0; k < N; ++k) {
      row[k] = taps[static_cast<std::size_t>(k)].first;
      dx[k] = taps[static_cast<std::size_t>(k)].second;
    }
  auto step = [&](int x0) {
    auto load = [&](std::size_t k) {
      const std::uint8_t* p = N > 0 ? row[k] + (x0 + dx[k]) : taps[k].first + (x0 + taps[k].second);
      return _mm_loadu_si128(reinterpret_cast<const __m128i*>(p));
    };
    const std::size_t n = N > 0 ? static_cast<std::size_t>(N) : taps.size();
    __m128i acc = load(0);
    for (std::size_t k = 1; k < n; ++k)
      acc = kErode ? _mm_and_si128(acc, load(k)) : _mm_or_si128(acc, load(k));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x0), acc);
  };
  for (; x + 16 + radius <= cols; x += 16) step(x);
  if (x < cols - radius && cols - radius - 16 >= radius) {
    step(cols - radius - 16);
    x = cols - radius;
  }
}
#endif

// Erosion (AND) or dilation (OR) of a 0/255 image with the element `offsets` of `radius`,
// OpenCV's default border (pixels outside the image never change the result). One pass per
// output row over the source rows the element reaches (`taps`): 16 pixels at a time away
// from the left and right edges.
template <bool kErode>
void morph(const std::uint8_t* src, std::uint8_t* dst, int rows, int cols, std::ptrdiff_t stride,
           const std::vector<std::pair<int, int>>& offsets, int radius,
           std::vector<std::pair<const std::uint8_t*, int>>& taps) {
  const std::uint8_t neutral = kErode ? 255 : 0;
  for (int y = 0; y < rows; ++y) {
    taps.clear();  // (source row, dx) of the offsets inside the image rows
    for (const auto& [dy, dx] : offsets)
      if (y + dy >= 0 && y + dy < rows) taps.emplace_back(src + (y + dy) * stride, dx);
    std::uint8_t* out = dst + y * stride;
    auto at = [&](int x) {  // with the left and right border
      std::uint8_t acc = neutral;
      for (const auto& [row, dx] : taps) {
        if (x + dx < 0 || x + dx >= cols) continue;
        acc = kErode ? (acc & row[x + dx]) : (acc | row[x + dx]);
      }
      return acc;
    };
    int x = 0;
    for (; x < std::min(radius, cols); ++x) out[x] = at(x);
#if defined(__SSE2__)
    switch (taps.size()) {  // the common elements with the taps in registers
      case 3:
        interior<kErode, 3>(taps, out, x, cols, radius);
        break;
      case 4:
        interior<kErode, 4>(taps, out, x, cols, radius);
        break;
      case 5:
        interior<kErode, 5>(taps, out, x, cols, radius);
        break;
      default:
        interior<kErode, 0>(taps, out, x, cols, radius);
    }
#endif
    for (; x < cols; ++x) out[x] = at(x);
  }
}

// Runs of nonzero pixels of row `p[0, cols)`, appended to `runs`: 64 pixels at a time as
// a bit mask (16 per SSE2 compare), runs found with count-trailing-zeros.
void row_runs(const std::uint8_t* p, int row, int cols, std::vector<CleanupWorkspace::Run>& runs) {
  int open = -1;  // first column of the run that continues from the previous word
  for (int x0 = 0; x0 < cols; x0 += 64) {
    const int w = std::min(64, cols - x0);
    std::uint64_t bits = 0;  // bit k: pixel x0 + k is nonzero
    int k = 0;
#if defined(__SSE2__)
    const __m128i zero = _mm_setzero_si128();
    for (; k + 16 <= w; k += 16) {
      const __m128i v = _mm_loadu_si128(reinterpret_cast<const __m128i*>(p + x0 + k));
      const auto nonzero = static_cast<std::uint64_t>(
          static_cast<std::uint16_t>(~_mm_movemask_epi8(_mm_cmpeq_epi8(v, zero))));
      bits |= nonzero << k;
    }
#endif
    for (; k < w; ++k) bits |= static_cast<std::uint64_t>(p[x0 + k] != 0) << k;
    int pos = 0;
    while (pos < w) {
      if (open < 0) {
        const std::uint64_t ones = bits >> pos;
        if (!ones) break;
        pos += __builtin_ctzll(ones);
        open = x0 + pos;
      }
      // Past the row's last pixel (w < 64) the bits are 0, which ends the run there.
      const std::uint64_t zeros = ~bits >> pos;
      if (!zeros) break;  // the run goes on into the next word
      pos += __builtin_ctzll(zeros);
      runs.push_back({row, open, x0 + pos});
      open = -1;
    }
  }
  if (open >= 0) runs.push_back({row, open, cols});
}

int find(std::vector<int>& parent, int k) {
  while (parent[static_cast<std::size_t>(k)] != k) {
    parent[static_cast<std::size_t>(k)] =
        parent[static_cast<std::size_t>(parent[static_cast<std::size_t>(k)])];
    k = parent[static_cast<std::size_t>(k)];
  }
  return k;
}

// Union-find over runs: runs of consecutive rows that touch join one component (8-connected:
// diagonal contact counts; 4-connected: the columns must overlap). The root of a component is
// its first run in raster order.
void label_runs(const std::vector<CleanupWorkspace::Run>& runs, const std::vector<int>& row_start,
                int n_rows, bool eight, std::vector<int>& parent) {
  parent.resize(runs.size());
  for (std::size_t k = 0; k < runs.size(); ++k) parent[k] = static_cast<int>(k);
  const int slack = eight ? 1 : 0;
  for (int y = 1; y < n_rows; ++y) {
    int i = row_start[static_cast<std::size_t>(y - 1)], j = row_start[static_cast<std::size_t>(y)];
    const int i_end = j, j_end = row_start[static_cast<std::size_t>(y + 1)];
    while (i < i_end && j < j_end) {
      const auto& a = runs[static_cast<std::size_t>(i)];
      const auto& b = runs[static_cast<std::size_t>(j)];
      if (a.begin < b.end + slack && b.begin < a.end + slack) {
        const int ra = find(parent, i), rb = find(parent, j);
        if (ra != rb) parent[static_cast<std::size_t>(std::max(ra, rb))] = std::min(ra, rb);
      }
      if (a.end < b.end)
        ++i;
      else
        ++j;
    }
  }
  for (std::size_t k = 0; k < runs.size(); ++k) parent[k] = find(parent, static_cast<int>(k));
}

}  // namespace

void check_cleanup_options(const CleanupOptions& o) {
  if (o.open_radius < 0 || o.close_radius < 0 || o.min_area < 0 || o.keep_largest < 0)
    throw std::invalid_argument(
        "cleanup: open_radius, close_radius, min_area and keep_largest must be >= 0");
}

void clean_mask(const CleanupOptions& o, Eigen::Ref<ImageU8> mask, CleanupWorkspace& ws,
                bool binary) {
  check_cleanup_options(o);
  const int rows = static_cast<int>(mask.rows()), cols = static_cast<int>(mask.cols());
  if (rows == 0 || cols == 0) throw std::invalid_argument("mask: expected a non-empty image");
  const std::ptrdiff_t stride = mask.outerStride();
  std::uint8_t* m = mask.data();
  for (int y = 0; y < rows && !binary; ++y)
    for (int x = 0; x < cols; ++x) m[y * stride + x] = m[y * stride + x] ? 255 : 0;

  // Opening removes isolated false positives, closing bridges thin false negatives.
  ws.tmp_.resize(static_cast<std::size_t>(rows) * static_cast<std::size_t>(stride));
  std::uint8_t* tmp = ws.tmp_.data();
  if (o.open_radius > 0) {
    element_offsets(o.open_radius, ws.element_);
    morph<true>(m, tmp, rows, cols, stride, ws.element_, o.open_radius, ws.taps_);
    morph<false>(tmp, m, rows, cols, stride, ws.element_, o.open_radius, ws.taps_);
  }
  if (o.close_radius > 0) {
    element_offsets(o.close_radius, ws.element_);
    morph<false>(m, tmp, rows, cols, stride, ws.element_, o.close_radius, ws.taps_);
    morph<true>(tmp, m, rows, cols, stride, ws.element_, o.close_radius, ws.taps_);
  }
  const bool blobs = o.min_area > 0 || o.keep_largest > 0;
  const bool holes = o.max_hole_area != 0;
  if (!blobs && !holes) return;

  // Foreground runs, 8-connected components, area per component.
  auto& fg = ws.fg_;
  fg.clear();
  ws.fg_row_.assign(static_cast<std::size_t>(rows) + 1, 0);
  for (int y = 0; y < rows; ++y) {
    ws.fg_row_[static_cast<std::size_t>(y)] = static_cast<int>(fg.size());
    row_runs(m + y * stride, y, cols, fg);
  }
  ws.fg_row_[static_cast<std::size_t>(rows)] = static_cast<int>(fg.size());
  if (fg.empty()) return;
  auto& parent = ws.parent_;
  auto& area = ws.area_;
  auto& flag = ws.flag_;  // 1: removed
  flag.assign(fg.size(), 0);
  if (blobs) {
    label_runs(fg, ws.fg_row_, rows, true, parent);
    area.assign(fg.size(), 0);
    for (std::size_t k = 0; k < fg.size(); ++k)
      area[static_cast<std::size_t>(parent[k])] += fg[k].end - fg[k].begin;
    auto& roots = ws.roots_;
    roots.clear();
    for (std::size_t k = 0; k < fg.size(); ++k) {
      if (parent[k] != static_cast<int>(k)) continue;
      if (area[k] < o.min_area)
        flag[k] = 1;
      else
        roots.push_back(static_cast<int>(k));
    }
    if (o.keep_largest > 0 && static_cast<int>(roots.size()) > o.keep_largest) {
      std::stable_sort(roots.begin(), roots.end(), [&](int a, int b) {
        return area[static_cast<std::size_t>(a)] > area[static_cast<std::size_t>(b)];
      });
      for (std::size_t k = static_cast<std::size_t>(o.keep_largest); k < roots.size(); ++k)
        flag[static_cast<std::size_t>(roots[k])] = 1;
    }
    for (std::size_t k = 0; k < fg.size(); ++k) {
      flag[k] = flag[static_cast<std::size_t>(parent[k])];
      if (flag[k])
        std::memset(m + fg[k].row * stride + fg[k].begin, 0,
                    static_cast<std::size_t>(fg[k].end - fg[k].begin));
    }
  }
  if (!holes) return;

  // Holes: 4-connected background components inside the box of what is left that do not
  // touch its edge (outside the box all is background, so those are not enclosed).
  int y0 = rows, y1 = -1, x0 = cols, x1 = 0;
  for (std::size_t k = 0; k < fg.size(); ++k) {
    if (flag[k]) continue;
    y0 = std::min(y0, fg[k].row);
    y1 = std::max(y1, fg[k].row);
    x0 = std::min(x0, fg[k].begin);
    x1 = std::max(x1, fg[k].end);
  }
  if (y1 < y0) return;
  const int h = y1 - y0 + 1;
  auto& bg = ws.bg_;
  bg.clear();
  ws.bg_row_.assign(static_cast<std::size_t>(h) + 1, 0);
  for (int y = y0; y <= y1; ++y) {
    ws.bg_row_[static_cast<std::size_t>(y - y0)] = static_cast<int>(bg.size());
    int cursor = x0;
    for (int k = ws.fg_row_[static_cast<std::size_t>(y)];
         k < ws.fg_row_[static_cast<std::size_t>(y) + 1]; ++k) {
      if (flag[static_cast<std::size_t>(k)]) continue;
      const auto& run = fg[static_cast<std::size_t>(k)];
      if (run.begin > cursor) bg.push_back({y - y0, cursor, run.begin});
      cursor = run.end;
    }
    if (cursor < x1) bg.push_back({y - y0, cursor, x1});
  }
  ws.bg_row_[static_cast<std::size_t>(h)] = static_cast<int>(bg.size());
  if (bg.empty()) return;
  label_runs(bg, ws.bg_row_, h, false, parent);
  area.assign(bg.size(), 0);
  flag.assign(bg.size(), 0);  // 1: touches the edge of the box
  for (std::size_t k = 0; k < bg.size(); ++k) {
    const auto& run = bg[k];
    const auto root = static_cast<std::size_t>(parent[k]);
    area[root] += run.end - run.begin;
    if (run.row == 0 || run.row == h - 1 || run.begin == x0 || run.end == x1) flag[root] = 1;
  }
  for (std::size_t k = 0; k < bg.size(); ++k) {
    const auto root = static_cast<std::size_t>(parent[k]);
    if (flag[root] || (o.max_hole_area >= 0 && area[root] > o.max_hole_area)) continue;
    std::memset(m + (bg[k].row + y0) * stride + bg[k].begin, 255,
                static_cast<std::size_t>(bg[k].end - bg[k].begin));
  }
}

}  // namespace voxmocap
