#include "common.hpp"

namespace voxmocap::bindings {

void bind_camera(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
