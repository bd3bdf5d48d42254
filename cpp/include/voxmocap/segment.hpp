// Background subtraction with shadow and highlight detection after Horprasert, Harwood and
// Davis, "A statistical approach for real-time robust background subtraction and shadow
// detection" (ICCV Frame-Rate Workshop 1999), the segmentation used by Mikić et al. (Sec. 4).
//
// Colour frames are row-major 8-bit images with the three channels interleaved, viewed as an
// ImageU8 of rows = height and cols = 3 * width (a C-ordered (H, W, 3) numpy array). Channel
// order does not matter: every formula is symmetric in the channels (BGR from OpenCV is fine).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <new>
#include <vector>

#include "voxmocap/mask_cleanup.hpp"
#include "voxmocap/types.hpp"

namespace voxmocap {

// Allocator of the per-pixel tables of a background model (~10 MB each at 640x480): backed by
// transparent huge pages where the system offers them on request (madvise), since the window
// test reads the records of scattered pixels and on 4 KB pages nearly every read was also a
// TLB miss (perf: a quarter of the test's time stalled at its prefetches). Falls back to the
// ordinary heap for small tables; the contents are the same either way.
template <class T>
struct PixelTableAllocator {
  using value_type = T;
  PixelTableAllocator() = default;
  template <class U>
  PixelTableAllocator(const PixelTableAllocator<U>&) {}
  T* allocate(std::size_t n);
  void deallocate(T* p, std::size_t n);
  template <class U>
  bool operator==(const PixelTableAllocator<U>&) const {
    return true;
  }
  template <class U>
  bool operator!=(const PixelTableAllocator<U>&) const {
    return false;
  }
};

// Storage of `bytes` for a PixelTable, or nullptr: from 2 MB on, aligned to and rounded up
// to 2 MB and advised as huge pages; release with free_pixel_table(p, bytes).
void* allocate_pixel_table(std::size_t bytes);
void free_pixel_table(void* p, std::size_t bytes);

template <class T>
T* PixelTableAllocator<T>::allocate(std::size_t n) {
  void* p = allocate_pixel_table(n * sizeof(T));
  if (!p) throw std::bad_alloc();
  return static_cast<T*>(p);
}

template <class T>
void PixelTableAllocator<T>::deallocate(T* p, std::size_t n) {
  free_pixel_table(p, n * sizeof(T));
}

template <class T>
using PixelTable = std::vector<T, PixelTableAllocator<T>>;

// Pixel classes of Horprasert et al. (Sec. 4 of their paper), as stored in a class image.
enum class PixelClass : std::uint8_t { Background = 0, Foreground = 1, Shadow = 2, Highlight = 3 };

// Lower bounds that keep the per-pixel normalisation finite (Horprasert's handling of pixels
// whose background hardly varies, e.g. saturated or very dark ones).
struct BackgroundFitOptions {
  float sigma_min = 2.0f;  // grey levels: floor of the per-channel standard deviation s_i
  float a_min = 0.005f;    // floor of a_i, the RMS brightness distortion (alpha - 1)
  // Floor of b_i, the RMS chromaticity distortion in units of s. Gaussian sensor noise gives
  // b ~ sqrt(2); compressed video (JPEG/MJPG flattens chroma) gives far less, and normalising
  // by that would turn every compression artefact near the person into foreground.
  float b_min = 1.0f;
  float alpha_range = 64.0f;  // histogram of normalised alpha covers [-range, range]
  float cd_range = 64.0f;     // histogram of normalised CD covers [0, range]
  int bins = 16384;           // bins of each histogram
};

// Decision thresholds on the normalised distortions (Horprasert Sec. 4.2).
//   F if CD^ > tau_cd or alpha^ < tau_alpha_lo,
//     or alpha^ < tau_alpha2 and alpha < alpha_min (too dark for a shadow: dark clothing),
//     or alpha^ > tau_alpha1 and alpha > alpha_max (too bright for a highlight)
//   B else if tau_alpha2 < alpha^ < tau_alpha1
//   S else if alpha^ < 0
//   H otherwise
struct Thresholds {
  float tau_cd = 10.0f;
  float tau_alpha1 = 8.0f;      // > 0: brighter than this (normalised) is highlight
  float tau_alpha2 = -8.0f;     // < 0: darker than this (normalised) is shadow
  float tau_alpha_lo = -1e30f;  // normalised; the paper's guard against dark foreground
  float alpha_min = 0.4f;       // raw brightness ratio; same guard, in physical units
  float alpha_max = 1e30f;      // raw brightness ratio; brighter than this is foreground
};

// The constant part of the model: per-pixel statistics learned from background frames, with
// the per-pixel terms of alpha and CD precomputed so that a frame costs one pass.
class BackgroundStats {
 public:
  BackgroundStats() = default;
  // Storage for rows x cols pixels, filled by set_pixel (fit_background and the constructor
  // below do this).
  BackgroundStats(int rows, int cols);
  // From stored statistics, each (rows, 3*cols) row-major interleaved like a frame, except a
  // and b which are (rows, cols). Throws std::invalid_argument on size mismatch or values
  // that are not finite and positive where they must be.
  BackgroundStats(const Eigen::Ref<const RowMatrixXf>& mean,
                  const Eigen::Ref<const RowMatrixXf>& sigma,
                  const Eigen::Ref<const RowMatrixXf>& a, const Eigen::Ref<const RowMatrixXf>& b);

  int rows() const { return rows_; }
  int cols() const { return cols_; }
  // (rows, 3*cols) and (rows, cols) copies of the statistics.
  RowMatrixXf mean() const;
  RowMatrixXf sigma() const;
  RowMatrixXf a() const;
  RowMatrixXf b() const;

  // Per-pixel record read by the window test (at random) and the per-pixel paths: 8 floats,
  // aligned so that one record is one read of one cache line (36 bytes with 1 / sum u_c^2
  // straddled two lines in half the pixels; that term is recomputed from u instead, exactly
  // as set_pixel did, as the vectorised kernel does).
  struct alignas(32) Pixel {
    float u[3];   // mu_c / s_c
    float w[3];   // 1 / s_c
    float inv_a;  // 1 / a_i
    float inv_b;  // 1 / b_i
  };
  const PixelTable<Pixel>& pixels() const { return px_; }
  // The same terms in blocks of 4 pixels of one row, field by field (u0 u1 u2 w0 w1 w2 inv_a
  // inv_b, 4 lanes each: 128 bytes), for the vectorised foreground kernel: one stream in
  // memory, 4 pixels per SSE instruction (1 / sum u_c^2 recomputed, as for Pixel: 32 bytes
  // per pixel). Rows are padded to whole blocks with pixels that are never foreground.
  static constexpr int kLanes = 4, kFields = 8;
  int blocks_per_row() const { return (cols_ + kLanes - 1) / kLanes; }
  const float* block(int row, int b) const {
    return blocks_.data() +
           (static_cast<std::size_t>(row) * static_cast<std::size_t>(blocks_per_row()) +
            static_cast<std::size_t>(b)) *
               (kLanes * kFields);
  }
  // Mean colour of pixel i (3 floats).
  const float* mean_of(std::size_t i) const { return mean_.data() + 3 * i; }
  // Set pixel i (row-major index) from its mean mu, spread s (already floored) and RMS
  // distortions a, b.
  void set_pixel(std::size_t i, const float mu[3], const float s[3], float a, float b);

 private:
  int rows_ = 0, cols_ = 0;
  PixelTable<Pixel> px_;
  PixelTable<float> blocks_;  // see block()
  std::vector<float> mean_;   // 3 per pixel, E_i exactly as fitted (for saving)
};

// Result of fitting: statistics plus the histograms of the normalised distortions over the
// training frames, from which thresholds are chosen for a detection rate.
struct BackgroundFit {
  BackgroundStats stats;
  std::vector<std::int64_t> alpha_hist;  // bins over [-alpha_range, alpha_range]
  std::vector<std::int64_t> cd_hist;     // bins over [0, cd_range]
  float alpha_range = 0.0f, cd_range = 0.0f;
};

// Fit from n_frames background frames stacked vertically: frames has n_frames*rows rows and
// 3*cols columns. Two passes (Horprasert Sec. 4.1): mean and spread per channel, then the RMS
// of the brightness and chromaticity distortions per pixel, then the histograms.
BackgroundFit fit_background(const Eigen::Ref<const ImageU8>& frames, int n_frames,
                             const BackgroundFitOptions& options = {});

// Thresholds such that a share `detection_rate` of the training samples lies inside the
// background region: CD^ below tau_cd, alpha^ between tau_alpha2 and tau_alpha1 (two-sided,
// equal tails). Other fields keep their values from `base`.
Thresholds thresholds_for_rate(const BackgroundFit& fit, double detection_rate,
                               const Thresholds& base = {});

// Neighbourhood chromaticity test (our extension of Horprasert et al., for Sec. 4): a pixel
// the per-pixel rule calls shadow or highlight is foreground after all when the chromaticity
// distortion of the mean colour of its (2 radius + 1)^2 neighbourhood exceeds `tau_cd`
// (normalised by the statistics `stats` of box-filtered background frames). Averaging n
// pixels divides the sensor noise by sqrt(n), while a surface whose colour differs slightly
// but consistently from the background's (skin over a brown floor, grey cloth over a grey
// wall) keeps its distortion: such pixels are darker than the background and, one by one,
// look like shadow. A true shadow keeps the background's chromaticity, so its mean colour
// does too. Candidates for the test are the pixels whose distortions leave the background
// region of the per-pixel thresholds scaled by `candidate` (tau_cd, tau_alpha1, tau_alpha2;
// 1: shadow and highlight pixels only): others stay background, which keeps the test cheap
// and the mask from growing by `radius` all around the person.
// The mask grows from the foreground into the candidates that pass (see grow_candidates).
struct ChromaWindow {
  int radius = 1;
  float tau_cd = 0.0f;
  // Studio, 6 cameras, colour, max_misses 0: walk MPJPE 30.8 mm at 0.5, 28.9 at 0.35, 28.6 at
  // 0.25 (silhouettes: 26.0); segmentation 1.7, 2.1, 2.6 ms per camera (1 thread, loaded).
  float candidate = 0.35f;
  int reach = 8;          // pixels: candidates join only if 4-connected to foreground within this
  BackgroundStats stats;  // fitted to box_filter(background frames, radius)
};

// Box filter of an interleaved colour frame (rows, 3*cols) into `out` (same shape): every
// channel of every pixel becomes the rounded mean, (sum + n/2) / n, of the n = (2 radius +
// 1)^2 pixels around it, the frame's edge replicated. The window test computes exactly this
// mean for the pixels it looks at, so a model fitted to filtered frames matches it.
void box_filter(const Eigen::Ref<const ImageU8>& frame, int radius, Eigen::Ref<ImageU8> out);

// Normalised distortions alpha^ = (alpha - 1) / a_i and CD^ = CD / b_i of every pixel
// (Horprasert Eqs. 3-6), written into (rows, cols) arrays.
void normalized_distortions(const BackgroundStats& stats, const Eigen::Ref<const ImageU8>& frame,
                            Eigen::Ref<RowMatrixXf> alpha_hat, Eigen::Ref<RowMatrixXf> cd_hat);

// Class of every pixel (PixelClass values) into a (rows, cols) image. With a `window`
// (same size as stats), candidates (see ChromaWindow) that fail its test become Foreground.
void classify(const BackgroundStats& stats, const Thresholds& thresholds,
              const Eigen::Ref<const ImageU8>& frame, Eigen::Ref<ImageU8> classes,
              const ChromaWindow* window = nullptr);

// Foreground mask: `on` where the class is Foreground, 0 elsewhere.
void foreground_mask(const BackgroundStats& stats, const Thresholds& thresholds,
                     const Eigen::Ref<const ImageU8>& frame, Eigen::Ref<ImageU8> mask,
                     std::uint8_t on = 255, const ChromaWindow* window = nullptr);

// Whether the foreground kernel uses its AVX2 version (default: when the CPU has AVX2; the
// SSE2 version otherwise). set_foreground_avx2 asks for it (granted only if the CPU has it)
// and returns the setting now in force; the two give the same masks (tests compare them).
bool foreground_avx2();
bool set_foreground_avx2(bool enable);

// Whether the window test sums 3x3 neighbourhoods inside the frame with its unrolled loop
// (default) or with the general one that clamps at the edge; the same masks (tests compare).
bool window_fast();
bool set_window_fast(bool enable);

// A rectangle of a mask: rows [r0, r1), columns [c0, c1); empty when r1 <= r0 or c1 <= c0.
struct MaskBox {
  int r0 = 0, r1 = 0, c0 = 0, c1 = 0;
  bool empty() const { return r1 <= r0 || c1 <= c0; }
};

// Buffers of segment_views kept from one frame to the next (nothing is allocated per frame
// once they have grown to the cameras' sizes), and what the last call found per camera.
struct SegmentWorkspace {
  std::vector<CleanupWorkspace> cameras;
  std::vector<MaskBox> boxes;  // per camera: bounding box of the last mask (empty: none)
  std::vector<long> areas;     // per camera: foreground pixels of the last mask
  std::vector<MaskBox> rois;   // per camera: the region the last call segmented
  std::vector<std::array<int, 2>> box_sizes;        // per camera: (rows, cols) the box refers to
  std::atomic<int> roi_fallbacks{0};                // cameras of the last call redone in full
  std::vector<std::vector<int>> stacks;             // per camera: the window test's region growing
  std::vector<int> first_block;                     // first row block of each camera (+ end)
  std::unique_ptr<std::atomic<int>[]> blocks_left;  // per camera, during the loop
  std::size_t n_counters = 0;
  std::mutex in_use;  // held by the call using the buffers (callers may share a workspace)
};

// Silhouettes of N cameras in one call (Sec. 4): the foreground of each frame, then (unless
// `cleanup` is null) the clean-up of mask_cleanup.hpp, into `masks` (255 = person), in one
// parallel loop over blocks of rows of all cameras; a camera is cleaned by the thread that
// finishes its last block. `windows` is empty or holds one ChromaWindow (or null) per camera.
// Sizes are checked first; std::invalid_argument names the camera.
//
// Region of interest (`roi_margin` > 0): a camera whose previous mask in this workspace had
// a bounding box is segmented only inside that box grown by `roi_margin` pixels (columns
// widened to multiples of 16); the rest of its mask is 0. When the new mask comes within
// open_radius + close_radius + 2 pixels of a side of the region that is not the image's edge
// (the person moved out of it), or holds less than half the previous mask's pixels (moved
// beyond it), the camera is segmented again over the whole frame in the same call (counted
// in workspace.roi_fallbacks). Away from the region's edge every step is
// local or follows connected foreground, so the person's mask is the whole-frame one; what
// lies entirely outside the region (a second person entering) is not seen: the caller runs
// whole frames (roi_margin 0) whenever that matters. Cameras without a previous box, or
// whose size changed, are segmented in full.
void segment_views(const std::vector<const BackgroundStats*>& stats,
                   const std::vector<Thresholds>& thresholds,
                   const std::vector<Eigen::Map<const ImageU8>>& frames,
                   std::vector<Eigen::Map<ImageU8>>& masks, const CleanupOptions* cleanup,
                   SegmentWorkspace& workspace,
                   const std::vector<const ChromaWindow*>& windows = {}, int roi_margin = 0);

}  // namespace voxmocap
