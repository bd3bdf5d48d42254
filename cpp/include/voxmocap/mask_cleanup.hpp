// Clean-up of a raw foreground mask (the C++ twin of voxmocap.segment.Cleanup): opening,
// closing with OpenCV's elliptic structuring element, removal of small 8-connected blobs and
// filling of small 4-connected holes. Segmentation step of Mikić et al. Sec. 4.
//
// Masks are 0 / 255 uint8 images. The results equal those of the OpenCV implementation
// (cv2.morphologyEx with the default border, connected components, see tests/test_segment.py);
// components are found as runs of pixels, so the cost follows the number of runs, not pixels.
#pragma once

#include <cstdint>
#include <utility>
#include <vector>

#include "voxmocap/types.hpp"

namespace voxmocap {

struct CleanupOptions {
  int open_radius = 1;       // opening (erode, dilate) radius in pixels; 0 skips it
  int close_radius = 1;      // closing (dilate, erode) radius in pixels; 0 skips it
  int min_area = 100;        // 8-connected blobs with fewer pixels are removed
  int keep_largest = 0;      // > 0: keep only this many largest blobs (ties: first in raster order)
  long max_hole_area = 500;  // holes up to this many pixels are filled; < 0: fill every hole
};

// OpenCV's MORPH_ELLIPSE element of size (2r+1)^2 as (2r+1) rows of [begin, end) columns,
// exactly as cv::getStructuringElement builds it.
std::vector<std::pair<int, int>> ellipse_rows(int radius);

// Reusable buffers of one mask size (the per-frame work allocates nothing once warm).
class CleanupWorkspace {
 public:
  struct Run {
    int row, begin, end;  // [begin, end) columns of one row
  };

 private:
  friend void clean_mask(const CleanupOptions&, Eigen::Ref<ImageU8>, CleanupWorkspace&, bool);
  std::vector<std::uint8_t> tmp_;                          // one mask, between morphology passes
  std::vector<Run> fg_, bg_;                               // foreground runs; background runs
  std::vector<int> fg_row_, bg_row_;                       // first run of each row (+ end)
  std::vector<int> parent_;                                // union-find over runs
  std::vector<long> area_;                                 // pixels per component root
  std::vector<std::uint8_t> flag_;                         // per root: removed / touches the edge
  std::vector<int> roots_;                                 // kept roots (keep_largest)
  std::vector<std::pair<int, int>> element_;               // (dy, dx) of the structuring element
  std::vector<std::pair<const std::uint8_t*, int>> taps_;  // morphology: rows of one output row
};

// Throws std::invalid_argument unless radii, min_area and keep_largest are >= 0.
void check_cleanup_options(const CleanupOptions& options);

// Clean `mask` in place: on input any nonzero pixel is foreground (`binary`: the mask holds
// only 0 and 255 already, which saves a pass), on output 255 = person, 0 elsewhere.
// Throws std::invalid_argument for bad options or an empty mask.
void clean_mask(const CleanupOptions& options, Eigen::Ref<ImageU8> mask,
                CleanupWorkspace& workspace, bool binary = false);

}  // namespace voxmocap
