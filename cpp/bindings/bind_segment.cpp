// Bindings of the Horprasert background subtraction (cpp/include/voxmocap/segment.hpp).
// Colour frames cross as C-ordered (H, W, 3) uint8 arrays viewed as (H, 3W) images; the
// per-frame kernels run with the GIL released.
#include <optional>
#include <sstream>
#include <string>

#include "common.hpp"
#include "voxmocap/segment.hpp"

namespace voxmocap::bindings {

namespace {

using FrameArray = py::array_t<std::uint8_t, py::array::c_style>;

std::string shape_of(const py::array& a) {
  std::string s = "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s += (k ? ", " : "") + std::to_string(a.shape(k));
  return s + (a.ndim() == 1 ? ",)" : ")");
}

// A (lead..., H, W, 3) uint8 array as C-contiguous (a copy only when the layout requires one).
FrameArray as_frames(const py::array& a, const char* what, int lead_dims) {
  const int ndim = 3 + lead_dims;
  if (!a.dtype().is(py::dtype::of<std::uint8_t>()))
    throw py::value_error(std::string(what) + ": expected dtype uint8, got " +
                          py::str(static_cast<py::object>(a.dtype())).cast<std::string>());
  if (a.ndim() != ndim || a.shape(ndim - 1) != 3)
    throw py::value_error(std::string(what) + ": expected shape " +
                          (lead_dims ? "(K, H, W, 3)" : "(H, W, 3)") + ", got " + shape_of(a));
  for (int k = 0; k < ndim; ++k)
    if (a.shape(k) == 0)
      throw py::value_error(std::string(what) + ": empty array of shape " + shape_of(a));
  return FrameArray::ensure(a);
}

Eigen::Map<const ImageU8> frame_view(const FrameArray& f, Eigen::Index rows) {
  return {f.data(), rows, static_cast<Eigen::Index>(f.size() / rows)};
}

py::array_t<float> interleaved(const RowMatrixXf& m, int rows, int cols) {
  py::array_t<float> out({rows, cols, 3});
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

py::array_t<float> plain(const RowMatrixXf& m) {
  py::array_t<float> out({m.rows(), m.cols()});
  std::copy(m.data(), m.data() + m.size(), out.mutable_data());
  return out;
}

RowMatrixXf float_matrix(const py::array& a, const char* what, int ndim) {
  auto f = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  if (!f || f.ndim() != ndim || (ndim == 3 && f.shape(2) != 3))
    throw py::value_error(std::string(what) + ": expected shape " +
                          (ndim == 3 ? "(H, W, 3)" : "(H, W)") + ", got " + shape_of(a));
  const Eigen::Index rows = f.shape(0), cols = f.size() / std::max<py::ssize_t>(f.shape(0), 1);
  return Eigen::Map<const RowMatrixXf>(f.data(), rows, cols);
}

using MaskArray = py::array_t<std::uint8_t, py::array::c_style>;

// The k-th element of a sequence argument as T, or a ValueError naming it.
template <typename T>
T& element(const py::sequence& seq, std::size_t k, const char* what, const char* type) {
  try {
    return seq[k].cast<T&>();
  } catch (const py::cast_error&) {
    throw py::value_error(
        std::string(what) + "[" + std::to_string(k) + "]: expected " + type + ", got " +
        py::str(py::type::handle_of(seq[k]).attr("__name__")).cast<std::string>());
  }
}

// A writable, C-contiguous (rows, cols) uint8 array to write a mask into.
MaskArray out_mask(const py::object& o, std::size_t k, int rows, int cols) {
  const std::string what = "out[" + std::to_string(k) + "]";
  if (!py::isinstance<py::array>(o))
    throw py::value_error(what + ": expected a numpy array, got " +
                          py::str(py::type::handle_of(o).attr("__name__")).cast<std::string>());
  auto a = o.cast<py::array>();
  if (!a.dtype().is(py::dtype::of<std::uint8_t>()) || a.ndim() != 2 || a.shape(0) != rows ||
      a.shape(1) != cols)
    throw py::value_error(what + ": expected a (" + std::to_string(rows) + ", " +
                          std::to_string(cols) + ") uint8 array, got " + shape_of(a) + " " +
                          py::str(static_cast<py::object>(a.dtype())).cast<std::string>());
  if (!(a.flags() & py::array::c_style) || !a.writeable())
    throw py::value_error(what + ": expected a writable C-contiguous array");
  return a.cast<MaskArray>();
}

void check_frame_size(const BackgroundStats& s, const FrameArray& f, const char* what) {
  if (f.shape(0) != s.rows() || f.shape(1) != s.cols())
    throw py::value_error(std::string(what) + ": expected shape (" + std::to_string(s.rows()) +
                          ", " + std::to_string(s.cols()) + ", 3) like the background, got " +
                          shape_of(f));
}

}  // namespace

void bind_segment(py::module_& m) {
  py::class_<CleanupOptions>(m, "CleanupOptions",
                             "Mask clean-up parameters (see voxmocap.segment.Cleanup), pixels.")
      .def(py::init([](int open_radius, int close_radius, int min_area, int keep_largest,
                       long max_hole_area) {
             CleanupOptions o{open_radius, close_radius, min_area, keep_largest, max_hole_area};
             if (open_radius < 0 || close_radius < 0 || min_area < 0 || keep_largest < 0)
               throw py::value_error(
                   "CleanupOptions: open_radius, close_radius, min_area and keep_largest must "
                   "be >= 0");
             return o;
           }),
           py::arg("open_radius") = CleanupOptions{}.open_radius,
           py::arg("close_radius") = CleanupOptions{}.close_radius,
           py::arg("min_area") = CleanupOptions{}.min_area,
           py::arg("keep_largest") = CleanupOptions{}.keep_largest,
           py::arg("max_hole_area") = CleanupOptions{}.max_hole_area,
           "max_hole_area < 0 fills every hole, 0 none.")
      .def_readonly("open_radius", &CleanupOptions::open_radius)
      .def_readonly("close_radius", &CleanupOptions::close_radius)
      .def_readonly("min_area", &CleanupOptions::min_area)
      .def_readonly("keep_largest", &CleanupOptions::keep_largest)
      .def_readonly("max_hole_area", &CleanupOptions::max_hole_area);

  py::class_<SegmentWorkspace>(
      m, "SegmentWorkspace",
      "Reusable clean-up buffers, one per camera (pass the same one every frame), and what "
      "the last segment_views call found.")
      .def(py::init<>())
      .def_property_readonly(
          "boxes",
          [](const SegmentWorkspace& ws) {
            py::list out;
            for (const auto& b : ws.boxes)
              out.append(b.empty() ? py::object(py::none())
                                   : py::make_tuple(b.r0, b.r1, b.c0, b.c1));
            return out;
          },
          "Per camera of the last call: (r0, r1, c0, c1) half-open bounding box of its mask, or "
          "None when the mask is empty.")
      .def_property_readonly(
          "rois",
          [](const SegmentWorkspace& ws) {
            py::list out;
            for (const auto& b : ws.rois) out.append(py::make_tuple(b.r0, b.r1, b.c0, b.c1));
            return out;
          },
          "Per camera of the last call: (r0, r1, c0, c1) the region it segmented (the whole "
          "frame unless roi_margin > 0 found a previous box).")
      .def_property_readonly(
          "roi_fallbacks", [](const SegmentWorkspace& ws) { return ws.roi_fallbacks.load(); },
          "Cameras of the last call whose mask reached the edge of their region and were "
          "segmented again over the whole frame.");

  m.def(
      "_foreground_avx2",
      [](std::optional<bool> enable) {
        return enable ? set_foreground_avx2(*enable) : foreground_avx2();
      },
      py::arg("enable") = py::none(),
      "Whether the foreground kernel uses AVX2 (enable=True/False asks for it; True is granted "
      "only on a CPU with AVX2). For tests and benchmarks: both give the same masks.");

  m.def(
      "_window_fast",
      [](std::optional<bool> enable) { return enable ? set_window_fast(*enable) : window_fast(); },
      py::arg("enable") = py::none(),
      "Whether the window test uses its unrolled 3x3 sums (enable=True/False sets it). For "
      "tests and benchmarks: both give the same masks.");

  m.def("ellipse_rows", &ellipse_rows, py::arg("radius"),
        "[begin, end) columns of each row of OpenCV's (2r+1)^2 elliptic structuring element.");

  m.def(
      "clean_mask",
      [](const py::array& mask, const CleanupOptions& o) {
        auto in = py::array_t<std::uint8_t, py::array::c_style>::ensure(mask);
        if (!in || !mask.dtype().is(py::dtype::of<std::uint8_t>()) || in.ndim() != 2 ||
            in.size() == 0)
          throw py::value_error("mask: expected a non-empty (H, W) uint8 array, got " +
                                shape_of(mask) + " " +
                                py::str(static_cast<py::object>(mask.dtype())).cast<std::string>());
        const int rows = static_cast<int>(in.shape(0)), cols = static_cast<int>(in.shape(1));
        MaskArray out({rows, cols});
        std::copy(in.data(), in.data() + in.size(), out.mutable_data());
        Eigen::Map<ImageU8> view(out.mutable_data(), rows, cols);
        {
          py::gil_scoped_release release;
          CleanupWorkspace ws;
          clean_mask(o, view, ws);
        }
        return out;
      },
      py::arg("mask"), py::arg("options"),
      "Cleaned copy of an (H, W) uint8 mask (nonzero = person): 255 = person, 0 elsewhere.");

  m.def(
      "segment_views",
      [](const py::sequence& stats, const py::sequence& thresholds, const py::sequence& frames,
         const py::object& out, const CleanupOptions* cleanup, SegmentWorkspace* workspace,
         const py::object& windows, int roi_margin) {
        if (roi_margin < 0)
          throw py::value_error("roi_margin: expected >= 0 pixels, got " +
                                std::to_string(roi_margin));
        if (roi_margin > 0 && workspace == nullptr)
          throw py::value_error(
              "roi_margin: needs a workspace (the previous frame's masks are kept in it)");
        const std::size_t n = stats.size();
        if (thresholds.size() != n || frames.size() != n)
          throw py::value_error(
              "segment_views: expected one model, thresholds and frame per "
              "camera, got " +
              std::to_string(n) + ", " + std::to_string(thresholds.size()) + ", " +
              std::to_string(frames.size()));
        py::sequence outs;
        if (!out.is_none()) {
          outs = out.cast<py::sequence>();
          if (outs.size() != n)
            throw py::value_error("out: expected " + std::to_string(n) + " masks, got " +
                                  std::to_string(outs.size()));
        }
        std::vector<const ChromaWindow*> w;
        if (!windows.is_none()) {
          const auto ws = windows.cast<py::sequence>();
          if (ws.size() != n)
            throw py::value_error("windows: expected " + std::to_string(n) +
                                  " (one per camera, None for none), got " +
                                  std::to_string(ws.size()));
          for (std::size_t k = 0; k < n; ++k)
            w.push_back(ws[k].is_none()
                            ? nullptr
                            : &element<ChromaWindow>(ws, k, "windows", "ChromaWindow or None"));
        }
        std::vector<const BackgroundStats*> s;
        std::vector<Thresholds> t;
        std::vector<FrameArray> keep;  // owns any contiguous copies while the core runs
        std::vector<Eigen::Map<const ImageU8>> f;
        std::vector<MaskArray> masks;
        std::vector<Eigen::Map<ImageU8>> m_views;
        for (std::size_t k = 0; k < n; ++k) {
          const auto& sk = element<BackgroundStats>(stats, k, "stats", "BackgroundStats");
          s.push_back(&sk);
          t.push_back(element<Thresholds>(thresholds, k, "thresholds", "Thresholds"));
          const std::string what = "frames[" + std::to_string(k) + "]";
          keep.push_back(as_frames(frames[k].cast<py::array>(), what.c_str(), 0));
          check_frame_size(sk, keep.back(), what.c_str());
          f.emplace_back(frame_view(keep.back(), sk.rows()));
          masks.push_back(out.is_none() ? MaskArray({sk.rows(), sk.cols()})
                                        : out_mask(outs[k], k, sk.rows(), sk.cols()));
          m_views.emplace_back(masks.back().mutable_data(), sk.rows(), sk.cols());
        }
        {
          py::gil_scoped_release release;
          // A workspace busy in another thread's call: this call uses buffers of its own.
          std::unique_lock<std::mutex> lock;
          if (workspace) lock = std::unique_lock<std::mutex>(workspace->in_use, std::try_to_lock);
          SegmentWorkspace local;
          // Another thread's workspace holds its own previous masks: whole frames here.
          segment_views(s, t, f, m_views, cleanup, lock.owns_lock() ? *workspace : local, w,
                        lock.owns_lock() ? roi_margin : 0);
        }
        py::list result;
        for (auto& a : masks) result.append(a);
        return result;
      },
      py::arg("stats"), py::arg("thresholds"), py::arg("frames"), py::arg("out") = py::none(),
      py::arg("cleanup") = py::none(), py::arg("workspace") = py::none(),
      py::arg("windows") = py::none(), py::arg("roi_margin") = 0,
      "Silhouettes of N cameras in one call: list of (H, W) uint8 masks (255 = person), written "
      "into `out` (list of (H, W) uint8 C-contiguous arrays) when given; `cleanup` None gives "
      "the raw Horprasert foreground; `windows`: one ChromaWindow (or None) per camera. "
      "roi_margin > 0 (pixels, needs `workspace`): each camera only inside the bounding box of "
      "its previous mask in the workspace grown by the margin, the whole frame again when the "
      "mask reaches the region's edge (see SegmentWorkspace.roi_fallbacks).");

  py::enum_<PixelClass>(m, "PixelClass", "Horprasert pixel classes as stored in a class image.")
      .value("BACKGROUND", PixelClass::Background)
      .value("FOREGROUND", PixelClass::Foreground)
      .value("SHADOW", PixelClass::Shadow)
      .value("HIGHLIGHT", PixelClass::Highlight);

  py::class_<Thresholds>(
      m, "Thresholds",
      "Decision thresholds on the normalised distortions (Horprasert et al. 1999, Sec. 4.2).")
      .def(py::init([](float tau_cd, float tau_alpha1, float tau_alpha2, float tau_alpha_lo,
                       float alpha_min, float alpha_max) {
             return Thresholds{tau_cd, tau_alpha1, tau_alpha2, tau_alpha_lo, alpha_min, alpha_max};
           }),
           py::arg("tau_cd") = Thresholds{}.tau_cd, py::arg("tau_alpha1") = Thresholds{}.tau_alpha1,
           py::arg("tau_alpha2") = Thresholds{}.tau_alpha2,
           py::arg("tau_alpha_lo") = Thresholds{}.tau_alpha_lo,
           py::arg("alpha_min") = Thresholds{}.alpha_min,
           py::arg("alpha_max") = Thresholds{}.alpha_max)
      .def_readwrite("tau_cd", &Thresholds::tau_cd)
      .def_readwrite("tau_alpha1", &Thresholds::tau_alpha1)
      .def_readwrite("tau_alpha2", &Thresholds::tau_alpha2)
      .def_readwrite("tau_alpha_lo", &Thresholds::tau_alpha_lo)
      .def_readwrite("alpha_min", &Thresholds::alpha_min)
      .def_readwrite("alpha_max", &Thresholds::alpha_max)
      .def("__repr__", [](const Thresholds& t) {
        std::ostringstream s;
        s << "Thresholds(tau_cd=" << t.tau_cd << ", tau_alpha1=" << t.tau_alpha1
          << ", tau_alpha2=" << t.tau_alpha2 << ", tau_alpha_lo=" << t.tau_alpha_lo
          << ", alpha_min=" << t.alpha_min << ", alpha_max=" << t.alpha_max << ")";
        return s.str();
      });

  py::class_<BackgroundStats>(
      m, "BackgroundStats",
      "Per-pixel background statistics of Horprasert et al. (mean, spread, a_i, b_i).")
      .def(
          py::init([](const py::array& mean, const py::array& sigma, const py::array& a,
                      const py::array& b) {
            return BackgroundStats(float_matrix(mean, "mean", 3), float_matrix(sigma, "sigma", 3),
                                   float_matrix(a, "a", 2), float_matrix(b, "b", 2));
          }),
          py::arg("mean"), py::arg("sigma"), py::arg("a"), py::arg("b"),
          "From stored statistics: mean, sigma (H, W, 3) float32 grey levels; a, b (H, W) float32.")
      .def_property_readonly(
          "shape", [](const BackgroundStats& s) { return py::make_tuple(s.rows(), s.cols()); })
      .def_property_readonly(
          "mean",
          [](const BackgroundStats& s) { return interleaved(s.mean(), s.rows(), s.cols()); })
      .def_property_readonly(
          "sigma",
          [](const BackgroundStats& s) { return interleaved(s.sigma(), s.rows(), s.cols()); })
      .def_property_readonly("a", [](const BackgroundStats& s) { return plain(s.a()); })
      .def_property_readonly("b", [](const BackgroundStats& s) { return plain(s.b()); });

  py::class_<BackgroundFit>(m, "BackgroundFit",
                            "Statistics and distortion histograms fitted from background frames.")
      .def_readonly("stats", &BackgroundFit::stats)
      .def_property_readonly("alpha_hist",
                             [](const BackgroundFit& f) {
                               return py::array_t<std::int64_t>(f.alpha_hist.size(),
                                                                f.alpha_hist.data());
                             })
      .def_property_readonly("cd_hist",
                             [](const BackgroundFit& f) {
                               return py::array_t<std::int64_t>(f.cd_hist.size(), f.cd_hist.data());
                             })
      .def_readonly("alpha_range", &BackgroundFit::alpha_range)
      .def_readonly("cd_range", &BackgroundFit::cd_range)
      .def("thresholds", &thresholds_for_rate, py::arg("detection_rate"),
           py::arg("base") = Thresholds{},
           "Thresholds for which the share detection_rate of training samples is background.");

  py::class_<ChromaWindow>(
      m, "ChromaWindow",
      "Neighbourhood chromaticity test: candidate pixels (distortions beyond `candidate` times "
      "the per-pixel thresholds) whose (2r+1)^2 neighbourhood's mean colour is chromatically "
      "distorted beyond tau_cd (statistics of box-filtered background frames) are foreground.")
      .def(py::init([](const BackgroundStats& stats, int radius, float tau_cd, float candidate,
                       int reach) {
             if (radius < 1 || radius > 7)
               throw py::value_error("radius: expected 1..7, got " + std::to_string(radius));
             if (!(tau_cd >= 0.0f))
               throw py::value_error("tau_cd: expected >= 0, got " + std::to_string(tau_cd));
             if (!(candidate > 0.0f && candidate <= 1.0f))
               throw py::value_error("candidate: expected a share in (0, 1], got " +
                                     std::to_string(candidate));
             if (reach < 1)
               throw py::value_error("reach: expected >= 1 pixels, got " + std::to_string(reach));
             return ChromaWindow{radius, tau_cd, candidate, reach, stats};
           }),
           py::arg("stats"), py::arg("radius"), py::arg("tau_cd"),
           py::arg("candidate") = ChromaWindow{}.candidate, py::arg("reach") = ChromaWindow{}.reach)
      .def_readonly("radius", &ChromaWindow::radius)
      .def_readwrite("tau_cd", &ChromaWindow::tau_cd)
      .def_readonly("candidate", &ChromaWindow::candidate)
      .def_readonly("reach", &ChromaWindow::reach)
      .def_readonly("stats", &ChromaWindow::stats);

  m.def(
      "box_filter",
      [](const py::array& frames, int radius) {
        if (radius < 1 || radius > 7)
          throw py::value_error("radius: expected 1..7, got " + std::to_string(radius));
        const int lead = frames.ndim() == 4 ? 1 : 0;
        FrameArray f = as_frames(frames, "frames", lead);
        std::vector<py::ssize_t> shape(f.shape(), f.shape() + f.ndim());
        FrameArray out(shape);
        const py::ssize_t k = lead ? f.shape(0) : 1, h = f.shape(lead), w3 = 3 * f.shape(lead + 1);
        py::gil_scoped_release release;
        for (py::ssize_t i = 0; i < k; ++i) {
          Eigen::Map<const ImageU8> in(f.data() + i * h * w3, h, w3);
          Eigen::Map<ImageU8> o(out.mutable_data() + i * h * w3, h, w3);
          box_filter(in, radius, o);
        }
        return out;
      },
      py::arg("frames"), py::arg("radius"),
      "Box-filtered copy of (H, W, 3) or (K, H, W, 3) uint8 frames: each channel the rounded "
      "mean of the (2 radius + 1)^2 pixels around (edge replicated), as the window test uses.");

  m.def(
      "fit_background",
      [](const py::array& frames, float sigma_min, float a_min, float b_min, float alpha_range,
         float cd_range, int bins) {
        FrameArray f = as_frames(frames, "frames", 1);
        const int k = static_cast<int>(f.shape(0));
        if (k < 2)
          throw py::value_error("frames: need at least 2 background frames, got " +
                                std::to_string(k));
        BackgroundFitOptions o{sigma_min, a_min, b_min, alpha_range, cd_range, bins};
        const Eigen::Index rows = static_cast<Eigen::Index>(k) * f.shape(1);
        py::gil_scoped_release release;
        return fit_background(frame_view(f, rows), k, o);
      },
      py::arg("frames"), py::arg("sigma_min") = BackgroundFitOptions{}.sigma_min,
      py::arg("a_min") = BackgroundFitOptions{}.a_min,
      py::arg("b_min") = BackgroundFitOptions{}.b_min,
      py::arg("alpha_range") = BackgroundFitOptions{}.alpha_range,
      py::arg("cd_range") = BackgroundFitOptions{}.cd_range,
      py::arg("bins") = BackgroundFitOptions{}.bins,
      "Fit per-pixel statistics from (K, H, W, 3) uint8 background frames (K >= 2).");

  m.def(
      "classify_frame",
      [](const BackgroundStats& s, const Thresholds& t, const py::array& frame,
         const ChromaWindow* window) {
        FrameArray f = as_frames(frame, "frame", 0);
        check_frame_size(s, f, "frame");
        py::array_t<std::uint8_t> out({s.rows(), s.cols()});
        Eigen::Map<ImageU8> classes(out.mutable_data(), s.rows(), s.cols());
        {
          py::gil_scoped_release release;
          classify(s, t, frame_view(f, s.rows()), classes, window);
        }
        return out;
      },
      py::arg("stats"), py::arg("thresholds"), py::arg("frame"), py::arg("window") = py::none(),
      "(H, W) uint8 classes of an (H, W, 3) uint8 frame: 0 background, 1 foreground, 2 shadow, 3 "
      "highlight.");

  m.def(
      "foreground_mask",
      [](const BackgroundStats& s, const Thresholds& t, const py::array& frame, std::uint8_t on,
         const ChromaWindow* window) {
        FrameArray f = as_frames(frame, "frame", 0);
        check_frame_size(s, f, "frame");
        py::array_t<std::uint8_t> out({s.rows(), s.cols()});
        Eigen::Map<ImageU8> mask(out.mutable_data(), s.rows(), s.cols());
        {
          py::gil_scoped_release release;
          foreground_mask(s, t, frame_view(f, s.rows()), mask, on, window);
        }
        return out;
      },
      py::arg("stats"), py::arg("thresholds"), py::arg("frame"), py::arg("on") = 255,
      py::arg("window") = py::none(),
      "(H, W) uint8 mask, `on` where the frame is foreground, 0 elsewhere.");

  m.def(
      "normalized_distortions",
      [](const BackgroundStats& s, const py::array& frame) {
        FrameArray f = as_frames(frame, "frame", 0);
        check_frame_size(s, f, "frame");
        py::array_t<float> alpha({s.rows(), s.cols()}), cd({s.rows(), s.cols()});
        Eigen::Map<RowMatrixXf> a(alpha.mutable_data(), s.rows(), s.cols()),
            c(cd.mutable_data(), s.rows(), s.cols());
        {
          py::gil_scoped_release release;
          normalized_distortions(s, frame_view(f, s.rows()), a, c);
        }
        return py::make_tuple(alpha, cd);
      },
      py::arg("stats"), py::arg("frame"),
      "Normalised brightness and chromaticity distortions (alpha^, CD^), each (H, W) float32.");
}

}  // namespace voxmocap::bindings
