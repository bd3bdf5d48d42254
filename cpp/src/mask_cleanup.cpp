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
    const std::size_t n = taps.size();
    const auto* t = taps.data();
    for (; x + 16 + radius <= cols; x += 16) {
      __m128i acc = _mm_loadu_si128(reinterpret_cast<const __m128i*>(t[0].first + x + t[0].second));
      for (std::size_t k = 1; k < n; ++k) {
        const __m128i v =
            _mm_loadu_si128(reinterpret_cast<const __m128i*>(t[k].first + x + t[k].second));
        acc = kErode ? _mm_and_si128(acc, v) : _mm_or_si128(acc, v);
      }
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x), acc);
    }
#endif
    for (; x < cols; ++x) out[x] = at(x);
  }
}

// Runs of nonzero pixels of row `p[0, cols)`, appended to `runs`.
void row_runs(const std::uint8_t* p, int row, int cols, std::vector<CleanupWorkspace::Run>& runs) {
  int x = 0;
  while (x < cols) {
    // Skip zeros eight at a time (most of a silhouette row is background).
    while (x + 8 <= cols) {
      std::uint64_t w;
      std::memcpy(&w, p + x, 8);
      if (w) break;
      x += 8;
    }
    while (x < cols && !p[x]) ++x;
    if (x == cols) break;
    const int begin = x;
    while (x + 8 <= cols) {
      std::uint64_t w;
      std::memcpy(&w, p + x, 8);
      if (w != ~std::uint64_t{0}) break;
      x += 8;
    }
    while (x < cols && p[x]) ++x;
    runs.push_back({row, begin, x});
  }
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

void clean_mask(const CleanupOptions& o, Eigen::Ref<ImageU8> mask, CleanupWorkspace& ws) {
  if (o.open_radius < 0 || o.close_radius < 0 || o.min_area < 0 || o.keep_largest < 0)
    throw std::invalid_argument(
        "cleanup: open_radius, close_radius, min_area and keep_largest must be >= 0");
  const int rows = static_cast<int>(mask.rows()), cols = static_cast<int>(mask.cols());
  if (rows == 0 || cols == 0) throw std::invalid_argument("mask: expected a non-empty image");
  const std::ptrdiff_t stride = mask.outerStride();
  std::uint8_t* m = mask.data();
  for (int y = 0; y < rows; ++y)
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
