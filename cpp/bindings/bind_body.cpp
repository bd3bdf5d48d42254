#include "common.hpp"

namespace voxmocap::bindings {

void bind_body(py::module_& m) { (void)m; }

}  // namespace voxmocap::bindings
