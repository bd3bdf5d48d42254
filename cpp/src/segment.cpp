// Horprasert et al. 1999 background subtraction (see segment.hpp), the segmentation step of
// Mikić et al. Sec. 4.
#include "voxmocap/segment.hpp"

#include <omp.h>
#if defined(__linux__)
#include <sys/mman.h>
#endif

#if defined(__SSE2__)
#include <emmintrin.h>
#endif
// An AVX2 version of the foreground kernel, chosen at run time (the build targets plain
// x86-64): 8 pixels per instruction instead of 4, the same operations, so the same masks.
#if defined(__SSE2__) && defined(__x86_64__) && defined(__GNUC__)
#define VOXMOCAP_AVX2 1
#include <immintrin.h>
#endif

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>

namespace voxmocap {

namespace {

using Pixel = BackgroundStats::Pixel;

// Brightness distortion alpha (Horprasert Eq. 3: the scale of the background colour closest
// to I, each channel weighted by 1/s^2) and the squared chromaticity distortion CD^2 (Eq. 4:
// distance of I from that scaled colour, in units of s).
// 1 / sum_c u_c^2 (0 when the background is black), the denominator of Eq. 3.
inline float inv_den_of(const Pixel& p) {
  const float den = p.u[0] * p.u[0] + p.u[1] * p.u[1] + p.u[2] * p.u[2];
  return den > 1e-12f ? 1.0f / den : 0.0f;
}

inline void distortion(const Pixel& p, const std::uint8_t* I, float& alpha, float& cd2) {
  const float x0 = static_cast<float>(I[0]) * p.w[0];
  const float x1 = static_cast<float>(I[1]) * p.w[1];
  const float x2 = static_cast<float>(I[2]) * p.w[2];
  // A black background has no brightness to scale (inv_den = 0): any change is chromatic.
  const float inv_den = inv_den_of(p);
  alpha = inv_den > 0.0f ? (x0 * p.u[0] + x1 * p.u[1] + x2 * p.u[2]) * inv_den : 1.0f;
  const float d0 = x0 - alpha * p.u[0], d1 = x1 - alpha * p.u[1], d2 = x2 - alpha * p.u[2];
  cd2 = d0 * d0 + d1 * d1 + d2 * d2;
}

inline std::uint8_t classify_pixel(const Pixel& p, const Thresholds& t, const std::uint8_t* I) {
  float alpha, cd2;
  distortion(p, I, alpha, cd2);
  const float alpha_hat = (alpha - 1.0f) * p.inv_a;  // Eq. 5
  const float cd_hat = std::sqrt(cd2) * p.inv_b;     // Eq. 6
  // Sec. 4.2 decision rule; the alpha_min / alpha_max guards keep dark (bright) clothing,
  // whose colour may match the background's chromaticity, from being called shadow (highlight).
  if (cd_hat > t.tau_cd || alpha_hat < t.tau_alpha_lo)
    return static_cast<std::uint8_t>(PixelClass::Foreground);
  if (alpha_hat < t.tau_alpha2 && alpha < t.alpha_min)
    return static_cast<std::uint8_t>(PixelClass::Foreground);
  if (alpha_hat > t.tau_alpha1 && alpha > t.alpha_max)
    return static_cast<std::uint8_t>(PixelClass::Foreground);
  if (alpha_hat > t.tau_alpha2 && alpha_hat < t.tau_alpha1)
    return static_cast<std::uint8_t>(PixelClass::Background);
  if (alpha_hat < 0.0f) return static_cast<std::uint8_t>(PixelClass::Shadow);
  return static_cast<std::uint8_t>(PixelClass::Highlight);
}

void require(bool ok, const std::string& what) {
  if (!ok) throw std::invalid_argument(what);
}

std::string shape_str(Eigen::Index r, Eigen::Index c) {
  std::ostringstream s;
  s << "(" << r << ", " << c << ")";
  return s.str();
}

void check_frame(const BackgroundStats& stats, const Eigen::Ref<const ImageU8>& frame) {
  require(stats.rows() > 0, "background model is empty (fit it first)");
  require(frame.rows() == stats.rows() && frame.cols() == 3 * stats.cols(),
          "frame: expected shape (" + std::to_string(stats.rows()) + ", " +
              std::to_string(stats.cols()) + ", 3) like the background, got (" +
              std::to_string(frame.rows()) + ", " + std::to_string(frame.cols() / 3) + ", 3)");
}

template <typename Out>
void check_out(const BackgroundStats& stats, const Out& out, const char* what) {
  require(out.rows() == stats.rows() && out.cols() == stats.cols(),
          std::string(what) + ": expected shape " + shape_str(stats.rows(), stats.cols()) +
              ", got " + shape_str(out.rows(), out.cols()));
}

// The frame of a window test: its pixels and size (a view, no copy).
struct FrameView {
  const std::uint8_t* data;
  Eigen::Index stride;  // bytes per row
  int rows, cols;       // pixels
};

FrameView view_of(const Eigen::Ref<const ImageU8>& frame) {
  return {frame.data(), frame.outerStride(), static_cast<int>(frame.rows()),
          static_cast<int>(frame.cols() / 3)};
}

// Whether box_mean takes its unrolled 3x3 path inside the frame (set_window_fast; tests
// compare it with the general loop).
std::atomic<bool> use_fast_window{true};

// Rounded mean colour of the (2 radius + 1)^2 pixels around (r, c), the edge replicated:
// the value box_filter writes for that pixel (integer sums, so the order does not matter).
inline void box_mean(const FrameView& f, int r, int c, int radius, std::uint8_t out[3]) {
  unsigned sum[3] = {0, 0, 0};
  if (radius == 1 && r > 0 && r + 1 < f.rows && c > 0 && c + 1 < f.cols &&
      use_fast_window.load(std::memory_order_relaxed)) {
    // 3x3 away from the edge (nearly every test): no clamping, the loops unrolled.
    const std::uint8_t* p = f.data + (r - 1) * f.stride + 3 * (c - 1);
    for (int dy = 0; dy < 3; ++dy, p += f.stride)
      for (int k = 0; k < 3; ++k) sum[k] += p[k] + p[3 + k] + p[6 + k];
    for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>((sum[k] + 4u) / 9u);
    return;
  }
  for (int dy = -radius; dy <= radius; ++dy) {
    const std::uint8_t* row = f.data + std::clamp(r + dy, 0, f.rows - 1) * f.stride;
    for (int dx = -radius; dx <= radius; ++dx) {
      const std::uint8_t* p = row + 3 * std::clamp(c + dx, 0, f.cols - 1);
      sum[0] += p[0];
      sum[1] += p[1];
      sum[2] += p[2];
    }
  }
  const unsigned n = static_cast<unsigned>((2 * radius + 1) * (2 * radius + 1));
  for (int k = 0; k < 3; ++k) out[k] = static_cast<std::uint8_t>((sum[k] + n / 2) / n);
}

// The window test of ChromaWindow at pixel (r, c): the neighbourhood's mean colour is
// chromatically distorted beyond tau_cd (Eqs. 4 and 6 on the box-filtered model), and the
// pixel itself shares that change: its own colour offset from the (scaled) background, I -
// alpha E, reaches at least half-way along the neighbourhood's offset. A background pixel
// beside a strongly coloured person has a distorted neighbourhood but not that offset.
inline bool window_foreground(const ChromaWindow& w, const BackgroundStats& stats,
                              const FrameView& f, int r, int c) {
  std::uint8_t mean[3];
  box_mean(f, r, c, w.radius, mean);
  const std::size_t i =
      static_cast<std::size_t>(r) * static_cast<std::size_t>(f.cols) + static_cast<std::size_t>(c);
  const Pixel& pw = w.stats.pixels()[i];
  float alpha_w, cd2;
  distortion(pw, mean, alpha_w, cd2);
  if (!(std::sqrt(cd2) * pw.inv_b > w.tau_cd)) return false;
  const std::uint8_t* I = f.data + r * f.stride + 3 * c;
  float alpha_p, cd2_p;
  distortion(stats.pixels()[i], I, alpha_p, cd2_p);

  // E = u / w from the records already read (not from mean_: one cache miss less per test).
  const Pixel& pp = stats.pixels()[i];
  float dot = 0.0f, norm2 = 0.0f;
  for (int k = 0; k < 3; ++k) {
    const float d_w = static_cast<float>(mean[k]) - alpha_w * pw.u[k] / pw.w[k];
    const float d_p = static_cast<float>(I[k]) - alpha_p * pp.u[k] / pp.w[k];
    dot += d_w * d_p;
    norm2 += d_w * d_w;
  }
  return dot >= 0.25f * norm2;
}

void check_window(const BackgroundStats& stats, const ChromaWindow* w) {
  if (!w) return;
  require(w->radius >= 1 && w->radius <= 7,
          "window: radius must be in 1..7, got " + std::to_string(w->radius));
  require(w->reach >= 1, "window: reach must be >= 1, got " + std::to_string(w->reach));
  require(w->candidate > 0.0f && w->candidate <= 1.0f,
          "window: candidate must be in (0, 1], got " + std::to_string(w->candidate));
  require(w->stats.rows() == stats.rows() && w->stats.cols() == stats.cols(),
          "window: statistics of shape " + shape_str(w->stats.rows(), w->stats.cols()) +
              ", expected " + shape_str(stats.rows(), stats.cols()) + " like the background");
}

// The thresholds whose background region the window test's candidates leave: those of the
// per-pixel rule scaled by the window's `candidate` share (1: shadow and highlight only).
inline Thresholds candidate_thresholds(const ChromaWindow* w, const Thresholds& t) {
  Thresholds tc = t;
  if (w) {
    tc.tau_cd *= w->candidate;
    tc.tau_alpha1 *= w->candidate;
    tc.tau_alpha2 *= w->candidate;
  }
  return tc;
}

}  // namespace

void* allocate_pixel_table(std::size_t bytes) {
  // Small tables: cache-line aligned (a Pixel record is 32-byte aligned), the size a multiple
  // of the alignment as aligned_alloc requires.
  constexpr std::size_t kLine = 64, kHuge = std::size_t{2} << 20;
  if (bytes < kHuge)
    return std::aligned_alloc(kLine, (std::max<std::size_t>(bytes, 1) + kLine - 1) / kLine * kLine);
  const std::size_t size = (bytes + kHuge - 1) / kHuge * kHuge;
  void* p = std::aligned_alloc(kHuge, size);
#if defined(MADV_HUGEPAGE)
  if (p) madvise(p, size, MADV_HUGEPAGE);  // before the first touch: faulted in as huge pages
#endif
  return p;
}

void free_pixel_table(void* p, std::size_t) { std::free(p); }

void box_filter(const Eigen::Ref<const ImageU8>& frame, int radius, Eigen::Ref<ImageU8> out) {
  require(radius >= 1 && radius <= 7, "radius: expected 1..7, got " + std::to_string(radius));
  require(frame.rows() > 0 && frame.cols() > 0 && frame.cols() % 3 == 0,
          "frame: expected a non-empty (H, W, 3) image");
  require(out.rows() == frame.rows() && out.cols() == frame.cols(),
          "out: expected the frame's shape " + shape_str(frame.rows(), frame.cols() / 3) +
              ", got " + shape_str(out.rows(), out.cols() / 3));
  const FrameView f = view_of(frame);
  const int n_threads = std::max(1, omp_get_max_threads());
  // Separable sums: column sums over the rows of the window, then row sums of those (the
  // same integer sums as box_mean). One column-sum buffer per thread, made up front.
  std::vector<unsigned> column_sums(static_cast<std::size_t>(n_threads) * 3 *
                                    static_cast<std::size_t>(f.cols));
  const unsigned n = static_cast<unsigned>((2 * radius + 1) * (2 * radius + 1));
#pragma omp parallel for schedule(static) num_threads(n_threads)
  for (int r = 0; r < f.rows; ++r) {
    unsigned* vs = column_sums.data() + static_cast<std::size_t>(omp_get_thread_num()) * 3 *
                                            static_cast<std::size_t>(f.cols);
    std::fill(vs, vs + 3 * f.cols, 0u);
    for (int dy = -radius; dy <= radius; ++dy) {
      const std::uint8_t* row = f.data + std::clamp(r + dy, 0, f.rows - 1) * f.stride;
      for (int k = 0; k < 3 * f.cols; ++k) vs[k] += row[k];
    }
    std::uint8_t* o = out.data() + static_cast<Eigen::Index>(r) * out.outerStride();
    for (int c = 0; c < f.cols; ++c) {
      unsigned sum[3] = {0, 0, 0};
      for (int dx = -radius; dx <= radius; ++dx) {
        const unsigned* v = vs + 3 * std::clamp(c + dx, 0, f.cols - 1);
        sum[0] += v[0];
        sum[1] += v[1];
        sum[2] += v[2];
      }
      for (int k = 0; k < 3; ++k) o[3 * c + k] = static_cast<std::uint8_t>((sum[k] + n / 2) / n);
    }
  }
}

BackgroundStats::BackgroundStats(int rows, int cols)
    : rows_(rows),
      cols_(cols),
      px_(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols)),
      blocks_(static_cast<std::size_t>(rows) *
                  static_cast<std::size_t>((cols + kLanes - 1) / kLanes) * kLanes * kFields,
              0.0f),
      mean_(3 * px_.size()) {
  require(rows > 0 && cols > 0, "background size must be positive, got " + shape_str(rows, cols));
}

void BackgroundStats::set_pixel(std::size_t i, const float mu[3], const float s[3], float a,
                                float b) {
  Pixel& p = px_[i];
  for (int c = 0; c < 3; ++c) {
    mean_[3 * i + c] = mu[c];
    p.w[c] = 1.0f / s[c];
    p.u[c] = mu[c] / s[c];
  }
  p.inv_a = 1.0f / a;
  p.inv_b = 1.0f / b;
  const float fields[kFields] = {p.u[0], p.u[1], p.u[2], p.w[0], p.w[1], p.w[2], p.inv_a, p.inv_b};
  const int r = static_cast<int>(i / static_cast<std::size_t>(cols_)),
            c = static_cast<int>(i % static_cast<std::size_t>(cols_));
  float* blk = blocks_.data() + (block(r, c / kLanes) - blocks_.data());
  for (int f = 0; f < kFields; ++f) blk[f * kLanes + c % kLanes] = fields[f];
}

BackgroundStats::BackgroundStats(const Eigen::Ref<const RowMatrixXf>& mean,
                                 const Eigen::Ref<const RowMatrixXf>& sigma,
                                 const Eigen::Ref<const RowMatrixXf>& a,
                                 const Eigen::Ref<const RowMatrixXf>& b) {
  const Eigen::Index rows = a.rows(), cols = a.cols();
  require(rows > 0 && cols > 0,
          "a: expected a non-empty (H, W) array, got " + shape_str(rows, cols));
  require(b.rows() == rows && b.cols() == cols, "b: expected shape " + shape_str(rows, cols) +
                                                    " like a, got " +
                                                    shape_str(b.rows(), b.cols()));
  require(mean.rows() == rows && mean.cols() == 3 * cols, "mean: expected shape " +
                                                              shape_str(rows, 3 * cols) + ", got " +
                                                              shape_str(mean.rows(), mean.cols()));
  require(sigma.rows() == rows && sigma.cols() == 3 * cols,
          "sigma: expected shape " + shape_str(rows, 3 * cols) + ", got " +
              shape_str(sigma.rows(), sigma.cols()));
  require(mean.allFinite() && (mean.array() >= 0.0f).all(), "mean: expected finite values >= 0");
  require(sigma.allFinite() && (sigma.array() > 0.0f).all(), "sigma: expected finite values > 0");
  require(a.allFinite() && (a.array() > 0.0f).all(), "a: expected finite values > 0");
  require(b.allFinite() && (b.array() > 0.0f).all(), "b: expected finite values > 0");
  *this = BackgroundStats(static_cast<int>(rows), static_cast<int>(cols));
  for (Eigen::Index r = 0; r < rows; ++r) {
    for (Eigen::Index c = 0; c < cols; ++c) {
      const float mu[3] = {mean(r, 3 * c), mean(r, 3 * c + 1), mean(r, 3 * c + 2)};
      const float s[3] = {sigma(r, 3 * c), sigma(r, 3 * c + 1), sigma(r, 3 * c + 2)};
      set_pixel(static_cast<std::size_t>(r * cols + c), mu, s, a(r, c), b(r, c));
    }
  }
}

RowMatrixXf BackgroundStats::mean() const {
  return Eigen::Map<const RowMatrixXf>(mean_.data(), rows_, 3 * cols_);
}

RowMatrixXf BackgroundStats::sigma() const {
  RowMatrixXf m(rows_, 3 * cols_);
  for (int r = 0; r < rows_; ++r)
    for (int c = 0; c < cols_; ++c)
      for (int k = 0; k < 3; ++k)
        m(r, 3 * c + k) = 1.0f / px_[static_cast<std::size_t>(r) * cols_ + c].w[k];
  return m;
}

namespace {
// (rows, cols) image of 1 / (a per-pixel stored reciprocal), e.g. a_i from inv_a.
RowMatrixXf reciprocal_image(const PixelTable<BackgroundStats::Pixel>& px, int rows, int cols,
                             float BackgroundStats::Pixel::* field) {
  RowMatrixXf m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c)
      m(r, c) = 1.0f / px[static_cast<std::size_t>(r) * cols + c].*field;
  return m;
}
}  // namespace

RowMatrixXf BackgroundStats::a() const {
  return reciprocal_image(px_, rows_, cols_, &Pixel::inv_a);
}

RowMatrixXf BackgroundStats::b() const {
  return reciprocal_image(px_, rows_, cols_, &Pixel::inv_b);
}

BackgroundFit fit_background(const Eigen::Ref<const ImageU8>& frames, int n_frames,
                             const BackgroundFitOptions& o) {
  require(n_frames >= 2, "background: need at least 2 frames to estimate the spread, got " +
                             std::to_string(n_frames));
  require(frames.rows() % n_frames == 0 && frames.cols() % 3 == 0 && frames.rows() > 0,
          "background frames: expected n_frames*H rows and 3*W columns, got " +
              shape_str(frames.rows(), frames.cols()) + " for " + std::to_string(n_frames) +
              " frames");
  require(o.sigma_min > 0.0f && o.a_min > 0.0f && o.b_min > 0.0f,
          "background fit: sigma_min, a_min and b_min must be > 0");
  require(o.bins >= 16 && o.alpha_range > 0.0f && o.cd_range > 0.0f,
          "background fit: need bins >= 16 and positive histogram ranges");
  const int rows = static_cast<int>(frames.rows() / n_frames);
  const int cols = static_cast<int>(frames.cols() / 3);
  const std::size_t n_px = static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols);

  BackgroundFit fit;
  fit.stats = BackgroundStats(rows, cols);
  fit.alpha_range = o.alpha_range;
  fit.cd_range = o.cd_range;
  BackgroundStats& stats = fit.stats;

  // Pass 1 (Horprasert Sec. 4.1): mean E_i and spread s_i per channel, floored at sigma_min
  // (a pixel that never changes, e.g. saturated, would otherwise get s = 0).
  // Pass 2: a_i, b_i = RMS over the frames of (alpha - 1) and CD, with the statistics of pass 1.
  // Rows are independent; each thread walks its rows frame by frame, reading contiguous spans.
  std::vector<double> acc(n_px * 6, 0.0);
  const double inv_n = 1.0 / n_frames;
#pragma omp parallel for schedule(static)
  for (int r = 0; r < rows; ++r) {
    double* row_acc = acc.data() + static_cast<std::size_t>(r) * cols * 6;
    for (int k = 0; k < n_frames; ++k) {
      const std::uint8_t* I =
          frames.data() + (static_cast<Eigen::Index>(k) * rows + r) * frames.outerStride();
      for (int c = 0; c < cols; ++c)
        for (int ch = 0; ch < 3; ++ch) {
          const double v = I[3 * c + ch];
          row_acc[6 * c + ch] += v;
          row_acc[6 * c + 3 + ch] += v * v;
        }
    }
    for (int c = 0; c < cols; ++c) {
      float mu[3], s[3];
      for (int ch = 0; ch < 3; ++ch) {
        const double m = row_acc[6 * c + ch] * inv_n;
        const double var = std::max(0.0, row_acc[6 * c + 3 + ch] * inv_n - m * m);
        mu[ch] = static_cast<float>(m);
        s[ch] = std::max(o.sigma_min, static_cast<float>(std::sqrt(var)));
      }
      // Provisional a = b = 1; pass 2 below needs only u and w.
      stats.set_pixel(static_cast<std::size_t>(r) * cols + c, mu, s, 1.0f, 1.0f);
    }
    double* sum2 = row_acc;  // reuse: [0] sum (alpha-1)^2, [1] sum CD^2
    for (int c = 0; c < cols; ++c) sum2[2 * c] = sum2[2 * c + 1] = 0.0;
    const Pixel* P = stats.pixels().data() + static_cast<std::size_t>(r) * cols;
    for (int k = 0; k < n_frames; ++k) {
      const std::uint8_t* I =
          frames.data() + (static_cast<Eigen::Index>(k) * rows + r) * frames.outerStride();
      for (int c = 0; c < cols; ++c) {
        float alpha, cd2;
        distortion(P[c], I + 3 * c, alpha, cd2);
        sum2[2 * c] += static_cast<double>(alpha - 1.0f) * (alpha - 1.0f);
        sum2[2 * c + 1] += cd2;
      }
    }
    for (int c = 0; c < cols; ++c) {
      const Pixel& p = P[c];
      const float* mu = stats.mean_of(static_cast<std::size_t>(r) * cols + c);
      const float s[3] = {1.0f / p.w[0], 1.0f / p.w[1], 1.0f / p.w[2]};
      const float a = std::max(o.a_min, static_cast<float>(std::sqrt(sum2[2 * c] * inv_n)));
      const float b = std::max(o.b_min, static_cast<float>(std::sqrt(sum2[2 * c + 1] * inv_n)));
      stats.set_pixel(static_cast<std::size_t>(r) * cols + c, mu, s, a, b);
    }
  }

  // Pass 3 (Sec. 4.2): histograms of the normalised distortions over all training samples,
  // one pair per thread (allocated here, outside the loop), merged afterwards. Each sample is
  // measured as a new frame would be: against the statistics of the other K - 1 frames
  // (leave-one-out). In-sample values are biased low, badly so for few frames: with K = 5,
  // |alpha^| cannot exceed sqrt(K - 1) = 2, the 0.999 thresholds fell near 2 and ~19 % of a
  // new empty frame was foreground. alpha and the CD vector are linear in I for fixed E_i,
  // s_i, so leaving frame k out moves the mean by -e_k / (K - 1) and the mean square to
  // (S - e_k^2 K / (K - 1)) / (K - 1), with e_k the distortion and S the sum of e_j^2 of
  // pass 2 (the spread's own change is neglected).
  const int n_threads = omp_get_max_threads();
  const std::size_t bins = static_cast<std::size_t>(o.bins);
  std::vector<std::int64_t> hist(static_cast<std::size_t>(n_threads) * bins * 2, 0);
  const float alpha_scale = static_cast<float>(bins) / (2.0f * o.alpha_range);
  const float cd_scale = static_cast<float>(bins) / o.cd_range;
  const float last = static_cast<float>(bins - 1);
  const double loo_gain = static_cast<double>(n_frames) / (n_frames - 1);  // K / (K - 1)
  const double inv_rest = 1.0 / (n_frames - 1);
#pragma omp parallel num_threads(n_threads)
  {
    std::int64_t* h_alpha = hist.data() + static_cast<std::size_t>(omp_get_thread_num()) * bins * 2;
    std::int64_t* h_cd = h_alpha + bins;
#pragma omp for schedule(static)
    for (int r = 0; r < rows; ++r) {
      const Pixel* P = stats.pixels().data() + static_cast<std::size_t>(r) * cols;
      const double* sum2 = acc.data() + static_cast<std::size_t>(r) * cols * 6;  // of pass 2
      for (int k = 0; k < n_frames; ++k) {
        const std::uint8_t* I =
            frames.data() + (static_cast<Eigen::Index>(k) * rows + r) * frames.outerStride();
        for (int c = 0; c < cols; ++c) {
          float alpha, cd2;
          distortion(P[c], I + 3 * c, alpha, cd2);
          const double e2 = static_cast<double>(alpha - 1.0f) * (alpha - 1.0f);
          const float a_loo = std::max(
              o.a_min, static_cast<float>(
                           std::sqrt(std::max(0.0, (sum2[2 * c] - e2 * loo_gain) * inv_rest))));
          const float b_loo =
              std::max(o.b_min, static_cast<float>(std::sqrt(
                                    std::max(0.0, (sum2[2 * c + 1] - cd2 * loo_gain) * inv_rest))));
          const float ba =
              ((alpha - 1.0f) * static_cast<float>(loo_gain) / a_loo + o.alpha_range) * alpha_scale;
          const float bc = std::sqrt(cd2) * static_cast<float>(loo_gain) / b_loo * cd_scale;
          ++h_alpha[static_cast<std::size_t>(std::clamp(ba, 0.0f, last))];
          ++h_cd[static_cast<std::size_t>(std::clamp(bc, 0.0f, last))];
        }
      }
    }
  }
  fit.alpha_hist.assign(bins, 0);
  fit.cd_hist.assign(bins, 0);
  for (int t = 0; t < n_threads; ++t)
    for (std::size_t i = 0; i < bins; ++i) {
      fit.alpha_hist[i] += hist[(static_cast<std::size_t>(t) * 2) * bins + i];
      fit.cd_hist[i] += hist[(static_cast<std::size_t>(t) * 2 + 1) * bins + i];
    }
  return fit;
}

namespace {
// Smallest bin index whose cumulative count reaches `share` of the total.
std::size_t quantile_bin(const std::vector<std::int64_t>& h, double share) {
  std::int64_t total = 0;
  for (auto v : h) total += v;
  const double target = share * static_cast<double>(total);
  std::int64_t cum = 0;
  for (std::size_t i = 0; i < h.size(); ++i) {
    cum += h[i];
    if (static_cast<double>(cum) >= target) return i;
  }
  return h.size() - 1;
}
}  // namespace

Thresholds thresholds_for_rate(const BackgroundFit& fit, double r, const Thresholds& base) {
  require(r > 0.0 && r < 1.0,
          "detection_rate: expected a value in (0, 1), got " + std::to_string(r));
  require(!fit.alpha_hist.empty() && !fit.cd_hist.empty(), "background fit has no histograms");
  Thresholds t = base;
  const double na = static_cast<double>(fit.alpha_hist.size()),
               nc = static_cast<double>(fit.cd_hist.size());
  const double wa = 2.0 * fit.alpha_range / na, wc = fit.cd_range / nc;
  // Upper thresholds at the upper edge of their bin, the lower one at the lower edge, so the
  // chosen interval contains at least the share r of the training samples.
  t.tau_cd = static_cast<float>((quantile_bin(fit.cd_hist, r) + 1) * wc);
  const double tail = 0.5 * (1.0 - r);
  t.tau_alpha2 = static_cast<float>(-fit.alpha_range + quantile_bin(fit.alpha_hist, tail) * wa);
  t.tau_alpha1 =
      static_cast<float>(-fit.alpha_range + (quantile_bin(fit.alpha_hist, 1.0 - tail) + 1) * wa);
  return t;
}

void normalized_distortions(const BackgroundStats& stats, const Eigen::Ref<const ImageU8>& frame,
                            Eigen::Ref<RowMatrixXf> alpha_hat, Eigen::Ref<RowMatrixXf> cd_hat) {
  check_frame(stats, frame);
  check_out(stats, alpha_hat, "alpha_hat");
  check_out(stats, cd_hat, "cd_hat");
  const int rows = stats.rows(), cols = stats.cols();
  // Dynamic chunks of rows: on a shared machine a descheduled thread's rows are taken over
  // instead of stalling the frame (measured: static was 5x slower than 1 thread under load).
#pragma omp parallel for schedule(dynamic, 16)
  for (int r = 0; r < rows; ++r) {
    const Pixel* P = stats.pixels().data() + static_cast<std::size_t>(r) * cols;
    const std::uint8_t* I = frame.data() + static_cast<Eigen::Index>(r) * frame.outerStride();
    for (int c = 0; c < cols; ++c) {
      float alpha, cd2;
      distortion(P[c], I + 3 * c, alpha, cd2);
      alpha_hat(r, c) = (alpha - 1.0f) * P[c].inv_a;
      cd_hat(r, c) = std::sqrt(cd2) * P[c].inv_b;
    }
  }
}

void classify(const BackgroundStats& stats, const Thresholds& t,
              const Eigen::Ref<const ImageU8>& frame, Eigen::Ref<ImageU8> classes,
              const ChromaWindow* window) {
  check_frame(stats, frame);
  check_out(stats, classes, "classes");
  check_window(stats, window);
  const int rows = stats.rows(), cols = stats.cols();
  // With the window: its mask first (into `classes`), so that the classes agree with
  // foreground_mask exactly, region growing included (a debugging path: one pass more).
  if (window) foreground_mask(stats, t, frame, classes, 255, window);
  // Dynamic chunks of rows: on a shared machine a descheduled thread's rows are taken over
  // instead of stalling the frame (measured: static was 5x slower than 1 thread under load).
#pragma omp parallel for schedule(dynamic, 16)
  for (int r = 0; r < rows; ++r) {
    const Pixel* P = stats.pixels().data() + static_cast<std::size_t>(r) * cols;
    const std::uint8_t* I = frame.data() + static_cast<Eigen::Index>(r) * frame.outerStride();
    std::uint8_t* out = classes.data() + static_cast<Eigen::Index>(r) * classes.outerStride();
    for (int c = 0; c < cols; ++c)
      out[c] = window && out[c] == 255 ? static_cast<std::uint8_t>(PixelClass::Foreground)
                                       : classify_pixel(P[c], t, I + 3 * c);
  }
}

namespace {

#if defined(__SSE2__)
// Foreground lanes (all ones) of one block of 4 pixels B (see BackgroundStats::block) with
// colours (i0, i1, i2): the decision of classify_pixel == Foreground with the same float
// operations in the same order, so the same result.
// `changed` gets the foreground lanes and those whose distortions leave the background region
// of the thresholds `tc` (the window test's candidates).
inline __m128 foreground4(const float* B, __m128 i0, __m128 i1, __m128 i2, const Thresholds& t,
                          const Thresholds& tc, __m128& changed) {
  constexpr int L = BackgroundStats::kLanes;
  const __m128 one = _mm_set1_ps(1.0f);
  const __m128 u0 = _mm_loadu_ps(B), u1 = _mm_loadu_ps(B + L), u2 = _mm_loadu_ps(B + 2 * L);
  const __m128 x0 = _mm_mul_ps(i0, _mm_loadu_ps(B + 3 * L));
  const __m128 x1 = _mm_mul_ps(i1, _mm_loadu_ps(B + 4 * L));
  const __m128 x2 = _mm_mul_ps(i2, _mm_loadu_ps(B + 5 * L));
  // inv_den as inv_den_of: 1 / sum u_c^2, 0 for a black background.
  const __m128 den =
      _mm_add_ps(_mm_add_ps(_mm_mul_ps(u0, u0), _mm_mul_ps(u1, u1)), _mm_mul_ps(u2, u2));
  const __m128 lit = _mm_cmpgt_ps(den, _mm_set1_ps(1e-12f));
  const __m128 inv_den = _mm_and_ps(lit, _mm_div_ps(one, den));
  // Eq. 3, and alpha = 1 where the background is black, as distortion().
  const __m128 num =
      _mm_add_ps(_mm_add_ps(_mm_mul_ps(x0, u0), _mm_mul_ps(x1, u1)), _mm_mul_ps(x2, u2));
  const __m128 alpha =
      _mm_or_ps(_mm_and_ps(lit, _mm_mul_ps(num, inv_den)), _mm_andnot_ps(lit, one));
  // Eq. 4: CD^2.
  const __m128 d0 = _mm_sub_ps(x0, _mm_mul_ps(alpha, u0));
  const __m128 d1 = _mm_sub_ps(x1, _mm_mul_ps(alpha, u1));
  const __m128 d2 = _mm_sub_ps(x2, _mm_mul_ps(alpha, u2));
  const __m128 cd2 =
      _mm_add_ps(_mm_add_ps(_mm_mul_ps(d0, d0), _mm_mul_ps(d1, d1)), _mm_mul_ps(d2, d2));
  // Eqs. 5-6 and the foreground branches of the Sec. 4.2 rule.
  const __m128 ah = _mm_mul_ps(_mm_sub_ps(alpha, one), _mm_loadu_ps(B + 6 * L));
  const __m128 ch = _mm_mul_ps(_mm_sqrt_ps(cd2), _mm_loadu_ps(B + 7 * L));
  const __m128 fg = _mm_or_ps(_mm_or_ps(_mm_cmpgt_ps(ch, _mm_set1_ps(t.tau_cd)),
                                        _mm_cmplt_ps(ah, _mm_set1_ps(t.tau_alpha_lo))),
                              _mm_or_ps(_mm_and_ps(_mm_cmplt_ps(ah, _mm_set1_ps(t.tau_alpha2)),
                                                   _mm_cmplt_ps(alpha, _mm_set1_ps(t.alpha_min))),
                                        _mm_and_ps(_mm_cmpgt_ps(ah, _mm_set1_ps(t.tau_alpha1)),
                                                   _mm_cmpgt_ps(alpha, _mm_set1_ps(t.alpha_max)))));
  const __m128 in_band = _mm_and_ps(_mm_and_ps(_mm_cmpgt_ps(ah, _mm_set1_ps(tc.tau_alpha2)),
                                               _mm_cmplt_ps(ah, _mm_set1_ps(tc.tau_alpha1))),
                                    _mm_cmple_ps(ch, _mm_set1_ps(tc.tau_cd)));
  changed = _mm_or_ps(fg, _mm_andnot_ps(in_band, _mm_castsi128_ps(_mm_set1_epi32(-1))));
  return fg;
}

// 16 bytes as 4 vectors of 4 floats (exact: small integers).
inline void bytes_to_floats(__m128i b, __m128* f) {
  const __m128i z = _mm_setzero_si128();
  const __m128i lo = _mm_unpacklo_epi8(b, z), hi = _mm_unpackhi_epi8(b, z);
  f[0] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(lo, z));
  f[1] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(lo, z));
  f[2] = _mm_cvtepi32_ps(_mm_unpacklo_epi16(hi, z));
  f[3] = _mm_cvtepi32_ps(_mm_unpackhi_epi16(hi, z));
}

// The 16 pixels at I (48 bytes) as 4 groups of 4 pixels, each channel in one vector.
inline void deinterleave16(const std::uint8_t* I, __m128 (&ch)[4][3]) {
  __m128 f[12];  // channels interleaved: r0 g0 b0 r1 | g1 b1 r2 g2 | b2 r3 g3 b3 | ...
  for (int q = 0; q < 3; ++q)
    bytes_to_floats(_mm_loadu_si128(reinterpret_cast<const __m128i*>(I + 16 * q)), f + 4 * q);
  for (int q = 0; q < 4; ++q) {
    const __m128 a = f[3 * q], b = f[3 * q + 1], d = f[3 * q + 2];
    ch[q][0] =
        _mm_shuffle_ps(a, _mm_shuffle_ps(b, d, _MM_SHUFFLE(1, 0, 3, 2)), _MM_SHUFFLE(3, 0, 3, 0));
    ch[q][1] =
        _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(0, 0, 1, 1)),
                       _mm_shuffle_ps(b, d, _MM_SHUFFLE(2, 2, 3, 3)), _MM_SHUFFLE(2, 0, 2, 0));
    ch[q][2] =
        _mm_shuffle_ps(_mm_shuffle_ps(a, b, _MM_SHUFFLE(1, 1, 2, 2)),
                       _mm_shuffle_ps(d, d, _MM_SHUFFLE(3, 3, 0, 0)), _MM_SHUFFLE(2, 0, 2, 0));
  }
}

// 4 x 4 lanes of 0 / -1 → 16 bytes: `on` where fg, else `cand` where changed, else 0 (signed
// saturation keeps -1).
inline void store16(const __m128i (&fg)[4], const __m128i (&changed)[4], __m128i on16,
                    __m128i cand16, std::uint8_t* out) {
  const __m128i f = _mm_packs_epi16(_mm_packs_epi32(fg[0], fg[1]), _mm_packs_epi32(fg[2], fg[3]));
  const __m128i c = _mm_packs_epi16(_mm_packs_epi32(changed[0], changed[1]),
                                    _mm_packs_epi32(changed[2], changed[3]));
  _mm_storeu_si128(
      reinterpret_cast<__m128i*>(out),
      _mm_or_si128(_mm_and_si128(f, on16), _mm_and_si128(_mm_andnot_si128(f, c), cand16)));
}

// Whole steps of 16 pixels of a row; returns the first pixel not done.
int foreground_row_sse2(const BackgroundStats& stats, int row, const std::uint8_t* I,
                        const Thresholds& t, const Thresholds& tc, std::uint8_t on,
                        std::uint8_t cand, std::uint8_t* out, int begin, int end) {
  constexpr int L = BackgroundStats::kLanes;
  const __m128i on16 = _mm_set1_epi8(static_cast<char>(on));
  const __m128i cand16 = _mm_set1_epi8(static_cast<char>(cand));
  int c = begin;
  for (; c + 16 <= end; c += 16) {
    __m128 ch[4][3];
    deinterleave16(I + 3 * c, ch);
    __m128i fg[4], changed[4];
    for (int q = 0; q < 4; ++q) {
      __m128 chg;
      fg[q] = _mm_castps_si128(
          foreground4(stats.block(row, c / L + q), ch[q][0], ch[q][1], ch[q][2], t, tc, chg));
      changed[q] = _mm_castps_si128(chg);
    }
    store16(fg, changed, on16, cand16, out + c);
  }
  return c;
}

#if defined(VOXMOCAP_AVX2)
std::atomic<bool> use_avx2{__builtin_cpu_supports("avx2") != 0};

#define VMC_AVX2 __attribute__((target("avx2")))
// foreground4 on two neighbouring blocks (8 pixels) at once, the same operations.
VMC_AVX2 inline __m256 load_field(const float* B, int f) {
  constexpr int L = BackgroundStats::kLanes;
  return _mm256_set_m128(_mm_loadu_ps(B + L * BackgroundStats::kFields + f * L),
                         _mm_loadu_ps(B + f * L));
}

VMC_AVX2 inline __m256 foreground8(const float* B, __m256 i0, __m256 i1, __m256 i2,
                                   const Thresholds& t, const Thresholds& tc, __m256& changed) {
  const __m256 one = _mm256_set1_ps(1.0f);
  const __m256 u0 = load_field(B, 0), u1 = load_field(B, 1), u2 = load_field(B, 2);
  const __m256 x0 = _mm256_mul_ps(i0, load_field(B, 3));
  const __m256 x1 = _mm256_mul_ps(i1, load_field(B, 4));
  const __m256 x2 = _mm256_mul_ps(i2, load_field(B, 5));
  const __m256 den = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(u0, u0), _mm256_mul_ps(u1, u1)),
                                   _mm256_mul_ps(u2, u2));
  const __m256 lit = _mm256_cmp_ps(den, _mm256_set1_ps(1e-12f), _CMP_GT_OQ);
  const __m256 inv_den = _mm256_and_ps(lit, _mm256_div_ps(one, den));
  const __m256 num = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(x0, u0), _mm256_mul_ps(x1, u1)),
                                   _mm256_mul_ps(x2, u2));
  const __m256 alpha =
      _mm256_or_ps(_mm256_and_ps(lit, _mm256_mul_ps(num, inv_den)), _mm256_andnot_ps(lit, one));
  const __m256 d0 = _mm256_sub_ps(x0, _mm256_mul_ps(alpha, u0));
  const __m256 d1 = _mm256_sub_ps(x1, _mm256_mul_ps(alpha, u1));
  const __m256 d2 = _mm256_sub_ps(x2, _mm256_mul_ps(alpha, u2));
  const __m256 cd2 = _mm256_add_ps(_mm256_add_ps(_mm256_mul_ps(d0, d0), _mm256_mul_ps(d1, d1)),
                                   _mm256_mul_ps(d2, d2));
  const __m256 ah = _mm256_mul_ps(_mm256_sub_ps(alpha, one), load_field(B, 6));
  const __m256 ch = _mm256_mul_ps(_mm256_sqrt_ps(cd2), load_field(B, 7));
  const __m256 f_cd = _mm256_cmp_ps(ch, _mm256_set1_ps(t.tau_cd), _CMP_GT_OQ);
  const __m256 f_lo = _mm256_cmp_ps(ah, _mm256_set1_ps(t.tau_alpha_lo), _CMP_LT_OQ);
  const __m256 f_dark =
      _mm256_and_ps(_mm256_cmp_ps(ah, _mm256_set1_ps(t.tau_alpha2), _CMP_LT_OQ),
                    _mm256_cmp_ps(alpha, _mm256_set1_ps(t.alpha_min), _CMP_LT_OQ));
  const __m256 f_bright =
      _mm256_and_ps(_mm256_cmp_ps(ah, _mm256_set1_ps(t.tau_alpha1), _CMP_GT_OQ),
                    _mm256_cmp_ps(alpha, _mm256_set1_ps(t.alpha_max), _CMP_GT_OQ));
  const __m256 fg = _mm256_or_ps(_mm256_or_ps(f_cd, f_lo), _mm256_or_ps(f_dark, f_bright));
  const __m256 in_band =
      _mm256_and_ps(_mm256_and_ps(_mm256_cmp_ps(ah, _mm256_set1_ps(tc.tau_alpha2), _CMP_GT_OQ),
                                  _mm256_cmp_ps(ah, _mm256_set1_ps(tc.tau_alpha1), _CMP_LT_OQ)),
                    _mm256_cmp_ps(ch, _mm256_set1_ps(tc.tau_cd), _CMP_LE_OQ));
  changed = _mm256_or_ps(fg, _mm256_andnot_ps(in_band, _mm256_castsi256_ps(_mm256_set1_epi32(-1))));
  return fg;
}

VMC_AVX2 int foreground_row_avx2(const BackgroundStats& stats, int row, const std::uint8_t* I,
                                 const Thresholds& t, const Thresholds& tc, std::uint8_t on,
                                 std::uint8_t cand, std::uint8_t* out, int begin, int end) {
  constexpr int L = BackgroundStats::kLanes;
  const __m128i on16 = _mm_set1_epi8(static_cast<char>(on));
  const __m128i cand16 = _mm_set1_epi8(static_cast<char>(cand));
  int c = begin;
  for (; c + 16 <= end; c += 16) {
    __m128 ch[4][3];
    deinterleave16(I + 3 * c, ch);
    __m128i fg[4], changed[4];
    for (int h = 0; h < 2; ++h) {
      __m256 chg;
      const __m256 m = foreground8(stats.block(row, c / L + 2 * h),
                                   _mm256_set_m128(ch[2 * h + 1][0], ch[2 * h][0]),
                                   _mm256_set_m128(ch[2 * h + 1][1], ch[2 * h][1]),
                                   _mm256_set_m128(ch[2 * h + 1][2], ch[2 * h][2]), t, tc, chg);
      fg[2 * h] = _mm_castps_si128(_mm256_castps256_ps128(m));
      fg[2 * h + 1] = _mm_castps_si128(_mm256_extractf128_ps(m, 1));
      changed[2 * h] = _mm_castps_si128(_mm256_castps256_ps128(chg));
      changed[2 * h + 1] = _mm_castps_si128(_mm256_extractf128_ps(chg, 1));
    }
    store16(fg, changed, on16, cand16, out + c);
  }
  return c;
}
#undef VMC_AVX2
#endif  // VOXMOCAP_AVX2
#endif  // __SSE2__

// Foreground (`on`) or not (0) of the pixels of model row `row` from its interleaved colour
// pixels I; with `cand` != 0, pixels that are shadow or highlight get `cand` instead of 0 (for
// the window test). 16 pixels per step with SSE2 or AVX2 (three 16-byte loads, de-interleaved
// in registers, one 16-byte store); the rest of the row through a small buffer on the stack.
// Only the columns [begin, end) are written (begin a multiple of the block width, 4; I and
// out point at the row's column 0).
void foreground_row(const BackgroundStats& stats, int row, const std::uint8_t* I,
                    const Thresholds& t, const Thresholds& tc, std::uint8_t on, std::uint8_t cand,
                    std::uint8_t* out, int begin, int end) {
  constexpr int L = BackgroundStats::kLanes;
  const int n = end;
  int c = begin;
#if defined(__SSE2__)
#if defined(VOXMOCAP_AVX2)
  if (use_avx2.load(std::memory_order_relaxed))
    c = foreground_row_avx2(stats, row, I, t, tc, on, cand, out, begin, end);
  else
#endif
    c = foreground_row_sse2(stats, row, I, t, tc, on, cand, out, begin, end);
#endif
  constexpr int kChunk = 256;  // pixels, a multiple of L
  alignas(16) float f0[kChunk], f1[kChunk], f2[kChunk];
  for (int c0 = c; c0 < n; c0 += kChunk) {
    const int m = std::min(kChunk, n - c0);
    const std::uint8_t* src = I + 3 * c0;
    for (int j = 0; j < m; ++j) {
      f0[j] = src[3 * j];
      f1[j] = src[3 * j + 1];
      f2[j] = src[3 * j + 2];
    }
    for (int j = m; j % L; ++j) f0[j] = f1[j] = f2[j] = 0.0f;  // the padding lanes
    for (int j = 0; j < m; j += L) {
      const float* B = stats.block(row, (c0 + j) / L);
      std::uint8_t lanes[L];
#if defined(__SSE2__)
      __m128 chg;
      const int bits = _mm_movemask_ps(foreground4(B, _mm_load_ps(f0 + j), _mm_load_ps(f1 + j),
                                                   _mm_load_ps(f2 + j), t, tc, chg));
      const int changed = _mm_movemask_ps(chg);
      for (int q = 0; q < L; ++q) lanes[q] = (bits >> q) & 1 ? on : ((changed >> q) & 1 ? cand : 0);
#else
      constexpr auto F = static_cast<std::uint8_t>(PixelClass::Foreground);
      constexpr auto Bg = static_cast<std::uint8_t>(PixelClass::Background);  // of tc
      for (int q = 0; q < L; ++q) {
        Pixel p{{B[q], B[L + q], B[2 * L + q]},
                {B[3 * L + q], B[4 * L + q], B[5 * L + q]},
                B[6 * L + q],
                B[7 * L + q]};
        const std::uint8_t px[3] = {static_cast<std::uint8_t>(f0[j + q]),
                                    static_cast<std::uint8_t>(f1[j + q]),
                                    static_cast<std::uint8_t>(f2[j + q])};
        lanes[q] = classify_pixel(p, t, px) == F ? on : classify_pixel(p, tc, px) == Bg ? 0 : cand;
      }
#endif
      std::memcpy(out + c0 + j, lanes, static_cast<std::size_t>(std::min(L, m - j)));
    }
  }
}

// The markers of a mask being grown, other than `on` and 0: `cand` (a candidate, written by
// foreground_row) and `queued` (a candidate waiting for its window test).
struct Markers {
  std::uint8_t on, cand, queued;
};

inline Markers markers_for(std::uint8_t on) {
  std::uint8_t v[2];
  int n = 0;
  for (std::uint8_t k = 1; n < 2; ++k)
    if (k != on) v[n++] = k;
  return {on, v[0], v[1]};
}

// Region growing from the foreground into the candidates (see foreground_row) that pass the
// window test: a candidate joins the mask when it passes and is 4-connected to foreground
// through candidates that pass; every other candidate becomes 0. Person pixels that look like
// shadow are inside the silhouette, joined to its confident part; the noise candidates of the
// rest of the frame are never tested, so the cost follows the person, not the frame. Growth
// stops `reach` pixels (4-connected steps) from the foreground: compression artefacts that
// pass the test one after another must not carry the mask far (JPEG halo above a head, 9 px
// at most in the MJPG test). Breadth first, so every pixel is reached by its shortest path
// and the result does not depend on the order (each test reads only the frame).
// Only the pixels of `box` (rows r0..r1, columns c0..c1, half-open) are scanned: every
// candidate lies in it (segment_views' region of interest; the whole frame otherwise).
void grow_candidates(const ChromaWindow& w, const BackgroundStats& stats, const FrameView& f,
                     std::uint8_t* m, Eigen::Index stride, const Markers& mk,
                     std::vector<int>& queue, const MaskBox& box) {
  const int rows = f.rows, cols = f.cols;
  queue.clear();  // triples (row, column, steps from the foreground)
  auto push = [&](int r, int c, int steps) {
    std::uint8_t& v = m[r * stride + c];
    if (v == mk.cand) {
      v = mk.queued;
      const int i = r * cols + c;
      queue.push_back(r);
      queue.push_back(c);
      queue.push_back(steps);
      // The test runs when the queue reaches this pixel, long after: fetch its records now
      // (they are read at random otherwise, one cache miss each; the test is memory-bound).
      // (one cache line each, see BackgroundStats::Pixel).
      __builtin_prefetch(w.stats.pixels().data() + i);
      __builtin_prefetch(stats.pixels().data() + i);
    }
  };
  auto push_neighbours = [&](int r, int c, int steps) {
    if (r > 0) push(r - 1, c, steps);
    if (r + 1 < rows) push(r + 1, c, steps);
    if (c > 0) push(r, c - 1, steps);
    if (c + 1 < cols) push(r, c + 1, steps);
  };
  // Seeds: the candidates next to foreground.
  auto seed = [&](int r, int c) { push_neighbours(r, c, 1); };
  for (int r = box.r0; r < box.r1; ++r) {
    const std::uint8_t* row = m + r * stride;
    int c = box.c0;
#if defined(__SSE2__)
    const __m128i on16 = _mm_set1_epi8(static_cast<char>(mk.on));
    for (; c + 16 <= box.c1; c += 16) {
      int bits = _mm_movemask_epi8(
          _mm_cmpeq_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(row + c)), on16));
      while (bits) {
        seed(r, c + __builtin_ctz(static_cast<unsigned>(bits)));
        bits &= bits - 1;
      }
    }
#endif
    for (; c < box.c1; ++c)
      if (row[c] == mk.on) seed(r, c);
  }
  for (std::size_t head = 0; head < queue.size(); head += 3) {
    const int r = queue[head], c = queue[head + 1], steps = queue[head + 2];
    if (window_foreground(w, stats, f, r, c)) {
      m[r * stride + c] = mk.on;
      if (steps < w.reach) push_neighbours(r, c, steps + 1);
    } else {
      m[r * stride + c] = 0;
    }
  }
  // Candidates never reached stay background.
  for (int r = box.r0; r < box.r1; ++r) {
    std::uint8_t* row = m + r * stride;
    int c = box.c0;
#if defined(__SSE2__)
    const __m128i on16 = _mm_set1_epi8(static_cast<char>(mk.on));
    for (; c + 16 <= box.c1; c += 16) {
      __m128i* p = reinterpret_cast<__m128i*>(row + c);
      const __m128i v = _mm_loadu_si128(p);
      _mm_storeu_si128(p, _mm_and_si128(v, _mm_cmpeq_epi8(v, on16)));
    }
#endif
    for (; c < box.c1; ++c)
      if (row[c] != mk.on) row[c] = 0;
  }
}

}  // namespace

void foreground_mask(const BackgroundStats& stats, const Thresholds& t,
                     const Eigen::Ref<const ImageU8>& frame, Eigen::Ref<ImageU8> mask,
                     std::uint8_t on, const ChromaWindow* window) {
  check_frame(stats, frame);
  check_out(stats, mask, "mask");
  check_window(stats, window);
  const int rows = stats.rows();
  const Markers mk = markers_for(on);
  const std::uint8_t cand = window ? mk.cand : 0;
  const Thresholds tc = candidate_thresholds(window, t);
#pragma omp parallel for schedule(dynamic, 16)
  for (int r = 0; r < rows; ++r)
    foreground_row(stats, r, frame.data() + static_cast<Eigen::Index>(r) * frame.outerStride(), t,
                   tc, on, cand, mask.data() + static_cast<Eigen::Index>(r) * mask.outerStride(), 0,
                   stats.cols());
  if (window) {
    std::vector<int> stack;
    grow_candidates(*window, stats, view_of(frame), mask.data(), mask.outerStride(), mk, stack,
                    {0, rows, 0, stats.cols()});
  }
}

bool foreground_avx2() {
#if defined(VOXMOCAP_AVX2)
  return use_avx2.load();
#else
  return false;
#endif
}

bool set_foreground_avx2(bool enable) {
#if defined(VOXMOCAP_AVX2)
  use_avx2.store(enable && __builtin_cpu_supports("avx2"));
#else
  (void)enable;
#endif
  return foreground_avx2();
}

bool window_fast() { return use_fast_window.load(); }

bool set_window_fast(bool enable) {
  use_fast_window.store(enable);
  return window_fast();
}

namespace {

// Bounding box of the nonzero pixels of `mask` inside `region` (empty when there are none)
// and their number.
MaskBox mask_box(const Eigen::Map<ImageU8>& mask, const MaskBox& region, long& area) {
  MaskBox b{region.r1, region.r0, region.c1, region.c0};
  area = 0;
  for (int r = region.r0; r < region.r1; ++r) {
    const std::uint8_t* row = mask.data() + static_cast<Eigen::Index>(r) * mask.outerStride();
    int c = region.c0;
    while (c < region.c1 && !row[c]) ++c;
    if (c == region.c1) continue;
    int e = region.c1;
    while (!row[e - 1]) --e;
    for (int x = c; x < e; ++x) area += row[x] != 0;
    b.r0 = std::min(b.r0, r);
    b.r1 = r + 1;
    b.c0 = std::min(b.c0, c);
    b.c1 = std::max(b.c1, e);
  }
  return b.empty() ? MaskBox{} : b;
}

// The region segment_views works in for a camera: `box` grown by `margin`, columns widened
// to multiples of 16 (the kernels' step; the model's blocks of 4 pixels need a multiple of 4).
MaskBox roi_of(const MaskBox& box, int margin, int rows, int cols) {
  MaskBox r;
  r.r0 = std::max(0, box.r0 - margin);
  r.r1 = std::min(rows, box.r1 + margin);
  r.c0 = std::max(0, box.c0 - margin) / 16 * 16;
  r.c1 = std::min(cols, (box.c1 + margin + 15) / 16 * 16);
  return r;
}

// Whether `box` (the new mask's) comes within `band` pixels of a side of `roi` that is not
// the image's edge.
bool near_roi_edge(const MaskBox& box, const MaskBox& roi, int band, int rows, int cols) {
  if (box.empty()) return false;
  return (roi.r0 > 0 && box.r0 < roi.r0 + band) || (roi.r1 < rows && box.r1 > roi.r1 - band) ||
         (roi.c0 > 0 && box.c0 < roi.c0 + band) || (roi.c1 < cols && box.c1 > roi.c1 - band);
}

}  // namespace

void segment_views(const std::vector<const BackgroundStats*>& stats,
                   const std::vector<Thresholds>& thresholds,
                   const std::vector<Eigen::Map<const ImageU8>>& frames,
                   std::vector<Eigen::Map<ImageU8>>& masks, const CleanupOptions* cleanup,
                   SegmentWorkspace& ws, const std::vector<const ChromaWindow*>& windows,
                   int roi_margin) {
  const std::size_t n = stats.size();
  require(thresholds.size() == n && frames.size() == n && masks.size() == n,
          "segment_views: expected one model, thresholds, frame and mask per camera, got " +
              std::to_string(n) + ", " + std::to_string(thresholds.size()) + ", " +
              std::to_string(frames.size()) + ", " + std::to_string(masks.size()));
  for (std::size_t k = 0; k < n; ++k) {
    const std::string cam = "camera " + std::to_string(k) + ": ";
    require(stats[k] != nullptr, cam + "no background model");
    try {
      check_frame(*stats[k], frames[k]);
      check_out(*stats[k], masks[k], "mask");
      if (!windows.empty()) check_window(*stats[k], windows[k]);
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(cam + e.what());
    }
  }
  require(windows.empty() || windows.size() == n,
          "segment_views: expected no window or one per camera, got " +
              std::to_string(windows.size()) + " for " + std::to_string(n) + " cameras");
  require(roi_margin >= 0, "roi_margin: expected >= 0 pixels, got " + std::to_string(roi_margin));
  if (cleanup) check_cleanup_options(*cleanup);  // clean_mask must not throw in the loop
  if (ws.cameras.size() < n) ws.cameras.resize(n);
  if (ws.stacks.size() < n) ws.stacks.resize(n);
  if (ws.boxes.size() < n) {
    ws.boxes.resize(n);
    ws.areas.resize(n, 0);
    ws.box_sizes.resize(n, {0, 0});
  }
  if (ws.rois.size() < n) ws.rois.resize(n);
  if (ws.n_counters < n) {
    ws.blocks_left.reset(new std::atomic<int>[n]);
    ws.n_counters = n;
  }
  ws.roi_fallbacks = 0;
  // The region of each camera: the previous mask's box grown by the margin, or the frame.
  for (std::size_t k = 0; k < n; ++k) {
    const int rows = stats[k]->rows(), cols = stats[k]->cols();
    const MaskBox full{0, rows, 0, cols};
    const bool known = !ws.boxes[k].empty() && ws.box_sizes[k] == std::array<int, 2>{rows, cols};
    ws.rois[k] = roi_margin > 0 && known ? roi_of(ws.boxes[k], roi_margin, rows, cols) : full;
  }
  // Pixels within this band of the region's edge may differ from the whole frame's: the
  // morphology reads pixels outside the region (open_radius + close_radius), the region
  // growing stops at it.
  const int band = (cleanup ? cleanup->open_radius + cleanup->close_radius : 0) + 2;
  // Blocks of rows of every camera in one dynamic loop (a thread that the shared machine
  // deschedules holds up one block, and one camera alone still uses every thread). The thread
  // that finishes a camera's last block cleans that camera's mask, with no barrier between
  // the phases (acq_rel: the other threads' rows of the mask are visible to it).
  constexpr int kBlock = 16;
  std::vector<int>& first_block = ws.first_block;
  first_block.assign(n + 1, 0);
  for (std::size_t k = 0; k < n; ++k)
    first_block[k + 1] = first_block[k] + (ws.rois[k].r1 - ws.rois[k].r0 + kBlock - 1) / kBlock;
  std::atomic<int>* left = ws.blocks_left.get();
  for (std::size_t k = 0; k < n; ++k) left[k] = first_block[k + 1] - first_block[k];
  const int n_blocks = first_block[n];
#pragma omp parallel for schedule(dynamic, 1)
  for (int blk = 0; blk < n_blocks; ++blk) {
    const auto k = static_cast<std::size_t>(
        std::upper_bound(first_block.begin(), first_block.end(), blk) - first_block.begin() - 1);
    const BackgroundStats& s = *stats[k];
    const MaskBox roi = ws.rois[k];
    const int r0 = roi.r0 + (blk - first_block[k]) * kBlock, r1 = std::min(roi.r1, r0 + kBlock);
    const ChromaWindow* w = windows.empty() ? nullptr : windows[k];
    const Markers mk = markers_for(255);
    const std::uint8_t cand = w ? mk.cand : 0;
    const Thresholds tc = candidate_thresholds(w, thresholds[k]);
    const int cols = s.cols();
    auto row_of = [&](int r) {
      return masks[k].data() + static_cast<Eigen::Index>(r) * masks[k].outerStride();
    };
    auto segment_rows = [&](int ra, int rb, int ca, int cb) {
      for (int r = ra; r < rb; ++r)
        foreground_row(s, r,
                       frames[k].data() + static_cast<Eigen::Index>(r) * frames[k].outerStride(),
                       thresholds[k], tc, 255, cand, row_of(r), ca, cb);
    };
    for (int r = r0; r < r1; ++r) {  // outside the region's columns: background
      std::memset(row_of(r), 0, static_cast<std::size_t>(roi.c0));
      std::memset(row_of(r) + roi.c1, 0, static_cast<std::size_t>(cols - roi.c1));
    }
    segment_rows(r0, r1, roi.c0, roi.c1);
    if (left[k].fetch_sub(1, std::memory_order_acq_rel) == 1) {
      const int rows = s.rows();
      for (int r = 0; r < rows; ++r)
        if (r < roi.r0 || r >= roi.r1) std::memset(row_of(r), 0, static_cast<std::size_t>(cols));
      long area = 0;  // of the mask `finish` made
      auto finish = [&](const MaskBox& region) {
        if (w)
          grow_candidates(*w, s, view_of(frames[k]), masks[k].data(), masks[k].outerStride(), mk,
                          ws.stacks[k], region);
        if (cleanup) {
          Eigen::Ref<ImageU8> view =
              masks[k].block(region.r0, region.c0, region.r1 - region.r0, region.c1 - region.c0);
          clean_mask(*cleanup, view, ws.cameras[k], /*binary=*/true);
        }
        return mask_box(masks[k], region, area);
      };
      MaskBox box = finish(roi);
      const MaskBox full{0, rows, 0, cols};
      const bool partial = roi.r0 > 0 || roi.r1 < rows || roi.c0 > 0 || roi.c1 < cols;
      // The person reaches the region's edge, or most of the silhouette is gone from it (a
      // jump beyond the margin leaves the region empty or a stray piece): the whole frame.
      if (partial && (near_roi_edge(box, roi, band, rows, cols) || 2 * area < ws.areas[k])) {
        segment_rows(0, rows, 0, cols);
        box = finish(full);
        ws.rois[k] = full;
        ws.roi_fallbacks.fetch_add(1, std::memory_order_relaxed);
      }
      ws.boxes[k] = box;
      ws.areas[k] = area;
      ws.box_sizes[k] = {rows, cols};
    }
  }
}

}  // namespace voxmocap
