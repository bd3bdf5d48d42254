#include "common.hpp"

namespace voxmocap::bindings {

void bind_segment(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
