// Bindings for voxel labeling and model acquisition (labeling.hpp). The Python side
// (voxmocap.labeling, voxmocap.acquisition) runs the steps of Sec. 6.2 and 7.1 in order.
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <optional>
#include <sstream>

#include "array_args.hpp"
#include "common.hpp"
#include "voxmocap/labeling.hpp"

namespace voxmocap::bindings {

namespace {

using LabelRef = Eigen::Ref<const LabelVector>;

py::array_t<std::int32_t> to_array(const std::vector<int>& v) {
  py::array_t<std::int32_t> a(static_cast<py::ssize_t>(v.size()));
  auto w = a.mutable_unchecked<1>();
  for (size_t i = 0; i < v.size(); ++i) w(static_cast<py::ssize_t>(i)) = v[i];
  return a;
}

// A writable (M,) int32 label array, checked here so that a wrong dtype or a read-only or
// strided array is a ValueError rather than pybind11's "incompatible arguments".
Eigen::Map<LabelVector> writable_labels(py::array& a, int m) {
  if (!py::isinstance<py::array_t<std::int32_t>>(a) || a.ndim() != 1 || a.shape(0) != m ||
      !(a.flags() & py::array::c_style) || !a.writeable()) {
    std::ostringstream msg;
    msg << "labels: expected a writable C-contiguous (" << m << ",) int32 array, got a "
        << (a.writeable() ? "" : "read-only ") << py::str(a.dtype()).cast<std::string>()
        << " array of shape (";
    for (py::ssize_t k = 0; k < a.ndim(); ++k) msg << (k ? ", " : "") << a.shape(k);
    msg << ")";
    throw py::value_error(msg.str());
  }
  return Eigen::Map<LabelVector>(static_cast<std::int32_t*>(a.mutable_data()), m);
}

std::vector<PartShape> part_shapes(
    const Eigen::Ref<const RowMatrixX3d>& starts, const Eigen::Ref<const RowMatrixX3d>& ends,
    const Eigen::Ref<const RowMatrixX3d>& width_axes, const Eigen::Ref<const RowMatrixXd>& radii,
    const py::array_t<bool, py::array::c_style | py::array::forcecast>& rounded) {
  const Eigen::Index k = starts.rows();
  if (ends.rows() != k || width_axes.rows() != k || radii.rows() != k || radii.cols() != 2 ||
      rounded.ndim() != 1 || rounded.shape(0) != k) {
    std::ostringstream msg;
    msg << "parts: expected starts (K,3), ends (K,3), width_axes (K,3), radii (K,2), "
           "rounded (K,) with the same K = "
        << k << "; got ends (" << ends.rows() << ",3), width_axes (" << width_axes.rows()
        << ",3), radii (" << radii.rows() << "," << radii.cols() << "), rounded of "
        << rounded.size() << " entries";
    throw py::value_error(msg.str());
  }
  std::vector<PartShape> parts(static_cast<size_t>(k));
  auto r = rounded.unchecked<1>();
  for (Eigen::Index q = 0; q < k; ++q) {
    PartShape& p = parts[static_cast<size_t>(q)];
    p.start = starts.row(q).transpose();
    p.end = ends.row(q).transpose();
    p.width_axis = width_axes.row(q).transpose();
    p.r_width = radii(q, 0);
    p.r_depth = radii(q, 1);
    p.rounded = r(q);
  }
  return parts;
}

}  // namespace

void bind_label(py::module_& m) {
  py::class_<Cylinder>(
      m, "Template",
      "Elliptic-cylinder body-part template anchored at its base (Sec. 6.2, Fig. 7): "
      "anchor (3,) mm, unit axis away from the anchor, width_axis, length, r_width, "
      "r_depth (mm).")
      .def(py::init([](const Eigen::Vector3d& anchor, const Eigen::Vector3d& axis,
                       const Eigen::Vector3d& width_axis, double length, double r_width,
                       double r_depth) {
             if (!(axis.norm() > 1e-12)) throw py::value_error("axis: expected a non-zero vector");
             return make_cylinder(anchor, axis, width_axis, length, r_width, r_depth);
           }),
           py::arg("anchor"), py::arg("axis"), py::arg("width_axis"), py::arg("length"),
           py::arg("r_width"), py::arg("r_depth") = std::numeric_limits<double>::quiet_NaN())
      .def_readwrite("anchor", &Cylinder::anchor)
      .def_readwrite("axis", &Cylinder::axis)
      .def_readwrite("width_axis", &Cylinder::width_axis)
      .def_readwrite("length", &Cylinder::length)
      .def_readwrite("r_width", &Cylinder::r_width)
      .def_readwrite("r_depth", &Cylinder::r_depth)
      .def_property_readonly(
          "end", [](const Cylinder& c) -> Eigen::Vector3d { return c.anchor + c.length * c.axis; })
      .def("contains", &Cylinder::contains, py::arg("point"))
      .def("__repr__", [](const Cylinder& c) {
        std::ostringstream s;
        s << "Template(anchor=[" << c.anchor.transpose() << "], axis=[" << c.axis.transpose()
          << "], length=" << c.length << ", r_width=" << c.r_width << ", r_depth=" << c.r_depth
          << ")";
        return s.str();
      });

  py::class_<CrustResult>(m, "CrustResult")
      .def_readonly("found", &CrustResult::found)
      .def_readonly("center", &CrustResult::center)
      .def_readonly("voxel", &CrustResult::voxel)
      .def_readonly("score", &CrustResult::score)
      .def_readonly("candidates", &CrustResult::candidates);
  py::class_<HeadSearchParams>(m, "HeadSearchParams",
                               "Normalised multi-size crust search parameters (mm).")
      .def(py::init<>())
      .def_readwrite("radii", &HeadSearchParams::radii)
      .def_readwrite("band", &HeadSearchParams::band)
      .def_readwrite("shell_width", &HeadSearchParams::shell_width)
      .def_readwrite("shell_weight", &HeadSearchParams::shell_weight)
      .def_readwrite("prefilter", &HeadSearchParams::prefilter)
      .def_readwrite("min_depth", &HeadSearchParams::min_depth)
      .def_readwrite("isotropy", &HeadSearchParams::isotropy);
  py::class_<HeadSearchResult>(m, "HeadSearchResult")
      .def_readonly("found", &HeadSearchResult::found)
      .def_readonly("center", &HeadSearchResult::center)
      .def_readonly("voxel", &HeadSearchResult::voxel)
      .def_readonly("radius", &HeadSearchResult::radius)
      .def_readonly("score", &HeadSearchResult::score)
      .def_readonly("crust_fraction", &HeadSearchResult::crust_fraction)
      .def_readonly("shell_fraction", &HeadSearchResult::shell_fraction)
      .def_readonly("isotropy", &HeadSearchResult::isotropy)
      .def_readonly("candidates", &HeadSearchResult::candidates);
  py::class_<FitResult>(m, "FitResult")
      .def_readonly("template", &FitResult::cylinder)
      .def_readonly("members", &FitResult::members)
      .def_readonly("iterations", &FitResult::iterations)
      .def_readonly("converged", &FitResult::converged);
  py::class_<GrowResult>(m, "GrowResult")
      .def_readonly("template", &GrowResult::cylinder)
      .def_readonly("members", &GrowResult::members)
      .def_readonly("steps", &GrowResult::steps)
      .def_readonly("hit_limit", &GrowResult::hit_limit);

  py::class_<GrowParams>(m, "GrowParams", "Parameters of template growing (Sec. 7.1, Fig. 10).")
      .def(py::init<>())
      .def_readwrite("step", &GrowParams::step)
      .def_readwrite("max_length", &GrowParams::max_length)
      .def_readwrite("max_radius", &GrowParams::max_radius)
      .def_readwrite("max_empty_fraction", &GrowParams::max_empty_fraction)
      .def_readwrite("reorient_iterations", &GrowParams::reorient_iterations)
      .def_readwrite("grow_length", &GrowParams::grow_length)
      .def_readwrite("grow_width", &GrowParams::grow_width)
      .def_readwrite("grow_depth", &GrowParams::grow_depth)
      .def_readwrite("estimate_cross_axes", &GrowParams::estimate_cross_axes)
      .def_readwrite("length_core", &GrowParams::length_core);

  py::class_<OccupancyGrid>(
      m, "OccupancyGrid",
      "Dense occupancy workspace over a voxel set for labeling (Sec. 6.2, 7.1). "
      "indices (M,3) int32 grid indices, origin (3,) mm (centre of voxel 0,0,0), "
      "voxel_size mm. Per-voxel labels are (M,) int32 arrays; methods act on the "
      "voxels whose label equals `select`.")
      .def(py::init([](const py::array_t<std::int32_t, py::array::c_style | py::array::forcecast>&
                           indices,
                       const Eigen::Vector3d& origin, double voxel_size) {
             if (indices.ndim() != 2 || indices.shape(1) != 3) {
               std::ostringstream msg;
               msg << "indices: expected shape (M, 3), got (";
               for (py::ssize_t k = 0; k < indices.ndim(); ++k)
                 msg << (k ? ", " : "") << indices.shape(k);
               msg << ")";
               throw py::value_error(msg.str());
             }
             Eigen::Map<const RowMatrixX3i> map(indices.data(), indices.shape(0), 3);
             py::gil_scoped_release release;
             return OccupancyGrid(map, origin, voxel_size);
           }),
           py::arg("indices"), py::arg("origin"), py::arg("voxel_size"))
      .def_property_readonly("size", &OccupancyGrid::size)
      .def("__len__", &OccupancyGrid::size)
      .def_property_readonly("voxel_size", &OccupancyGrid::voxel_size)
      .def_property_readonly("origin", &OccupancyGrid::origin)
      .def_property_readonly("centers", &OccupancyGrid::centers, "(M,3) float64 voxel centres, mm")
      .def_property_readonly("indices", &OccupancyGrid::indices)
      .def_property_readonly(
          "surface",
          [](const OccupancyGrid& g) {
            py::array_t<bool> a(g.size());
            auto w = a.mutable_unchecked<1>();
            for (int i = 0; i < g.size(); ++i) w(i) = g.surface()[static_cast<size_t>(i)] != 0;
            return a;
          },
          "(M,) bool: voxel with an empty 6-neighbour")
      .def("voxel_at", &OccupancyGrid::at_point, py::arg("point"),
           "Voxel id of the cell holding point (mm), or -1.")
      .def(
          "components",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, int connectivity) {
            std::vector<int> sizes;
            LabelVector comp;
            {
              py::gil_scoped_release release;
              comp = connected_components(g, labels, select, connectivity, &sizes);
            }
            return py::make_tuple(comp, to_array(sizes));
          },
          py::arg("labels"), py::arg("select"), py::arg("connectivity") = 26,
          "Connected components of the selected voxels -> (component id per voxel, -1 unselected; "
          "sizes). Components are numbered by decreasing size.")
      .def(
          "find_crust_center",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, double inner_radius,
             double outer_radius, const std::optional<Eigen::Vector3d>& center,
             double search_radius) {
            const Eigen::Vector3d c = center.value_or(Eigen::Vector3d::Zero());
            const double r = center ? search_radius : std::numeric_limits<double>::infinity();
            py::gil_scoped_release release;
            return find_crust_center(g, labels, select, inner_radius, outer_radius, c, r);
          },
          py::arg("labels"), py::arg("select"), py::arg("inner_radius"), py::arg("outer_radius"),
          py::arg("center") = py::none(),
          py::arg("search_radius") = std::numeric_limits<double>::infinity(),
          "Spherical-crust head search (Fig. 6): the selected voxel whose crust holds the most "
          "surface "
          "voxels; with `center`, only voxels within search_radius of it are tried.")
      .def(
          "find_head",
          [](const OccupancyGrid& g, const LabelRef& labels, int select,
             const HeadSearchParams& params, const std::optional<Eigen::Vector3d>& center,
             double search_radius) {
            const Eigen::Vector3d c = center.value_or(Eigen::Vector3d::Zero());
            const double r = center ? search_radius : std::numeric_limits<double>::infinity();
            py::gil_scoped_release release;
            return find_head(g, labels, select, params, c, r);
          },
          py::arg("labels"), py::arg("select"), py::arg("params") = HeadSearchParams(),
          py::arg("center") = py::none(),
          py::arg("search_radius") = std::numeric_limits<double>::infinity(),
          "Head search with one crust per candidate radius, normalised, minus the occupied outer "
          "shell (see labeling.hpp).")
      .def(
          "find_head_candidates",
          [](const OccupancyGrid& g, const LabelRef& labels, int select,
             const HeadSearchParams& params, int k, double min_separation,
             const std::optional<Eigen::Vector3d>& center, double search_radius) {
            const Eigen::Vector3d c = center.value_or(Eigen::Vector3d::Zero());
            const double r = center ? search_radius : std::numeric_limits<double>::infinity();
            py::gil_scoped_release release;
            return find_head_candidates(g, labels, select, params, c, r, k, min_separation);
          },
          py::arg("labels"), py::arg("select"), py::arg("params") = HeadSearchParams(),
          py::arg("k") = 4, py::arg("min_separation") = 150.0, py::arg("center") = py::none(),
          py::arg("search_radius") = std::numeric_limits<double>::infinity(),
          "The k best head candidates, best first, at least min_separation mm apart.")
      .def(
          "touching",
          [](const OccupancyGrid& g, const LabelRef& labels, int a, int b) {
            std::vector<int> ids;
            {
              py::gil_scoped_release release;
              ids = touching(g, labels, a, b);
            }
            return to_array(ids);
          },
          py::arg("labels"), py::arg("a"), py::arg("b") = -2,
          "Ids of voxels labelled a with a 26-neighbour labelled b (b=-2: any other label).")
      .def(
          "label_sphere",
          [](const OccupancyGrid& g, py::array& labels, int select, int label,
             const Eigen::Vector3d& center, double radius) {
            Eigen::Map<LabelVector> lab = writable_labels(labels, g.size());
            if (label == select) throw py::value_error("label: expected a label other than select");
            Eigen::Vector3d centroid, neck;
            bool has_neck = false;
            std::vector<int> ids;
            {
              py::gil_scoped_release release;
              ids =
                  label_sphere(g, lab, select, label, center, radius, &centroid, &neck, &has_neck);
            }
            return py::make_tuple(to_array(ids), centroid,
                                  has_neck ? py::cast(neck) : py::object(py::none()));
          },
          py::arg("labels"), py::arg("select"), py::arg("label"), py::arg("center"),
          py::arg("radius"),
          "Fig. 6c-d: selected voxels within radius (mm) of center become `label` (labels: "
          "writable (M,) int32, in place). Returns (ids (K,) int32, their centroid (3,) mm, the "
          "neck: centroid of those touching a voxel still selected, or None).")
      .def(
          "sphere_border_counts",
          [](const OccupancyGrid& g, const LabelRef& labels, int select,
             const Eigen::Ref<const Eigen::VectorXd>& d2, const std::vector<double>& thresholds) {
            if (labels.size() != g.size() || d2.size() != g.size()) {
              std::ostringstream msg;
              msg << "labels, d2: expected " << g.size() << " entries each (one per voxel), got "
                  << labels.size() << " and " << d2.size();
              throw py::value_error(msg.str());
            }
            std::vector<int> counts;
            {
              py::gil_scoped_release release;
              counts = sphere_border_counts(g, labels, select, d2, thresholds);
            }
            return to_array(counts);
          },
          py::arg("labels"), py::arg("select"), py::arg("d2"), py::arg("thresholds"),
          "Fig. 6's head cut for several sphere sizes: per threshold t (mm^2) the number of "
          "selected voxels with d2 <= t that have a selected 26-neighbour with d2 > t "
          "(= touching(labels with HEAD where d2 <= t, HEAD, select).size).")
      .def(
          "fit_template",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, const Cylinder& start,
             int max_iter,
             double tol) { return fit_template(g, labels, select, start, max_iter, tol); },
          py::arg("labels"), py::arg("select"), py::arg("template"), py::arg("max_iter") = 30,
          py::arg("tol") = 1e-3, py::call_guard<py::gil_scoped_release>(),
          "Fig. 7: keep the base at the anchor, turn the axis to the centroid of the selected "
          "voxels "
          "inside the template until it stops moving (tol rad).")
      .def(
          "grow_template",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, const Cylinder& start,
             const GrowParams& params) { return grow_template(g, labels, select, start, params); },
          py::arg("labels"), py::arg("select"), py::arg("template"),
          py::arg("params") = GrowParams(), py::call_guard<py::gil_scoped_release>(),
          "Fig. 10: grow the template in length and radii, re-oriented at every step, until a step "
          "would add mostly empty cells.")
      .def(
          "cross_section_axis",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, const Cylinder& c) {
            return cross_section_axis(g, labels, select, c);
          },
          py::arg("labels"), py::arg("select"), py::arg("template"),
          "Principal spread direction of the selected voxels inside the template, perpendicular to "
          "its axis.")
      .def(
          "inside",
          [](const OccupancyGrid& g, const LabelRef& labels, int select, const Cylinder& c) {
            check_labels(g, labels);
            py::array_t<bool> a(g.size());
            auto w = a.mutable_unchecked<1>();
            for (int i = 0; i < g.size(); ++i)
              w(i) = labels[i] == select && c.contains(g.centers().row(i).transpose());
            return a;
          },
          py::arg("labels"), py::arg("select"), py::arg("template"),
          "(M,) bool: selected voxels whose centres lie inside the template.")
      .def(
          "assign_mahalanobis",
          [](const OccupancyGrid& g, const LabelRef& labels, int select,
             const Eigen::Ref<const RowMatrixX3d>& centers,
             const Eigen::Ref<const RowMatrixXd>& rotations,
             const Eigen::Ref<const RowMatrixX3d>& sigmas, double max_d2) {
            LabelVector out(g.size());
            {
              py::gil_scoped_release release;
              assign_mahalanobis(g, labels, select, centers, rotations, sigmas, max_d2, out);
            }
            return out;
          },
          py::arg("labels"), py::arg("select"), py::arg("centers"), py::arg("rotations"),
          py::arg("sigmas"), py::arg("max_d2") = std::numeric_limits<double>::infinity(),
          "Nearest part by Mahalanobis distance for each selected voxel (Sec. 6.2): centers (K,3) "
          "mm, "
          "rotations (K,9) row-major part->world, sigmas (K,3) mm along the part axes; -1 beyond "
          "max_d2.")
      .def(
          "assign_nearest_surface",
          [](const OccupancyGrid& g, const LabelRef& labels, int select,
             const Eigen::Ref<const RowMatrixX3d>& starts,
             const Eigen::Ref<const RowMatrixX3d>& ends,
             const Eigen::Ref<const RowMatrixX3d>& width_axes,
             const Eigen::Ref<const RowMatrixXd>& radii,
             const py::array_t<bool, py::array::c_style | py::array::forcecast>& rounded,
             double max_distance) {
            const std::vector<PartShape> parts =
                part_shapes(starts, ends, width_axes, radii, rounded);
            LabelVector out(g.size());
            Eigen::VectorXd best(g.size()), second(g.size());
            {
              py::gil_scoped_release release;
              assign_nearest_surface(g, labels, select, parts, max_distance, out, best, second);
            }
            return py::make_tuple(out, best, second);
          },
          py::arg("labels"), py::arg("select"), py::arg("starts"), py::arg("ends"),
          py::arg("width_axes"), py::arg("radii"), py::arg("rounded"),
          py::arg("max_distance") = std::numeric_limits<double>::infinity(),
          "Nearest part surface for each selected voxel: parts as segments starts -> ends (K,3) "
          "mm with radii (K,2) (r_width along width_axes, r_depth across): elliptic cylinders, "
          "flat at the start, rounded (K,) at the end or flat. Returns (part (M,) int32, -1 "
          "unselected or beyond "
          "max_distance; best (M,) signed distance mm; second (M,) the runner-up's).")
      .def(
          "recenter_torso",
          [](const OccupancyGrid& g, py::array& labels, int torso_label, int free_label,
             const Eigen::Vector3d& t_head, const Eigen::Vector3d& up,
             const Eigen::Vector3d& width_axis, const Eigen::Vector3d& neck_offset, double length,
             double r_width, double r_depth, double core_halfwidth, double max_shift,
             int iterations, int min_voxels) {
            Eigen::Map<LabelVector> lab = writable_labels(labels, g.size());
            if (!(up.norm() > 1e-12)) throw py::value_error("up: expected a non-zero vector");
            if (iterations < 0)
              throw py::value_error("iterations: expected >= 0, got " + std::to_string(iterations));
            py::gil_scoped_release release;
            return recenter_torso(g, lab, torso_label, free_label, t_head, up, width_axis,
                                  neck_offset, length, r_width, r_depth, core_halfwidth, max_shift,
                                  iterations, min_voxels);
          },
          py::arg("labels"), py::arg("torso_label"), py::arg("free_label"), py::arg("t_head"),
          py::arg("up"), py::arg("width_axis"), py::arg("neck_offset"), py::arg("length"),
          py::arg("r_width"), py::arg("r_depth"), py::arg("core_halfwidth"), py::arg("max_shift"),
          py::arg("iterations"), py::arg("min_voxels"),
          "Sec. 6.2 torso placement at the centroid of its core voxels, re-placed `iterations` "
          "times (labeling.hpp recenter_torso); labels (writable (M,) int32) in place. Returns "
          "the torso position (3,) mm.")
      .def(
          "label_by_chains",
          [](const OccupancyGrid& g, py::array& labels, int keep,
             const Eigen::Ref<const RowMatrixX3d>& starts,
             const Eigen::Ref<const RowMatrixX3d>& ends,
             const Eigen::Ref<const RowMatrixX3d>& width_axes,
             const Eigen::Ref<const RowMatrixXd>& radii,
             const py::array_t<bool, py::array::c_style | py::array::forcecast>& rounded,
             const std::vector<double>& lengths, const std::vector<int>& part_labels, int unlabeled,
             int iterations, double cos_max_turn, int min_part_voxels, double fixed_margin,
             double max_distance, unsigned hold_mask, bool hold_toward, unsigned head_mask,
             const Eigen::Vector3d& head_center, double head_radius) {
            Eigen::Map<LabelVector> lab = writable_labels(labels, g.size());
            std::vector<PartShape> parts = part_shapes(starts, ends, width_axes, radii, rounded);
            ChainParams cp;
            cp.iterations = iterations;
            cp.cos_max_turn = cos_max_turn;
            cp.min_part_voxels = min_part_voxels;
            cp.fixed_margin = fixed_margin;
            cp.max_distance = max_distance;
            cp.hold_mask = hold_mask;
            cp.hold_toward = hold_toward;
            cp.head_mask = head_mask;
            cp.head_center = head_center;
            cp.head_radius = head_radius;
            {
              py::gil_scoped_release release;
              label_by_chains(g, lab, keep, parts, lengths, part_labels, unlabeled, cp);
            }
            RowMatrixX3d s(static_cast<Eigen::Index>(parts.size()), 3), e(s.rows(), 3);
            for (Eigen::Index q = 0; q < s.rows(); ++q) {
              s.row(q) = parts[static_cast<size_t>(q)].start.transpose();
              e.row(q) = parts[static_cast<size_t>(q)].end.transpose();
            }
            return py::make_tuple(s, e);
          },
          py::arg("labels"), py::arg("keep"), py::arg("starts"), py::arg("ends"),
          py::arg("width_axes"), py::arg("radii"), py::arg("rounded"), py::arg("lengths"),
          py::arg("part_labels"), py::arg("unlabeled") = -1, py::arg("iterations") = 3,
          py::arg("cos_max_turn") = 0.0, py::arg("min_part_voxels") = 3,
          py::arg("fixed_margin") = 100.0,
          py::arg("max_distance") = std::numeric_limits<double>::infinity(),
          py::arg("hold_mask") = 0u, py::arg("hold_toward") = false, py::arg("head_mask") = 0u,
          py::arg("head_center") = Eigen::Vector3d::Zero(), py::arg("head_radius") = 0.0,
          "Sec. 6.2 limbs by the nearest part surface with the chains re-aimed at their voxels "
          "(labeling.hpp label_by_chains). Parts as in assign_nearest_surface, K = 2C + 1 rows "
          "(upper, lower of each chain, then the torso); lengths (2C,) mm; part_labels (K,); "
          "hold_mask: bit q set keeps limb part q's direction (moved with its chain); "
          "hold_toward: a lower part of the mask only in a pass whose re-aiming would bring its "
          "end nearer the nearest end of the mask's other lower parts; head_mask: bit q set "
          "lets the head sphere (head_center (3,) mm, head_radius mm) compete with limb part q "
          "while it points to the head's side of its start (a voxel outside the part and "
          "nearer the sphere's surface is unlabeled). "
          "Writes the labels of every voxel not labeled `keep` in place (labels: writable "
          "(M,) int32). Returns the re-aimed (starts, ends) (K,3).")
      .def(
          "measure_points",
          [](const OccupancyGrid& g, const LabelRef& labels,
             const Eigen::Ref<
                 const Eigen::Matrix<int, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>& limbs,
             const std::optional<RowMatrixX3d>& joints, int min_voxels, double knee_min_sin) {
            if (limbs.cols() != 6) {
              std::ostringstream msg;
              msg << "limbs: expected shape (L, 6) (upper, lower, joint, middle, end, arm), got ("
                  << limbs.rows() << ", " << limbs.cols() << ")";
              throw py::value_error(msg.str());
            }
            if (min_voxels < 1)
              throw py::value_error("min_voxels: expected at least 1, got " +
                                    std::to_string(min_voxels));
            std::vector<LimbPoints> lp(static_cast<size_t>(limbs.rows()));
            for (Eigen::Index i = 0; i < limbs.rows(); ++i) {
              LimbPoints& l = lp[static_cast<size_t>(i)];
              l.upper = limbs(i, 0);
              l.lower = limbs(i, 1);
              l.joint = limbs(i, 2);
              l.middle = limbs(i, 3);
              l.end = limbs(i, 4);
              l.arm = limbs(i, 5) != 0;
            }
            PointMeasurements r;
            {
              py::gil_scoped_release release;
              r = measure_points(g, labels, lp, joints ? &*joints : nullptr, min_voxels,
                                 knee_min_sin);
            }
            py::array_t<bool> valid(PointMeasurements::n_points);
            py::array_t<std::int64_t> counts(PointMeasurements::n_parts);
            py::array_t<double> lengths(PointMeasurements::n_parts);
            for (int i = 0; i < PointMeasurements::n_points; ++i)
              valid.mutable_at(i) = r.valid[static_cast<size_t>(i)];
            for (int i = 0; i < PointMeasurements::n_parts; ++i) {
              counts.mutable_at(i) = r.counts[static_cast<size_t>(i)];
              lengths.mutable_at(i) = r.lengths[static_cast<size_t>(i)];
            }
            return py::make_tuple(
                r.points, valid, counts, lengths,
                Eigen::VectorXd(Eigen::Map<const Eigen::VectorXd>(
                    r.bend_cos.data(), static_cast<Eigen::Index>(r.bend_cos.size()))));
          },
          py::arg("labels"), py::arg("limbs"), py::arg("joints") = py::none(),
          py::arg("min_voxels") = 3,
          py::arg("knee_min_sin") = std::numeric_limits<double>::quiet_NaN(),
          "Table 2 points from labeled voxels (labeling.hpp measure_points): limbs (L,6) int "
          "rows (upper, lower, joint, middle, end, arm); joints (23,3) or None (shoulders and "
          "hips from the torso border); knee_min_sin NaN: knees from the border only. Returns "
          "(points (23,3) NaN where invalid, valid (23,), counts (10,) int64, lengths (10,) mm "
          "per part NaN unmeasured, bend_cos (L,) NaN unknown). The neck is the caller's.");

  m.def(
      "mean_rows",
      [](const py::array& a) {
        // Only C order: numpy sums an F-ordered or strided array's columns pairwise.
        if (!py::isinstance<py::array_t<double>>(a) || a.ndim() != 2 || a.shape(1) != 3 ||
            !(a.flags() & py::array::c_style))
          throw py::value_error("points: expected a C-contiguous (N, 3) float64 array, got " +
                                std::string(py::str(a.dtype())) + " " + shape_str(a) +
                                ((a.flags() & py::array::c_style) ? "" : " (not C-ordered)"));
        // numpy's p.mean(axis=0) bit for bit: on C-ordered rows an axis-0 reduction is not
        // pairwise, each column is summed from 0.0 in row order, then divided by the count;
        // numpy spends ~15 ns a row on it (its inner loop runs over the 3 columns), this 1.
        const double* p = static_cast<const double*>(a.data());
        const py::ssize_t n = a.shape(0);
        double s[3] = {0.0, 0.0, 0.0};
        for (py::ssize_t i = 0; i < n; ++i)
          for (int d = 0; d < 3; ++d) s[d] += p[3 * i + d];
        const double count = static_cast<double>(n);
        return Eigen::Vector3d(s[0] / count, s[1] / count, s[2] / count);
      },
      py::arg("points"),
      "Column means (3,) of C-contiguous (N, 3) float64 points, equal to "
      "points.mean(axis=0) bit for bit (NaN for N = 0).");
}

}  // namespace voxmocap::bindings
