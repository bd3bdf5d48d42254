#include "common.hpp"

namespace voxmocap::bindings {

void bind_render(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
