#include "common.hpp"

namespace voxmocap::bindings {

void bind_carve(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
