// Bindings of the Horprasert background subtraction (cpp/include/voxmocap/segment.hpp).
// Colour frames cross as C-ordered (H, W, 3) uint8 arrays viewed as (H, 3W) images; the
// per-frame kernels run with the GIL released.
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

void check_frame_size(const BackgroundStats& s, const FrameArray& f, const char* what) {
  if (f.shape(0) != s.rows() || f.shape(1) != s.cols())
    throw py::value_error(std::string(what) + ": expected shape (" + std::to_string(s.rows()) +
                          ", " + std::to_string(s.cols()) + ", 3) like the background, got " +
                          shape_of(f));
}

}  // namespace

void bind_segment(py::module_& m) {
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
      [](const BackgroundStats& s, const Thresholds& t, const py::array& frame) {
        FrameArray f = as_frames(frame, "frame", 0);
        check_frame_size(s, f, "frame");
        py::array_t<std::uint8_t> out({s.rows(), s.cols()});
        Eigen::Map<ImageU8> classes(out.mutable_data(), s.rows(), s.cols());
        {
          py::gil_scoped_release release;
          classify(s, t, frame_view(f, s.rows()), classes);
        }
        return out;
      },
      py::arg("stats"), py::arg("thresholds"), py::arg("frame"),
      "(H, W) uint8 classes of an (H, W, 3) uint8 frame: 0 background, 1 foreground, 2 shadow, 3 "
      "highlight.");

  m.def(
      "foreground_mask",
      [](const BackgroundStats& s, const Thresholds& t, const py::array& frame, std::uint8_t on) {
        FrameArray f = as_frames(frame, "frame", 0);
        check_frame_size(s, f, "frame");
        py::array_t<std::uint8_t> out({s.rows(), s.cols()});
        Eigen::Map<ImageU8> mask(out.mutable_data(), s.rows(), s.cols());
        {
          py::gil_scoped_release release;
          foreground_mask(s, t, frame_view(f, s.rows()), mask, on);
        }
        return out;
      },
      py::arg("stats"), py::arg("thresholds"), py::arg("frame"), py::arg("on") = 255,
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
