// voxmocap._core.Carver: multi-camera voxel carving (Sec. 4); voxmocap.carving wraps it.
#include <cstring>
#include <string>
#include <vector>

#include "array_args.hpp"
#include "common.hpp"
#include "voxmocap/carve.hpp"

namespace voxmocap::bindings {

namespace {

CarveOptions make_options(double voxel_size, const py::object& volume, const py::object& samples,
                          const std::string& outside, int min_views, bool bound,
                          double person_radius, int block, double max_voxels, int max_misses) {
  CarveOptions o;
  o.voxel_size = voxel_size;
  if (!volume.is_none()) {
    DoubleArray v = as_double_array(volume, "volume");
    if (v.ndim() != 2 || v.shape(0) != 2 || v.shape(1) != 3)
      throw py::value_error(
          "volume: expected ((xmin, ymin, zmin), (xmax, ymax, zmax)) in mm, shape (2, 3), got " +
          shape_str(v));
    o.has_volume = true;
    for (int d = 0; d < 3; ++d) {
      o.volume_min[d] = v.at(0, d);
      o.volume_max[d] = v.at(1, d);
    }
  }
  if (!samples.is_none()) {
    DoubleArray s = points_arg(samples, "samples", 3);
    if (s.shape(0) == 0) throw py::value_error("samples: need at least one sample offset");
    o.samples = Eigen::Map<const RowMatrixX3d>(s.data(), s.shape(0), 3);
  }
  if (outside == "ignore")
    o.outside = OutsidePolicy::Ignore;
  else if (outside == "carve")
    o.outside = OutsidePolicy::Carve;
  else
    throw py::value_error("outside: expected 'ignore' or 'carve', got '" + outside + "'");
  o.min_views = min_views;
  o.max_misses = max_misses;
  o.bound_from_silhouettes = bound;
  o.person_radius = person_radius;
  o.block = block;
  o.max_voxels = max_voxels;
  return o;
}

py::dict stats_dict(const CarveStats& s) {
  py::dict d;
  d["bound_min"] = s.bound_min;
  d["bound_max"] = s.bound_max;
  d["centroid"] = s.has_centroid ? py::cast(s.centroid) : py::none();
  d["candidates"] = s.candidates;
  d["blocks"] = s.blocks;
  d["blocks_empty"] = s.blocks_empty;
  d["blocks_full"] = s.blocks_full;
  d["ms_bound"] = s.ms_bound;
  d["ms_carve"] = s.ms_carve;
  d["ms_extract"] = s.ms_extract;
  return d;
}

}  // namespace

void bind_carve(py::module_& m) {
  m.def(
      "uniform_samples", [](int n0, int n1, int n2) { return uniform_samples(n0, n1, n2); },
      py::arg("n0"), py::arg("n1"), py::arg("n2"),
      "Sample offsets (n0·n1·n2, 3) in voxel units: centres of a uniform subdivision.");

  py::class_<Carver>(m, "Carver", "Voxel carving from silhouettes (Sec. 4); see voxmocap.carve().")
      .def(py::init([](std::vector<Camera> cameras, double voxel_size, const py::object& volume,
                       const py::object& samples, const std::string& outside, int min_views,
                       bool bound, double person_radius, int block, double max_voxels,
                       int max_misses) {
             return new Carver(std::move(cameras),
                               make_options(voxel_size, volume, samples, outside, min_views, bound,
                                            person_radius, block, max_voxels, max_misses));
           }),
           py::arg("cameras"), py::arg("voxel_size") = 25.0, py::arg("volume") = py::none(),
           py::arg("samples") = py::none(), py::arg("outside") = "ignore", py::arg("min_views") = 1,
           py::arg("bound") = true, py::arg("person_radius") = 2500.0, py::arg("block") = 0,
           py::arg("max_voxels") = 4e8, py::arg("max_misses") = 0)
      .def_property_readonly("cameras", &Carver::cameras)
      .def_property_readonly("voxel_size", [](const Carver& c) { return c.options().voxel_size; })
      .def_property_readonly("samples",
                             [](const Carver& c) { return RowMatrixX3d(c.options().samples); })
      .def(
          "carve",
          [](Carver& self, const py::sequence& masks) {
            const std::size_t nc = self.cameras().size();
            if (py::len(masks) != nc)
              throw py::value_error("masks: got " + std::to_string(py::len(masks)) + " masks for " +
                                    std::to_string(nc) + " cameras");
            std::vector<py::array> keep;  // keeps (possibly copied) masks alive without the GIL
            std::vector<MaskView> views(nc);
            for (std::size_t c = 0; c < nc; ++c) {
              const Camera& cam = self.cameras()[c];
              const std::string what =
                  "masks[" + std::to_string(c) + "] (camera '" + cam.name() + "')";
              py::array a = py::array::ensure(masks[c]);
              if (!a) throw py::value_error(what + ": expected a numpy array");
              if (a.dtype().kind() == 'b' && a.itemsize() == 1) a = a.attr("view")("uint8");
              if (a.dtype().kind() != 'u' || a.itemsize() != 1)
                throw py::value_error(what + ": expected dtype uint8 (nonzero = person), got " +
                                      std::string(py::str(a.dtype())));
              if (a.ndim() != 2)
                throw py::value_error(what + ": expected a 2-D (height, width) mask, got shape " +
                                      shape_str(a));
              if (a.shape(0) != cam.height() || a.shape(1) != cam.width())
                throw py::value_error(
                    what + ": shape " + shape_str(a) + " does not match the camera's size " +
                    std::to_string(cam.width()) + "x" + std::to_string(cam.height()) +
                    " (expected (" + std::to_string(cam.height()) + ", " +
                    std::to_string(cam.width()) + "))");
              // Rows may be strided (a crop); anything else is copied to C order.
              if (a.strides(1) != 1 || a.strides(0) < a.shape(1))
                a = py::array_t<std::uint8_t, py::array::c_style>::ensure(a);
              views[c] =
                  MaskView{static_cast<const std::uint8_t*>(a.data()), static_cast<int>(a.shape(1)),
                           static_cast<int>(a.shape(0)), static_cast<std::ptrdiff_t>(a.strides(0))};
              keep.push_back(a);
            }
            CarveResult r;
            {
              py::gil_scoped_release release;
              r = self.carve(views);
            }
            py::dict out;
            const py::ssize_t mcount = r.indices.rows();
            py::array_t<bool> surface(mcount);
            if (mcount)
              std::memcpy(surface.mutable_data(), r.surface.data(),
                          static_cast<std::size_t>(mcount));
            out["indices"] = py::cast(std::move(r.indices));
            out["surface"] = surface;
            out["origin"] = r.origin;
            out["shape"] = py::make_tuple(r.shape[0], r.shape[1], r.shape[2]);
            out["stats"] = stats_dict(r.stats);
            return out;
          },
          py::arg("masks"),
          "Carve one frame: masks is a list of (H, W) uint8 arrays, one per camera. Returns a dict "
          "with "
          "indices (M, 3) int32, surface (M,) bool, origin (3,) mm, shape (nx, ny, nz), stats.");
}

}  // namespace voxmocap::bindings
