// Bindings of the twist body model (body_model.hpp) and the iterated EKF (ekf.hpp).
// The Python-facing classes voxmocap.BodyModel / voxmocap.PoseFilter wrap these.
#include <sstream>

#include "common.hpp"
#include "voxmocap/body_model.hpp"
#include "voxmocap/ekf.hpp"

namespace voxmocap::bindings {

namespace {

using body::Data;
using body::FilterConfig;
using body::Model;
using body::PoseFilter;
using body::UpdateResult;

Eigen::VectorXd as_state(const Model& model, const Eigen::Ref<const Eigen::VectorXd>& x) {
  body::check_state(model, x);
  return x;
}

void check_vector(const Eigen::Ref<const Eigen::VectorXd>& v, long n, const char* what) {
  if (v.size() != n) {
    std::ostringstream m;
    m << what << ": expected shape (" << n << ",), got (" << v.size() << ",)";
    throw std::invalid_argument(m.str());
  }
}

Model make_model(const Eigen::Ref<const Eigen::VectorXd>& torso_size,
                 const Eigen::Ref<const Eigen::VectorXd>& lengths,
                 const Eigen::Ref<const Eigen::VectorXd>& radii, int orientation) {
  const body::SkeletonTable& table = body::mikic_skeleton();
  const long np = static_cast<long>(table.parts.size());
  check_vector(torso_size, 3, "torso_size");
  check_vector(lengths, np, "lengths");
  check_vector(radii, np, "radii");
  body::Dimensions d;
  d.torso_size = torso_size;
  d.length.assign(lengths.data(), lengths.data() + np);
  d.radius.assign(radii.data(), radii.data() + np);
  return Model(table, d, orientation);
}

std::vector<std::string> names_of(const body::SkeletonTable& t, int which) {
  std::vector<std::string> out;
  if (which == 0)
    for (const auto& p : t.parts) out.push_back(p.name);
  if (which == 1)
    for (const auto& p : t.points) out.push_back(p.name);
  if (which == 2)
    for (const auto& a : t.axes) out.push_back(a.name);
  if (which == 3)
    for (const auto& j : t.joints) out.push_back(j.name);
  if (which == 4)
    for (const auto& a : t.axes) out.push_back(a.group);
  return out;
}

RowMatrixX3d stack(const std::vector<Eigen::Vector3d>& v) {
  RowMatrixX3d out(static_cast<long>(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) out.row(static_cast<long>(i)) = v[i].transpose();
  return out;
}

}  // namespace

void bind_body(py::module_& m) {
  const auto& table = body::mikic_skeleton();
  m.attr("BODY_PART_NAMES") = names_of(table, 0);
  m.attr("BODY_POINT_NAMES") = names_of(table, 1);
  m.attr("BODY_ANGLE_NAMES") = names_of(table, 2);
  m.attr("BODY_JOINT_NAMES") = names_of(table, 3);
  m.attr("BODY_ANGLE_GROUPS") = names_of(table, 4);
  {
    RowMatrixX3d omega(static_cast<long>(table.axes.size()), 3);
    Eigen::MatrixXd limits(static_cast<long>(table.axes.size()), 2);
    for (size_t a = 0; a < table.axes.size(); ++a) {
      omega.row(static_cast<long>(a)) = table.axes[a].omega.transpose();
      limits(static_cast<long>(a), 0) = table.axes[a].lower_deg;
      limits(static_cast<long>(a), 1) = table.axes[a].upper_deg;
    }
    m.attr("BODY_AXIS_OMEGA") = omega;
    m.attr("BODY_AXIS_LIMITS_DEG") = limits;
  }

  m.def(
      "body_default_dimensions",
      [](double height_mm) {
        const body::Dimensions d = body::default_dimensions(height_mm);
        const long n = static_cast<long>(d.length.size());
        const Eigen::VectorXd lengths = Eigen::Map<const Eigen::VectorXd>(d.length.data(), n);
        const Eigen::VectorXd radii = Eigen::Map<const Eigen::VectorXd>(d.radius.data(), n);
        return py::make_tuple(Eigen::Vector3d(d.torso_size), lengths, radii);
      },
      py::arg("height_mm") = 1750.0,
      "(torso_size (3,), lengths (10,), radii (10,)) in mm for a standing height in mm.");

  py::class_<Model>(
      m, "BodyModelCore",
      "Twist body model (Sec. 5) over the paper's skeleton table; see voxmocap.BodyModel.")
      .def(py::init(&make_model), py::arg("torso_size"), py::arg("lengths"), py::arg("radii"),
           py::arg("orientation") = 1)
      .def_property_readonly("orientation", &Model::orientation)
      .def_property_readonly("state_size", &Model::state_size)
      .def_property_readonly("error_state_size", &Model::error_state_size)
      .def_property_readonly("n_points", &Model::n_points)
      .def_property_readonly("n_parts", &Model::n_parts)
      .def_property_readonly("lower", [](const Model& mo) { return Eigen::VectorXd(mo.lower()); })
      .def_property_readonly("upper", [](const Model& mo) { return Eigen::VectorXd(mo.upper()); })
      .def("with_orientation", &Model::with_orientation, py::arg("orientation"))
      .def("joint_positions", [](const Model& mo) { return stack(mo.joint_positions()); })
      .def("axis_points", [](const Model& mo) { return stack(mo.axis_point()); })
      .def("point_reference", [](const Model& mo) { return stack(mo.point_reference()); })
      .def("part_chain", &Model::part_chain, py::arg("part_index"))
      .def(
          "mirror_axes",
          [](const Model& mo) {
            std::vector<int> axis, sign;
            for (int a = 0; a < mo.n_axes(); ++a) {
              axis.push_back(mo.mirror_axis(a));
              sign.push_back(mo.mirror_sign(a));
            }
            return py::make_tuple(axis, sign);
          },
          "(mirror axis a*, sign s_a) per axis: the Sec. 7.3 correspondence theta'_a = s_a "
          "theta_{a*}.")
      .def(
          "points",
          [](const Model& mo, const Eigen::Ref<const Eigen::VectorXd>& x) {
            Data d(mo);
            body::forward_kinematics(mo, d, x);
            return d.points;
          },
          py::arg("state"), py::call_guard<py::gil_scoped_release>())
      .def(
          "jacobian",
          [](const Model& mo, const Eigen::Ref<const Eigen::VectorXd>& x) {
            Data d(mo);
            body::forward_kinematics(mo, d, x);
            RowMatrixXd J(3 * mo.n_points(), mo.state_size());
            body::jacobian_state(mo, d, x, J);
            return J;
          },
          py::arg("state"), py::call_guard<py::gil_scoped_release>())
      .def(
          "jacobian_error_state",
          [](const Model& mo, const Eigen::Ref<const Eigen::VectorXd>& x) {
            Data d(mo);
            body::forward_kinematics(mo, d, x);
            RowMatrixXd J(3 * mo.n_points(), mo.error_state_size());
            body::jacobian_error_state(mo, d, J);
            return J;
          },
          py::arg("state"), py::call_guard<py::gil_scoped_release>(),
          "d points / d [t0, delta phi (world rotation vector), theta], (69, 22).")
      .def(
          "part_poses",
          [](const Model& mo, const Eigen::Ref<const Eigen::VectorXd>& x) {
            const Eigen::VectorXd xs = as_state(mo, x);
            Data d(mo);
            body::forward_kinematics(mo, d, xs);
            py::array_t<double> out(
                {static_cast<py::ssize_t>(mo.n_parts()), py::ssize_t{4}, py::ssize_t{4}});
            auto o = out.mutable_unchecked<3>();
            for (int k = 0; k < mo.n_parts(); ++k) {
              const Eigen::Matrix4d T = body::part_pose(mo, d, k);
              for (int r = 0; r < 4; ++r)
                for (int c = 0; c < 4; ++c) o(k, r, c) = T(r, c);
            }
            return out;
          },
          py::arg("state"))
      .def(
          "points_on_part",
          [](const Model& mo, int k, const Eigen::Ref<const RowMatrixX3d>& local,
             const Eigen::Ref<const Eigen::VectorXd>& x) {
            if (!local.allFinite())
              throw std::invalid_argument("local_points: contains NaN or infinite values");
            Data d(mo);
            body::forward_kinematics(mo, d, x);
            const Eigen::Matrix4d T = body::part_pose(mo, d, k);
            RowMatrixX3d out(local.rows(), 3);
            out.noalias() = local * T.topLeftCorner<3, 3>().transpose();
            out.rowwise() += T.topRightCorner<3, 1>().transpose();
            return out;
          },
          py::arg("part_index"), py::arg("local_points"), py::arg("state"),
          py::call_guard<py::gil_scoped_release>());

  py::class_<FilterConfig>(m, "FilterConfig", "Settings of the iterated EKF (ekf.hpp).")
      .def(py::init([](const Model& mo) { return body::default_filter_config(mo); }),
           py::arg("model"))
      .def_readwrite("process_std", &FilterConfig::process_std)
      .def_readwrite("measurement_std", &FilterConfig::measurement_std)
      .def_readwrite("max_iterations", &FilterConfig::max_iterations)
      .def_readwrite("tolerance_angle", &FilterConfig::tolerance_angle)
      .def_readwrite("tolerance_translation", &FilterConfig::tolerance_translation)
      .def_readwrite("gate_chi2", &FilterConfig::gate_chi2)
      .def_readwrite("max_damping_steps", &FilterConfig::max_damping_steps)
      .def_readwrite("finite_difference_jacobian", &FilterConfig::finite_difference_jacobian);

  py::class_<UpdateResult>(m, "FilterUpdate", "Outcome of one PoseFilter.update().")
      .def_readonly("state", &UpdateResult::state)
      .def_readonly("innovation", &UpdateResult::innovation)
      .def_readonly("residual", &UpdateResult::residual)
      .def_readonly("mahalanobis", &UpdateResult::mahalanobis)
      .def_readonly("used", &UpdateResult::used)
      .def_readonly("nis", &UpdateResult::nis)
      .def_readonly("nis_dof", &UpdateResult::nis_dof)
      .def_readonly("iterations", &UpdateResult::iterations)
      .def_readonly("converged", &UpdateResult::converged)
      .def_readonly("fit_error", &UpdateResult::fit_error)
      .def_readonly("cost", &UpdateResult::cost);

  py::class_<PoseFilter>(m, "PoseFilterCore", "Iterated EKF of Sec. 6.1; see voxmocap.PoseFilter.")
      .def(py::init<const Model&, const FilterConfig&>(), py::arg("model"), py::arg("config"))
      .def_property_readonly("model", &PoseFilter::model)
      .def_property("config", &PoseFilter::config, &PoseFilter::set_config)
      .def_property(
          "orientation", [](const PoseFilter& f) { return f.model().orientation(); },
          &PoseFilter::set_orientation)
      .def("reset", &PoseFilter::reset, py::arg("state"), py::arg("P"))
      .def("predict", &PoseFilter::predict)
      .def(
          "update",
          [](PoseFilter& f, const Eigen::Ref<const RowMatrixX3d>& z,
             const Eigen::Ref<const body::ArrayXb>& valid,
             const Eigen::Ref<const Eigen::VectorXd>& sigma) { return f.update(z, valid, sigma); },
          py::arg("z"), py::arg("valid"), py::arg("sigma"),
          py::call_guard<py::gil_scoped_release>())
      .def_property_readonly("state", [](const PoseFilter& f) { return f.state(); })
      .def_property_readonly("rotation",
                             [](const PoseFilter& f) { return Eigen::Matrix3d(f.rotation()); })
      .def_property_readonly("covariance",
                             [](const PoseFilter& f) { return Eigen::MatrixXd(f.covariance()); });
}

}  // namespace voxmocap::bindings
