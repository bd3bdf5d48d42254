// Limb search against the voxels (limb_search.hpp); see python/voxmocap/limb_search.py.
#include "common.hpp"
#include "voxmocap/limb_search.hpp"

namespace voxmocap::bindings {

namespace {

using limbs::Evidence;
using limbs::LimbSpec;
using limbs::Obstacles;
using limbs::SearchParams;
using U8Grid = py::array_t<std::uint8_t, py::array::c_style | py::array::forcecast>;

struct Inputs {
  LimbSpec limb;
  Evidence evidence;
  Obstacles obstacles;
  SearchParams params;
};

Inputs make_inputs(const py::tuple& points, const std::vector<int>& upper_axes,
                   const std::vector<int>& lower_axes, const Eigen::Vector2d& radii,
                   const U8Grid& near, const Eigen::Vector3i& lo, const Eigen::Vector3d& origin,
                   double voxel_size, const Eigen::Matrix4d& torso, const Eigen::Vector3d& half,
                   const Eigen::Vector3d& head, double head_radius,
                   const Eigen::Ref<const RowMatrixXd>& others, double empty_weight,
                   double torso_weight, int grid, int keep, double stay_weight) {
  if (near.ndim() != 3) throw py::value_error("near: expected a 3-D uint8 array");
  if (points.size() != 3) throw py::value_error("points: expected (joint, middle, end)");
  if (others.rows() > 0 && others.cols() != 7)
    throw py::value_error("others: expected shape (K, 7): a (3), b (3), radius");
  Inputs in;
  in.limb.joint = points[0].cast<int>();
  in.limb.middle = points[1].cast<int>();
  in.limb.end = points[2].cast<int>();
  in.limb.upper_axes = upper_axes;
  in.limb.lower_axes = lower_axes;
  in.limb.upper_radius = radii(0);
  in.limb.lower_radius = radii(1);
  in.evidence.origin = origin;
  in.evidence.voxel_size = voxel_size;
  in.evidence.lo = lo;
  in.evidence.shape =
      Eigen::Vector3i(static_cast<int>(near.shape(0)), static_cast<int>(near.shape(1)),
                      static_cast<int>(near.shape(2)));
  in.evidence.near = near.data();
  in.obstacles.torso = torso;
  in.obstacles.torso_half = half;
  in.obstacles.head = head;
  in.obstacles.head_radius = head_radius;
  for (Eigen::Index k = 0; k < others.rows(); ++k)
    in.obstacles.limbs.push_back(
        {others.block<1, 3>(k, 0).transpose(), others.block<1, 3>(k, 3).transpose(), others(k, 6)});
  in.params.empty_weight = empty_weight;
  in.params.torso_weight = torso_weight;
  in.params.grid = grid;
  in.params.keep = keep;
  in.params.stay_weight = stay_weight;
  if (!(half.array() > 0).all()) throw py::value_error("torso_half: expected positive sizes");
  return in;
}

}  // namespace

void bind_limb(py::module_& m) {
  m.def(
      "search_limb",
      [](const body::Model& model, const Eigen::VectorXd& x0, const py::tuple& points,
         const std::vector<int>& upper_axes, const std::vector<int>& lower_axes,
         const Eigen::Vector2d& radii, const U8Grid& near, const Eigen::Vector3i& lo,
         const Eigen::Vector3d& origin, double voxel_size,
         const Eigen::Ref<const RowMatrixX3d>& pool, const Eigen::Matrix4d& torso,
         const Eigen::Vector3d& half, const Eigen::Vector3d& head, double head_radius,
         const Eigen::Ref<const RowMatrixXd>& others, double empty_weight, double torso_weight,
         int grid, int keep, double stay_weight, bool search, bool keep_start, double torso_empty,
         double hand_empty) {
        Inputs in = make_inputs(points, upper_axes, lower_axes, radii, near, lo, origin, voxel_size,
                                torso, half, head, head_radius, others, empty_weight, torso_weight,
                                grid, keep, stay_weight);
        in.params.keep_start = keep_start;
        in.params.torso_empty = torso_empty;
        in.params.hand_empty = hand_empty;
        const RowMatrixX3d pool_copy = pool;
        limbs::SearchResult r;
        {
          py::gil_scoped_release release;
          if (search) {
            r = limbs::search_limb(model, x0, in.limb, in.evidence, pool_copy, in.obstacles,
                                   in.params);
          } else {
            r.state = x0;
            r.score = r.start = limbs::limb_score(model, x0, in.limb, in.evidence, pool_copy,
                                                  in.obstacles, in.params);
          }
        }
        return py::make_tuple(r.state, r.score, r.start);
      },
      py::arg("model"), py::arg("state"), py::arg("points"), py::arg("upper_axes"),
      py::arg("lower_axes"), py::arg("radii"), py::arg("near"), py::arg("lo"), py::arg("origin"),
      py::arg("voxel_size"), py::arg("pool"), py::arg("torso"), py::arg("torso_half"),
      py::arg("head"), py::arg("head_radius"), py::arg("others"), py::arg("empty_weight"),
      py::arg("torso_weight"), py::arg("grid"), py::arg("keep"), py::arg("stay_weight"),
      py::arg("search") = true, py::arg("keep_start") = false, py::arg("torso_empty") = 0.0,
      py::arg("hand_empty") = 1.0,
      "Limb search (limb_search.hpp) -> (state, score, start score); search=False scores the "
      "given state only; keep_start also searches the lower part under the start's upper "
      "direction; torso_empty: how much a lower-part sample in a near cell of value 2 (next "
      "to the torso's hull only) counts as empty; hand_empty: how much an empty sample on the "
      "hand (the lower part's last 0.4) counts. See voxmocap.limb_search.");

  m.def(
      "near_grid",
      [](const Eigen::Ref<const limbs::RowMatrixX3l>& indices) {
        limbs::NearGrid g;
        {
          py::gil_scoped_release release;
          g = limbs::near_grid(indices);
        }
        py::array_t<std::uint8_t> near({g.shape.x(), g.shape.y(), g.shape.z()});
        std::copy(g.near.begin(), g.near.end(), near.mutable_data());
        const Eigen::Matrix<std::int64_t, 3, 1> lo = g.lo;
        return py::make_tuple(near, lo);
      },
      py::arg("indices"),
      "(M, 3) int64 voxel indices -> (near (uint8 3-D), lo (3,)): their occupancy one cell "
      "larger all round, dilated by the 3x3x3 cube (cell index = voxel index - lo). "
      "ValueError when M = 0.");

  m.def(
      "limb_pool",
      [](const Eigen::Ref<const RowMatrixX3d>& centers, const Eigen::Vector3d& joint, double reach,
         const Eigen::Matrix4d& torso, double torso_a, double torso_b, double torso_half_length,
         const Eigen::Vector3d& head, double head_reach,
         const Eigen::Ref<const RowMatrixXd>& others) {
        if (others.rows() > 0 && others.cols() != 7)
          throw py::value_error("others: expected shape (K, 7): a (3), b (3), radius");
        if (!(torso_a > 0.0 && torso_b > 0.0))
          throw py::value_error("torso_a, torso_b: expected positive semi-axes");
        limbs::PoolRegion region;
        region.joint = joint;
        region.reach = reach;
        region.torso = torso;
        region.torso_a = torso_a;
        region.torso_b = torso_b;
        region.torso_half_length = torso_half_length;
        region.head = head;
        region.head_reach = head_reach;
        for (Eigen::Index k = 0; k < others.rows(); ++k)
          region.limbs.push_back({others.block<1, 3>(k, 0).transpose(),
                                  others.block<1, 3>(k, 3).transpose(), others(k, 6)});
        py::gil_scoped_release release;
        return limbs::limb_pool(centers, region);
      },
      py::arg("centers"), py::arg("joint"), py::arg("reach"), py::arg("torso"), py::arg("torso_a"),
      py::arg("torso_b"), py::arg("torso_half_length"), py::arg("head"), py::arg("head_reach"),
      py::arg("others"),
      "The voxel centres (N, 3) mm a limb may explain, in their order: within reach of the "
      "joint, outside the torso's elliptic cylinder (semi-axes torso_a, torso_b in its part "
      "frame x, y; |z| <= torso_half_length), the head's sphere (head_reach) and the other "
      "limbs' parts (others: (K, 7) rows a, b, radius). See voxmocap.limb_search.");
}

}  // namespace voxmocap::bindings
