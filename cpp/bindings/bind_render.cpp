// Bindings of the synthetic studio's ray caster (voxmocap/render.hpp).
#include <cstdint>
#include <vector>

#include "common.hpp"
#include "voxmocap/render.hpp"

namespace voxmocap::bindings {

namespace {

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

// require_array of common.hpp for the forcecast arrays used here (same messages).
void check_shape(const DoubleArray& a, const char* what, std::initializer_list<long> shape) {
  require_array(py::array_t<double>(py::reinterpret_borrow<py::array_t<double>>(a)), what, shape);
}

std::vector<Primitive> to_primitives(const DoubleArray& a) {
  check_shape(a, "primitives", {-1, kPrimitiveCols});
  Eigen::Map<const PrimitiveArray> rows(a.data(), a.shape(0), kPrimitiveCols);
  return parse_primitives(rows);
}

Eigen::Map<const RowMatrixX3d> to_points(const DoubleArray& a, const char* what) {
  check_shape(a, what, {-1, 3});
  return Eigen::Map<const RowMatrixX3d>(a.data(), a.shape(0), 3);
}

}  // namespace

void bind_render(py::module_& m) {
  m.attr("PRIMITIVE_COLS") = kPrimitiveCols;
  m.attr("MAX_PRIMITIVES") = kMaxPrimitives;

  py::class_<StudioRenderer>(m, "StudioRenderer",
                             "Ray caster of the synthetic studio: exact silhouettes of a union of "
                             "ellipsoids and round cones in several cameras.")
      .def(py::init<>())
      .def(
          "add_camera",
          [](StudioRenderer& r, int width, int height, const Eigen::Matrix3d& R,
             const Eigen::Vector3d& t, const DoubleArray& normalized) {
            check_shape(normalized, "normalized", {static_cast<long>(width) * height, 2});
            Eigen::Map<const RowMatrixX2d> n(normalized.data(), normalized.shape(0), 2);
            r.add_camera(width, height, R, t, n);
          },
          py::arg("width"), py::arg("height"), py::arg("R"), py::arg("t"), py::arg("normalized"),
          "Add a camera: size, world->camera pose (mm) and the (width*height, 2) undistorted "
          "normalized coordinates of its pixels in row-major order.")
      .def_property_readonly("num_cameras", &StudioRenderer::num_cameras)
      .def(
          "render_masks",
          [](StudioRenderer& r, const DoubleArray& primitives) {
            const std::vector<Primitive> prims = to_primitives(primitives);
            py::list out;
            std::vector<std::uint8_t*> ptrs;
            for (int c = 0; c < r.num_cameras(); ++c) {
              py::array_t<std::uint8_t> img({r.camera(c).height, r.camera(c).width});
              ptrs.push_back(img.mutable_data());
              out.append(img);
            }
            {
              py::gil_scoped_release release;
              r.render_masks(prims, ptrs);
            }
            return out;
          },
          py::arg("primitives"),
          "Silhouette of the primitives ((P, PRIMITIVE_COLS) float64) in every camera: a list of "
          "(height, width) uint8 masks, 255 = subject.")
      .def(
          "render_hits",
          [](StudioRenderer& r, const DoubleArray& primitives) {
            const std::vector<Primitive> prims = to_primitives(primitives);
            py::list ids, depth, normals;
            std::vector<std::int16_t*> pi;
            std::vector<float*> pd, pn;
            for (int c = 0; c < r.num_cameras(); ++c) {
              const py::ssize_t h = r.camera(c).height, w = r.camera(c).width;
              py::array_t<std::int16_t> a({h, w});
              py::array_t<float> b({h, w});
              py::array_t<float> n({h, w, py::ssize_t{3}});
              pi.push_back(a.mutable_data());
              pd.push_back(b.mutable_data());
              pn.push_back(n.mutable_data());
              ids.append(a);
              depth.append(b);
              normals.append(n);
            }
            {
              py::gil_scoped_release release;
              r.render_hits(prims, pi, pd, pn);
            }
            return py::make_tuple(ids, depth, normals);
          },
          py::arg("primitives"),
          "Nearest hit per pixel in every camera: (ids, depth, normals) lists of (H, W) int16 "
          "primitive index (-1 background), (H, W) float32 distance along the ray in mm (inf "
          "background) and (H, W, 3) float32 world normals.");

  m.def(
      "occlusion",
      [](const DoubleArray& primitives, const DoubleArray& origins, const Eigen::Vector3d& light) {
        const std::vector<Primitive> prims = to_primitives(primitives);
        auto o = to_points(origins, "origins");
        py::array_t<std::uint8_t> out(o.rows());
        std::uint8_t* ptr = out.mutable_data();
        {
          py::gil_scoped_release release;
          occlusion(prims, o, light, ptr);
        }
        return out;
      },
      py::arg("primitives"), py::arg("origins"), py::arg("light_point"),
      "(N,) uint8: 1 where the segment from origins[i] (mm) to light_point is blocked.");

  m.def(
      "nearest_primitive",
      [](const DoubleArray& primitives, const DoubleArray& points) {
        const std::vector<Primitive> prims = to_primitives(primitives);
        auto p = to_points(points, "points");
        py::array_t<std::int32_t> index(p.rows());
        py::array_t<double> dist(p.rows());
        std::int32_t* pi = index.mutable_data();
        double* pd = dist.mutable_data();
        {
          py::gil_scoped_release release;
          nearest_primitive(prims, p, pi, pd);
        }
        return py::make_tuple(index, dist);
      },
      py::arg("primitives"), py::arg("points"),
      "Per point the primitive with the smallest signed distance (index (N,) int32, distance "
      "(N,) float64 mm, < 0 inside).");
}

}  // namespace voxmocap::bindings
