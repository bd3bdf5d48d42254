// Helpers shared by the binding files (one file per area, gathered in module.cpp).
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <sstream>
#include <stdexcept>
#include <string>

#include "voxmocap/types.hpp"

namespace voxmocap::bindings {

namespace py = pybind11;

// Raise ValueError unless `a` is a C-contiguous array of the given number of dimensions
// (shape entries < 0 are free). `what` names the argument in the message.
template <typename T>
inline void require_array(const py::array_t<T>& a, const char* what, std::initializer_list<long> shape) {
  std::ostringstream msg;
  if (a.ndim() != static_cast<py::ssize_t>(shape.size())) {
    msg << what << ": expected a " << shape.size() << "-D array, got " << a.ndim() << "-D";
    throw py::value_error(msg.str());
  }
  long i = 0;
  for (long s : shape) {
    if (s >= 0 && a.shape(i) != s) {
      msg << what << ": expected dimension " << i << " to be " << s << ", got shape (";
      for (py::ssize_t k = 0; k < a.ndim(); ++k) msg << (k ? ", " : "") << a.shape(k);
      msg << ")";
      throw py::value_error(msg.str());
    }
    ++i;
  }
}

}  // namespace voxmocap::bindings
