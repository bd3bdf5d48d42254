// voxmocap.Camera: OpenCV and Tsai cameras with the undistorted-sensor-plane lookup table.
#include <cstdint>

#include "array_args.hpp"
#include "common.hpp"
#include "voxmocap/camera.hpp"

namespace voxmocap::bindings {

namespace {

using Eigen::Map;

std::pair<int, int> size_arg(const py::handle& size, const std::string& name) {
  py::sequence s;
  try {
    s = py::reinterpret_borrow<py::sequence>(size);
    if (py::len(s) != 2) throw py::value_error("");
    return {s[0].cast<int>(), s[1].cast<int>()};
  } catch (const py::error_already_set&) {
  } catch (const py::cast_error&) {
  } catch (const py::value_error&) {
  }
  throw py::value_error("camera '" + name + "': size must be (width, height) integers");
}

// Map an (N, k_in) float64 array through `f(in_row_ptr, out_row_ptr)` into a new (N, 2) array.
template <typename F>
py::array_t<double> map_rows(const DoubleArray& in, F&& f) {
  const py::ssize_t n = in.shape(0);
  py::array_t<double> out({n, static_cast<py::ssize_t>(2)});
  {
    py::gil_scoped_release release;
    f(n, in.data(), out.mutable_data());
  }
  return out;
}

Camera make_opencv(const std::string& name, const py::handle& size, const py::handle& K,
                   const py::handle& dist, const py::handle& R, const py::handle& t) {
  auto [w, h] = size_arg(size, name);
  const std::string c = "camera '" + name + "': ";
  DoubleArray d = as_double_array(dist, c + "dist");
  if (d.ndim() > 2 || !(d.size() == 0 || d.size() == 4 || d.size() == 5))
    throw py::value_error(
        c + "dist: expected 4 or 5 coefficients (k1, k2, p1, p2[, k3]), got shape " + shape_str(d));
  Eigen::VectorXd dv = Map<const Eigen::VectorXd>(d.data(), d.size());
  return Camera::opencv(name, w, h, matrix_arg<Eigen::Matrix3d>(K, c + "K"), dv,
                        matrix_arg<Eigen::Matrix3d>(R, c + "R"),
                        matrix_arg<Eigen::Vector3d>(t, c + "t", true));
}

Camera make_tsai(const std::string& name, const py::handle& size, double f, double kappa1,
                 double Cx, double Cy, double sx, double dx, double dy, const py::handle& R,
                 const py::handle& T) {
  auto [w, h] = size_arg(size, name);
  const std::string c = "camera '" + name + "': ";
  TsaiParams p{f, kappa1, Cx, Cy, sx, dx, dy};
  return Camera::tsai(name, w, h, p, matrix_arg<Eigen::Matrix3d>(R, c + "R"),
                      matrix_arg<Eigen::Vector3d>(T, c + "T", true));
}

}  // namespace

void bind_camera(py::module_& m) {
  py::class_<Camera> cls(m, "Camera", R"doc(
A calibrated camera: x_cam = R @ x_world + t (world→camera, mm), OpenCV pixel convention.

Two models: OpenCV pinhole with (k1, k2, p1, p2, k3) distortion, and Tsai's model of
Mikić et al. Sec. 4. Build with Camera.opencv(...) or Camera.tsai(...). Each camera owns the
paper's lookup table from undistorted normalized coordinates (x_c/z_c, y_c/z_c) to pixels,
which does not depend on the pose: with_pose() shares it (pan/tilt cameras).
)doc");
  cls.def_static("opencv", &make_opencv, py::arg("name"), py::arg("size"), py::arg("K"),
                 py::arg("dist"), py::arg("R"), py::arg("t"), R"doc(
OpenCV camera.

Parameters
----------
name : str
size : (width, height) int, pixels
K : (3, 3) float, [[fx, s, cx], [0, fy, cy], [0, 0, 1]] in pixels
dist : (0,), (4,) or (5,) float, (k1, k2, p1, p2[, k3])
R : (3, 3) float, world→camera rotation
t : (3,) float, world→camera translation in mm
)doc")
      .def_static("tsai", &make_tsai, py::arg("name"), py::arg("size"), py::arg("f"),
                  py::arg("kappa1"), py::arg("Cx"), py::arg("Cy"), py::arg("sx"), py::arg("dx"),
                  py::arg("dy"), py::arg("R"), py::arg("T"), R"doc(
Tsai camera (Sec. 4): X_u = f x_c/z_c, X_u = X_d (1 + kappa1 (X_d² + Y_d²)),
X_f = sx X_d / dx + Cx, Y_f = Y_d / dy + Cy.

f, dx, dy in sensor units (e.g. mm), kappa1 in 1/unit², (Cx, Cy) pixels; R (3, 3)
world→camera rotation, T (3,) world→camera translation in mm.
)doc")
      .def(
          "with_pose",
          [](const Camera& c, const py::handle& R, const py::handle& t) {
            const std::string w = "camera '" + c.name() + "': ";
            return c.with_pose(matrix_arg<Eigen::Matrix3d>(R, w + "R"),
                               matrix_arg<Eigen::Vector3d>(t, w + "t", true));
          },
          py::arg("R"), py::arg("t"),
          "The same intrinsics and lookup table with a new pose (R (3,3), t (3,) mm).")
      .def_property_readonly("name", &Camera::name)
      .def_property_readonly("width", &Camera::width)
      .def_property_readonly("height", &Camera::height)
      .def_property_readonly(
          "size", [](const Camera& c) { return py::make_tuple(c.width(), c.height()); },
          "(width, height) in pixels")
      .def_property_readonly(
          "model",
          [](const Camera& c) { return c.model() == CameraModel::OpenCV ? "opencv" : "tsai"; })
      .def_property_readonly(
          "R", [](const Camera& c) { return Eigen::Matrix3d(c.R()); },
          "(3, 3) world→camera rotation")
      .def_property_readonly(
          "t", [](const Camera& c) { return Eigen::Vector3d(c.t()); },
          "(3,) world→camera translation, mm")
      .def_property_readonly(
          "K", [](const Camera& c) { return Eigen::Matrix3d(c.K()); },
          "(3, 3) calibration matrix (Tsai: of the distortion-free part)")
      .def_property_readonly(
          "dist", [](const Camera& c) { return Eigen::VectorXd(c.dist()); },
          "(5,) OpenCV (k1, k2, p1, p2, k3); empty for Tsai cameras (see tsai_params)")
      .def_property_readonly("center", &Camera::center, "(3,) camera centre in the world frame, mm")
      .def_property_readonly(
          "tsai_params",
          [](const Camera& c) -> py::object {
            if (c.model() != CameraModel::Tsai) return py::none();
            const TsaiParams& p = c.tsai_params();
            py::dict d;
            d["f"] = p.f;
            d["kappa1"] = p.kappa1;
            d["Cx"] = p.Cx;
            d["Cy"] = p.Cy;
            d["sx"] = p.sx;
            d["dx"] = p.dx;
            d["dy"] = p.dy;
            return d;
          },
          "dict f, kappa1, Cx, Cy, sx, dx, dy of a Tsai camera (None for OpenCV)")
      .def_property_readonly(
          "lut_info",
          [](const Camera& c) {
            const NormalizedLut& l = c.lut();
            py::dict d;
            d["step"] = l.h;
            d["origin"] = py::make_tuple(l.x0, l.y0);
            d["shape"] = py::make_tuple(l.ny, l.nx);
            d["max_error_px"] = l.max_error_px;
            d["id"] = reinterpret_cast<std::uintptr_t>(&l);
            return d;
          },
          "The lookup table: normalized step, origin, (ny, nx) nodes, measured error (px), "
          "identity (shared by with_pose copies)")
      .def(
          "project",
          [](const Camera& c, const py::handle& p) {
            DoubleArray a = points_arg(p, "points_world", 3);
            return map_rows(a, [&](py::ssize_t n, const double* in, double* out) {
              c.project(Map<const RowMatrixX3d>(in, n, 3), Map<RowMatrixX2d>(out, n, 2));
            });
          },
          py::arg("points_world"),
          "Pixels (N, 2) of world points (N, 3) mm with the exact model; NaN rows at or behind the "
          "camera.")
      .def(
          "to_normalized",
          [](const Camera& c, const py::handle& p) {
            DoubleArray a = points_arg(p, "points_world", 3);
            return map_rows(a, [&](py::ssize_t n, const double* in, double* out) {
              c.to_normalized(Map<const RowMatrixX3d>(in, n, 3), Map<RowMatrixX2d>(out, n, 2));
            });
          },
          py::arg("points_world"),
          "Undistorted normalized coordinates (x_c/z_c, y_c/z_c), (N, 2); NaN behind.")
      .def(
          "pixels_to_normalized",
          [](const Camera& c, const py::handle& p) {
            DoubleArray a = points_arg(p, "uv", 2);
            return map_rows(a, [&](py::ssize_t n, const double* in, double* out) {
              c.pixels_to_normalized(Map<const RowMatrixX2d>(in, n, 2),
                                     Map<RowMatrixX2d>(out, n, 2));
            });
          },
          py::arg("uv"),
          "Undistorted normalized coordinates (N, 2) of pixels (N, 2): the ray (x, y, 1) in the "
          "camera frame.")
      .def(
          "lut_pixels",
          [](const Camera& c, const py::handle& p) {
            DoubleArray a = points_arg(p, "normalized", 2);
            return map_rows(a, [&](py::ssize_t n, const double* in, double* out) {
              c.lut_pixels(Map<const RowMatrixX2d>(in, n, 2), Map<RowMatrixX2d>(out, n, 2));
            });
          },
          py::arg("normalized"),
          "Pixels (N, 2) of normalized coordinates through the lookup table (what carving uses); "
          "NaN outside.")
      .def("__repr__",
           [](const Camera& c) {
             return "<Camera '" + c.name() + "' " +
                    (c.model() == CameraModel::OpenCV ? "opencv " : "tsai ") +
                    std::to_string(c.width()) + "x" + std::to_string(c.height()) + ">";
           })
      .def(py::pickle(
          [](const Camera& c) -> py::tuple {
            if (c.model() == CameraModel::OpenCV)
              return py::make_tuple("opencv", c.name(), c.width(), c.height(),
                                    Eigen::Matrix3d(c.K()), Eigen::VectorXd(c.dist()),
                                    Eigen::Matrix3d(c.R()), Eigen::Vector3d(c.t()));
            const TsaiParams& p = c.tsai_params();
            return py::make_tuple("tsai", c.name(), c.width(), c.height(),
                                  py::make_tuple(p.f, p.kappa1, p.Cx, p.Cy, p.sx, p.dx, p.dy),
                                  Eigen::Matrix3d(c.R()), Eigen::Vector3d(c.t()));
          },
          [](const py::tuple& s) {
            const std::string kind = s[0].cast<std::string>();
            const std::string name = s[1].cast<std::string>();
            const int w = s[2].cast<int>(), h = s[3].cast<int>();
            if (kind == "opencv")
              return Camera::opencv(name, w, h, s[4].cast<Eigen::Matrix3d>(),
                                    s[5].cast<Eigen::VectorXd>(), s[6].cast<Eigen::Matrix3d>(),
                                    s[7].cast<Eigen::Vector3d>());
            const py::tuple q = s[4].cast<py::tuple>();
            TsaiParams p{q[0].cast<double>(), q[1].cast<double>(), q[2].cast<double>(),
                         q[3].cast<double>(), q[4].cast<double>(), q[5].cast<double>(),
                         q[6].cast<double>()};
            return Camera::tsai(name, w, h, p, s[5].cast<Eigen::Matrix3d>(),
                                s[6].cast<Eigen::Vector3d>());
          }));
}

}  // namespace voxmocap::bindings
