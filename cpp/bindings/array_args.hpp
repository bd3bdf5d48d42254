// Argument checks for the camera and carving bindings: numpy in, clear ValueErrors out.
#pragma once

#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <sstream>
#include <string>

namespace voxmocap::bindings {

namespace py = pybind11;

using DoubleArray = py::array_t<double, py::array::c_style | py::array::forcecast>;

inline std::string shape_str(const py::array& a) {
  std::ostringstream s;
  s << "(";
  for (py::ssize_t k = 0; k < a.ndim(); ++k) s << (k ? ", " : "") << a.shape(k);
  if (a.ndim() == 1) s << ",";
  s << ")";
  return s.str();
}

// A numeric array-like as a C-contiguous float64 array (copied only when the input is not
// already one). Raises ValueError naming `what` for non-numeric data.
inline DoubleArray as_double_array(const py::handle& obj, const std::string& what) {
  py::array a = py::array::ensure(obj);
  if (!a) throw py::value_error(what + ": expected a numeric array");
  const char kind = a.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u')
    throw py::value_error(what + ": expected a numeric (float) array, got dtype " +
                          std::string(py::str(a.dtype())));
  return DoubleArray::ensure(a);
}

// (N, cols) float64 points, e.g. cols = 3 for world points, 2 for pixels.
inline DoubleArray points_arg(const py::handle& obj, const std::string& what, long cols) {
  DoubleArray a = as_double_array(obj, what);
  if (a.ndim() != 2 || a.shape(1) != cols)
    throw py::value_error(what + ": expected shape (N, " + std::to_string(cols) + "), got " + shape_str(a));
  return a;
}

// A fixed-shape matrix (rows × cols); `vector` accepts any array with rows·cols entries
// laid out as a column, e.g. (3,), (3, 1) or (1, 3) for a translation.
template <typename EigenT>
EigenT matrix_arg(const py::handle& obj, const std::string& what, bool vector = false) {
  DoubleArray a = as_double_array(obj, what);
  constexpr long R = EigenT::RowsAtCompileTime, C = EigenT::ColsAtCompileTime;
  const bool ok = vector ? (a.size() == R * C && a.ndim() <= 2)
                         : (a.ndim() == 2 && a.shape(0) == R && a.shape(1) == C);
  if (!ok) {
    std::ostringstream s;
    s << what << ": expected shape ";
    if (vector)
      s << "(" << R * C << ",)";
    else
      s << "(" << R << ", " << C << ")";
    s << ", got " << shape_str(a);
    throw py::value_error(s.str());
  }
  EigenT m;
  const double* p = a.data();
  for (long i = 0; i < R; ++i)
    for (long j = 0; j < C; ++j) m(i, j) = p[i * C + j];
  return m;
}

}  // namespace voxmocap::bindings
