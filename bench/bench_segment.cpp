// Horprasert segmentation kernels on a 640x480 colour frame (voxmocap_bench segment).
#include <algorithm>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "bench.hpp"
#include "voxmocap/parallel.hpp"
#include "voxmocap/segment.hpp"

namespace {

constexpr int kRows = 480, kCols = 640, kFrames = 30;

struct Scene {
  voxmocap::ImageU8 background_frames;  // kFrames*kRows x 3*kCols
  voxmocap::ImageU8 frame;              // kRows x 3*kCols, a block of "person" and of shadow
  Scene() : background_frames(kFrames * kRows, 3 * kCols), frame(kRows, 3 * kCols) {
    std::mt19937 rng(1);
    std::normal_distribution<float> noise(0.0f, 2.5f);
    voxmocap::ImageU8 base(kRows, 3 * kCols);
    std::uniform_int_distribution<int> level(30, 200);
    for (Eigen::Index i = 0; i < base.size(); ++i)
      base.data()[i] = static_cast<std::uint8_t>(level(rng));
    auto noisy = [&](float v) {
      return static_cast<std::uint8_t>(std::clamp(v + noise(rng), 0.0f, 255.0f));
    };
    for (int k = 0; k < kFrames; ++k)
      for (int r = 0; r < kRows; ++r)
        for (int c = 0; c < 3 * kCols; ++c) background_frames(k * kRows + r, c) = noisy(base(r, c));
    for (int r = 0; r < kRows; ++r)
      for (int c = 0; c < 3 * kCols; ++c) {
        float v = base(r, c);
        if (r > 100 && r < 400 && c > 3 * 250 && c < 3 * 400)
          v = (c % 3 == 2) ? 170.0f : 40.0f;                    // person
        if (r > 400 && c > 3 * 300 && c < 3 * 500) v *= 0.55f;  // shadow
        // Skin-like strip beside the person: darker than the background and slightly off its
        // chromaticity, shadow pixel by pixel (the window test's candidates).
        if (r > 100 && r < 400 && c >= 3 * 400 && c < 3 * 440) v = v * 0.7f + (c % 3 == 0 ? 6 : 0);
        frame(r, c) = noisy(v);
      }
  }
};

const Scene& scene() {
  static Scene s;
  return s;
}

constexpr int kCams = 6;

// The same frame seen by six cameras and a mask for each, as segment_views takes them (the
// maps point into `out`, so the struct is not copied).
struct SixViews {
  std::vector<voxmocap::ImageU8> out;
  std::vector<Eigen::Map<const voxmocap::ImageU8>> frames;
  std::vector<Eigen::Map<voxmocap::ImageU8>> masks;
  explicit SixViews(const voxmocap::ImageU8& frame) : out(kCams, voxmocap::ImageU8(kRows, kCols)) {
    for (int k = 0; k < kCams; ++k) {
      frames.emplace_back(frame.data(), kRows, 3 * kCols);
      masks.emplace_back(out[static_cast<std::size_t>(k)].data(), kRows, kCols);
    }
  }
  SixViews(const SixViews&) = delete;
  SixViews& operator=(const SixViews&) = delete;
};

}  // namespace

VOXMOCAP_BENCH("segment/fit 30 frames 640x480") {
  const auto& s = scene();
  voxmocap::bench::report(
      "segment/fit 30 frames 640x480",
      voxmocap::bench::median_us([&] { voxmocap::fit_background(s.background_frames, kFrames); }, 5,
                                 1));
}

VOXMOCAP_BENCH("segment/classify 640x480") {
  const auto& s = scene();
  const auto fit = voxmocap::fit_background(s.background_frames, kFrames);
  const auto t = voxmocap::thresholds_for_rate(fit, 0.999);
  voxmocap::ImageU8 classes(kRows, kCols);
  for (int threads : {1, 2}) {
    voxmocap::set_num_threads(threads);
    const double us =
        voxmocap::bench::median_us([&] { voxmocap::classify(fit.stats, t, s.frame, classes); });
    voxmocap::bench::report("segment/classify 640x480, threads=" + std::to_string(threads), us);
  }
  voxmocap::set_num_threads(0);
}

VOXMOCAP_BENCH("segment/foreground_mask 640x480") {
  const auto& s = scene();
  const auto fit = voxmocap::fit_background(s.background_frames, kFrames);
  const auto t = voxmocap::thresholds_for_rate(fit, 0.999);
  voxmocap::ImageU8 mask(kRows, kCols);
  for (int threads : {1, 2}) {
    voxmocap::set_num_threads(threads);
    const double us =
        voxmocap::bench::median_us([&] { voxmocap::foreground_mask(fit.stats, t, s.frame, mask); });
    voxmocap::bench::report("segment/foreground_mask 640x480, threads=" + std::to_string(threads),
                            us);
  }
  voxmocap::set_num_threads(0);
}

// Six cameras in one call, as the Tracker segments a frame: the per-pixel classifier (the
// previous path's kernel) for reference, the raw foreground, and foreground + clean-up.
VOXMOCAP_BENCH("segment/views 6 cameras 640x480") {
  const auto& s = scene();
  const auto fit = voxmocap::fit_background(s.background_frames, kFrames);
  const auto t = voxmocap::thresholds_for_rate(fit, 0.999);
  std::vector<const voxmocap::BackgroundStats*> stats(kCams, &fit.stats);
  std::vector<voxmocap::Thresholds> th(kCams, t);
  SixViews views(s.frame);
  auto& frames = views.frames;
  auto& masks = views.masks;
  voxmocap::SegmentWorkspace ws;
  const voxmocap::CleanupOptions cleanup;
  voxmocap::ImageU8 classes(kRows, kCols);
  for (int threads : {1, 2}) {
    voxmocap::set_num_threads(threads);
    const std::string n = ", threads=" + std::to_string(threads);
    voxmocap::bench::report("segment/views 6 cams, classify one by one" + n,
                            voxmocap::bench::median_us(
                                [&] {
                                  for (int k = 0; k < kCams; ++k)
                                    voxmocap::classify(fit.stats, t, s.frame, classes);
                                },
                                30));
    voxmocap::bench::report(
        "segment/views 6 cams, raw foreground" + n,
        voxmocap::bench::median_us(
            [&] { voxmocap::segment_views(stats, th, frames, masks, nullptr, ws); }, 30));
    voxmocap::bench::report(
        "segment/views 6 cams, foreground + clean-up" + n,
        voxmocap::bench::median_us(
            [&] { voxmocap::segment_views(stats, th, frames, masks, &cleanup, ws); }, 30));
  }
  voxmocap::set_num_threads(0);
}

// The neighbourhood chromaticity test (ChromaWindow, radius 1, default candidates and reach)
// against the per-pixel rule alone, one camera and six in one call, raw foreground.
VOXMOCAP_BENCH("segment/window 640x480") {
  const auto& s = scene();
  const auto fit = voxmocap::fit_background(s.background_frames, kFrames);
  const auto t = voxmocap::thresholds_for_rate(fit, 0.999);
  voxmocap::ImageU8 filtered(kFrames * kRows, 3 * kCols);
  for (int k = 0; k < kFrames; ++k) {
    voxmocap::ImageU8 out(kRows, 3 * kCols);
    voxmocap::box_filter(s.background_frames.middleRows(k * kRows, kRows), 1, out);
    filtered.middleRows(k * kRows, kRows) = out;
  }
  voxmocap::BackgroundFitOptions o;
  o.sigma_min = std::max(0.5f, o.sigma_min / 3);
  const auto wfit = voxmocap::fit_background(filtered, kFrames, o);
  voxmocap::ChromaWindow window;
  window.radius = 1;
  window.tau_cd = voxmocap::thresholds_for_rate(wfit, 0.999).tau_cd;
  window.stats = wfit.stats;
  std::vector<const voxmocap::BackgroundStats*> stats(kCams, &fit.stats);
  std::vector<voxmocap::Thresholds> th(kCams, t);
  SixViews views(s.frame);
  auto& frames = views.frames;
  auto& masks = views.masks;
  const std::vector<const voxmocap::ChromaWindow*> none(kCams, nullptr), with(kCams, &window);
  voxmocap::SegmentWorkspace ws;
  voxmocap::ImageU8 mask(kRows, kCols);
  for (int threads : {1, 2}) {
    voxmocap::set_num_threads(threads);
    const std::string n = ", threads=" + std::to_string(threads);
    for (const voxmocap::ChromaWindow* w : {static_cast<const voxmocap::ChromaWindow*>(nullptr),
                                            static_cast<const voxmocap::ChromaWindow*>(&window)}) {
      const std::string what = w ? "window 1" : "no window";
      voxmocap::bench::report(
          "segment/window 1 cam, " + what + n,
          voxmocap::bench::median_us(
              [&] { voxmocap::foreground_mask(fit.stats, t, s.frame, mask, 255, w); }, 30));
      voxmocap::bench::report("segment/window 6 cams raw, " + what + n,
                              voxmocap::bench::median_us(
                                  [&] {
                                    voxmocap::segment_views(stats, th, frames, masks, nullptr, ws,
                                                            w ? with : none);
                                  },
                                  30));
    }
  }
  voxmocap::set_num_threads(0);
}
