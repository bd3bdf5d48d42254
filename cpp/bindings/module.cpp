// The single voxmocap._core extension: each area registers its bindings from its own file.
#include <pybind11/pybind11.h>

#include "voxmocap/parallel.hpp"

namespace py = pybind11;

namespace voxmocap::bindings {
void bind_camera(py::module_& m);   // bind_camera.cpp: cameras, lookup tables
void bind_carve(py::module_& m);    // bind_carve.cpp: voxel carving
void bind_body(py::module_& m);     // bind_body.cpp: twist body model, EKF
void bind_segment(py::module_& m);  // bind_segment.cpp: background subtraction
void bind_render(py::module_& m);   // bind_render.cpp: synthetic studio rendering
void bind_label(py::module_& m);    // bind_label.cpp: voxel labeling, model acquisition
void bind_limb(py::module_& m);     // bind_limb.cpp: limb search against the voxels
}  // namespace voxmocap::bindings

PYBIND11_MODULE(_core, m) {
  m.doc() = "voxmocap C++ core (Eigen, OpenMP)";
  m.def("set_num_threads", &voxmocap::set_num_threads, py::arg("n"),
        "Threads used by the core's OpenMP kernels (n <= 0: the default).");
  m.def("get_num_threads", &voxmocap::get_num_threads);
  m.attr("__version__") = voxmocap::version();
  // Translate std::invalid_argument into ValueError everywhere (pybind11 already maps
  // std::invalid_argument to ValueError; std::domain_error as well).
  voxmocap::bindings::bind_camera(m);
  voxmocap::bindings::bind_carve(m);
  voxmocap::bindings::bind_body(m);
  voxmocap::bindings::bind_segment(m);
  voxmocap::bindings::bind_render(m);
  voxmocap::bindings::bind_label(m);
  voxmocap::bindings::bind_limb(m);
}
