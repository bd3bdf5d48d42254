#include "common.hpp"

namespace voxmocap::bindings {

void bind_label(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
