// _pcl_fuser: thin pybind11 layer over the PCL-free front end (MultiviewRegistration), the core
// file formats and the metrics. Clouds come in as (M, 3) float32/float64 numpy arrays, poses go
// out as (N, 4, 4) float64 arrays. The pure-Python package pcl_fuser wraps this module.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <mutex>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/metrics.hpp"
#include "pcl_fuser/core/ply_io.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/multiview_registration.hpp"
#include "pcl_fuser/pcl/pcd_io.hpp"

namespace py = pybind11;
using namespace pcl_fuser;

namespace {

template <typename T>
Cloud copy_points(const py::array& array, const Eigen::Vector3d& offset = Eigen::Vector3d::Zero()) {
  const auto a = array.unchecked<T, 2>();  // honours strides: no contiguity needed
  Cloud cloud;
  cloud.reserve(static_cast<std::size_t>(a.shape(0)));
  for (py::ssize_t k = 0; k < a.shape(0); ++k)
    cloud.emplace_back(static_cast<float>(a(k, 0) - offset.x()), static_cast<float>(a(k, 1) - offset.y()),
                       static_cast<float>(a(k, 2) - offset.z()));
  return cloud;
}

/// Centring offset of a float64 (M, 3) array, computed in double (see centring_offset).
Eigen::Vector3d offset_of_double_array(const py::array& array) {
  const auto a = array.unchecked<double, 2>();
  std::vector<double> xyz;
  xyz.reserve(static_cast<std::size_t>(a.shape(0)) * 3);
  for (py::ssize_t k = 0; k < a.shape(0); ++k)
    for (int d = 0; d < 3; ++d) xyz.push_back(a(k, d));
  return centring_offset(xyz.data(), static_cast<std::size_t>(a.shape(0)));
}

/// (M, 3) float32/float64 array -> Cloud. `what` names the argument in error messages.
/// centre_offset (float64 arrays only): if given, far-away points are centred in double before
/// the float conversion and the offset used is stored there (zero for float32 arrays).
Cloud to_cloud(const py::handle& object, const std::string& what, bool require_finite,
               Eigen::Vector3d* centre_offset = nullptr) {
  if (!py::isinstance<py::array>(object))
    throw InvalidInput(what + ": expected a numpy array of shape (M, 3), got " +
                       std::string(py::str(py::type::of(object).attr("__name__"))));
  const auto array = py::reinterpret_borrow<py::array>(object);
  if (array.ndim() != 2 || array.shape(1) != 3) {
    std::string shape = "(";
    for (py::ssize_t d = 0; d < array.ndim(); ++d)
      shape += (d ? ", " : "") + std::to_string(array.shape(d));
    throw InvalidInput(what + ": expected shape (M, 3), got " + shape + (array.ndim() == 1 ? ",)" : ")"));
  }
  Cloud cloud;
  if (centre_offset) centre_offset->setZero();
  // Equivalence, not identity: an unpickled array carries an equal but distinct dtype object.
  if (py::isinstance<py::array_t<float>>(array))
    cloud = copy_points<float>(array);
  else if (py::isinstance<py::array_t<double>>(array)) {
    Eigen::Vector3d offset = Eigen::Vector3d::Zero();
    if (centre_offset) *centre_offset = offset = offset_of_double_array(array);
    cloud = copy_points<double>(array, offset);
  }
  else
    throw InvalidInput(what + ": dtype must be float32 or float64 (native byte order), got " +
                       std::string(py::str(array.dtype())));
  if (require_finite) {
    if (cloud.empty()) throw InvalidInput(what + " is empty");
    bool any_finite = false;
    for (const auto& p : cloud) any_finite = any_finite || p.allFinite();
    if (!any_finite) throw InvalidInput(what + " has no finite point");
  }
  return cloud;
}

std::vector<Cloud> to_clouds(const py::sequence& clouds, bool require_finite,
                             std::vector<Eigen::Vector3d>* centre_offsets = nullptr) {
  std::vector<Cloud> out;
  out.reserve(clouds.size());
  if (centre_offsets) centre_offsets->assign(clouds.size(), Eigen::Vector3d::Zero());
  for (std::size_t i = 0; i < clouds.size(); ++i)
    out.push_back(to_cloud(clouds[i], "clouds[" + std::to_string(i) + "]", require_finite,
                           centre_offsets ? &(*centre_offsets)[i] : nullptr));
  return out;
}

py::array_t<float> cloud_to_array(const Cloud& cloud) {
  py::array_t<float> out({static_cast<py::ssize_t>(cloud.size()), py::ssize_t{3}});
  auto a = out.mutable_unchecked<2>();
  for (std::size_t k = 0; k < cloud.size(); ++k)
    for (int d = 0; d < 3; ++d) a(k, d) = cloud[k][d];
  return out;
}

template <int R, int C>
py::array_t<double> matrix_to_array(const Eigen::Matrix<double, R, C>& m) {
  py::array_t<double> out({py::ssize_t{R}, py::ssize_t{C}});
  auto a = out.mutable_unchecked<2>();
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) a(r, c) = m(r, c);
  return out;
}

py::array_t<double> poses_to_array(const PoseList& poses) {
  py::array_t<double> out({static_cast<py::ssize_t>(poses.size()), py::ssize_t{4}, py::ssize_t{4}});
  auto a = out.mutable_unchecked<3>();
  for (std::size_t k = 0; k < poses.size(); ++k)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) a(k, r, c) = poses[k](r, c);
  return out;
}

template <int R, int C>
Eigen::Matrix<double, R, C> array_to_matrix(const py::handle& object, const std::string& what) {
  const auto array = py::array_t<double, py::array::forcecast>::ensure(object);
  if (!array || array.ndim() != 2 || array.shape(0) != R || array.shape(1) != C)
    throw InvalidInput(what + ": expected a " + std::to_string(R) + "x" + std::to_string(C) +
                       " array of numbers");
  const auto a = array.template unchecked<2>();
  Eigen::Matrix<double, R, C> m;
  for (int r = 0; r < R; ++r)
    for (int c = 0; c < C; ++c) m(r, c) = a(r, c);
  return m;
}

/// (N, 4, 4) array (any real dtype) -> PoseList; NaN matrices stay NaN (missing poses).
PoseList array_to_poses(const py::handle& object, const std::string& what) {
  const auto array = py::array_t<double, py::array::forcecast>::ensure(object);
  if (!array || array.ndim() != 3 || array.shape(1) != 4 || array.shape(2) != 4)
    throw InvalidInput(what + ": expected an (N, 4, 4) array of numbers");
  const auto a = array.unchecked<3>();
  PoseList poses(static_cast<std::size_t>(a.shape(0)));
  for (py::ssize_t k = 0; k < a.shape(0); ++k)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) poses[k](r, c) = a(k, r, c);
  return poses;
}

py::list edges_to_list(const std::vector<PairEdge>& edges) {
  py::list out;
  for (const auto& e : edges) {
    py::dict d;
    d["i"] = e.i;
    d["j"] = e.j;
    d["T_ij"] = matrix_to_array(e.T_ij);
    d["information"] = matrix_to_array(e.information);
    d["score"] = e.score;
    d["fitness"] = e.fitness;
    d["rmse"] = e.rmse;
    d["accepted"] = e.accepted;
    out.append(std::move(d));
  }
  return out;
}

std::vector<PairEdge> list_to_edges(const py::handle& object) {
  std::vector<PairEdge> edges;
  if (object.is_none()) return edges;
  for (const auto& item : py::reinterpret_borrow<py::sequence>(object)) {
    const auto d = py::reinterpret_borrow<py::dict>(item);
    PairEdge e;
    e.i = d["i"].cast<int>();
    e.j = d["j"].cast<int>();
    e.T_ij = array_to_matrix<4, 4>(d["T_ij"], "edge T_ij");
    if (d.contains("information")) e.information = array_to_matrix<6, 6>(d["information"], "edge information");
    if (d.contains("score")) e.score = d["score"].cast<double>();
    if (d.contains("fitness")) e.fitness = d["fitness"].cast<double>();
    if (d.contains("rmse")) e.rmse = d["rmse"].cast<double>();
    if (d.contains("accepted")) e.accepted = d["accepted"].cast<bool>();
    edges.push_back(e);
  }
  return edges;
}

py::dict result_to_dict(const AlignResult& r) {
  py::dict d;
  d["poses"] = poses_to_array(r.poses);
  d["registered"] = py::cast(std::vector<bool>(r.registered.begin(), r.registered.end()));
  d["converged"] = r.converged();
  d["fitness"] = py::array_t<double>(static_cast<py::ssize_t>(r.fitness.size()), r.fitness.data());
  d["edges"] = edges_to_list(r.edges);
  d["num_pairs"] = r.num_pair_registrations;
  d["seconds"] = r.seconds;
  d["warnings"] = r.warnings;
  return d;
}

/// MultiviewRegistration behind a mutex: one object is not re-entrant, and the GIL is released
/// while it runs, so two Python threads sharing one Registration take turns.
class Engine {
 public:
  explicit Engine(const AlignOptions& options) : registration_(options) {}

  // The GIL is released before taking the mutex: a running align() may need the GIL (progress
  // callback) while another thread waits here.
  void set_options(const AlignOptions& options) {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    registration_.set_options(options);
  }
  AlignOptions options() {
    py::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    return registration_.options();
  }

  py::dict align(const py::sequence& clouds, const py::object& initial_poses) {
    if (py::isinstance<py::str>(clouds) || py::isinstance<py::array>(clouds))
      throw InvalidInput("clouds: expected a list of (M, 3) arrays");
    // Huge coordinates (georeferenced scans, 1e7 m offsets): a float64 scan farther than
    // kCentringDistance is centred in double on its own offset o_i (its rounded mean) before the
    // float conversion, so no precision is lost; the poses are mapped back exactly
    // (uncentre_result: T_i <- Translate(o_ref) T_i Translate(-o_i)). Per-scan offsets, as each
    // scan may live in its own frame; the methods see every scan in its own frame only.
    std::vector<Eigen::Vector3d> offsets;
    std::vector<Cloud> scans = to_clouds(clouds, true, &offsets);
    if (scans.size() < 2)
      throw InvalidInput("need at least two clouds, got " + std::to_string(scans.size()));
    PoseList initial;
    if (!initial_poses.is_none()) {
      initial = array_to_poses(initial_poses, "initial_poses");
      // The scans reach the engine centred (scan_i - o_i): their initial poses must follow.
      for (std::size_t i = 0; i < initial.size() && i < offsets.size(); ++i)
        initial[i].topRightCorner<3, 1>() += initial[i].topLeftCorner<3, 3>() * offsets[i];
    }
    AlignResult result;
    {
      py::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      AlignOptions o = registration_.options();
      if (!initial_poses.is_none() || !o.initial_poses.empty()) {
        o.initial_poses = std::move(initial);  // per call: a reused Registration keeps none
        registration_.set_options(o);
      }
      result = registration_.align(scans);
      uncentre_result(result, offsets, registration_.options().reference);
      const std::string centred = centring_warning(offsets);
      if (uses_network(registration_.options().method) && !centred.empty())
        result.warnings.insert(result.warnings.begin(), centred);
    }
    return result_to_dict(result);
  }

 private:
  std::mutex mutex_;
  MultiviewRegistration registration_;
};

}  // namespace

PYBIND11_MODULE(_pcl_fuser, m) {
  m.doc() = "pcl_fuser native module (use the pcl_fuser package, not this module directly)";
#ifdef PCL_FUSER_VERSION
  m.attr("__version__") = PCL_FUSER_VERSION;
#else
  m.attr("__version__") = "unknown";
#endif
  register_pcd_reader();

  // FileError derives from InvalidInput: both become ValueError with the same message.
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const InvalidInput& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    }
  });

  py::class_<AlignOptions>(m, "Options", "AlignOptions of the C++ front end (see core/result.hpp).")
      .def(py::init<>())
      .def_readwrite("method", &AlignOptions::method)
      .def_readwrite("model", &AlignOptions::model)
      .def_readwrite("surrogate", &AlignOptions::surrogate)
      .def_readwrite("reference", &AlignOptions::reference)
      .def_readwrite("threads", &AlignOptions::threads)
      .def_readwrite("voxel", &AlignOptions::voxel)
      .def_readwrite("max_points_per_cloud", &AlignOptions::max_points_per_cloud)
      .def_readwrite("diffusion_steps", &AlignOptions::diffusion_steps)
      .def_readwrite("diffusion_noise", &AlignOptions::diffusion_noise)
      .def_readwrite("seed", &AlignOptions::seed)
      .def_readwrite("max_iterations", &AlignOptions::max_iterations)
      .def_readwrite("max_correspondence_distance", &AlignOptions::max_correspondence_distance)
      .def_readwrite("progress", &AlignOptions::progress);

  py::class_<Engine>(m, "Engine", "A MultiviewRegistration that keeps its models loaded.")
      .def(py::init<const AlignOptions&>(), py::arg("options"))
      .def("set_options", &Engine::set_options, py::arg("options"))
      .def_property_readonly("options", &Engine::options)
      .def("align", &Engine::align, py::arg("clouds"), py::arg("initial_poses") = py::none(),
           "Registers a list of (M, 3) arrays (initial_poses: (N, 4, 4), method icp); returns a dict "
           "(poses, registered, converged, fitness, edges, num_pairs, seconds, warnings). Releases "
           "the GIL while it runs.");

  m.def("available_methods", &available_methods, "Registration methods this build offers.");
  m.def("default_model_path", &default_model_path, py::arg("role") = "prior",
        "Path of the shipped model for a role ('prior' or 'surrogate'); ValueError if none.");

  m.def("load_cloud", [](const std::string& path) { return cloud_to_array(load_cloud(path)); },
        py::arg("path"), "Reads a .ply or .pcd file into an (M, 3) float32 array.");
  m.def("write_ply",
        [](const std::string& path, const py::handle& points) {
          write_ply(path, to_cloud(points, "points", false));
        },
        py::arg("path"), py::arg("points"), "Writes an (M, 3) array as a binary PLY.");
  m.def("load_scan_folder",
        [](const std::string& dir) {
          ScanSequence seq = load_scan_folder(dir);
          py::list clouds;
          for (const auto& c : seq.clouds) clouds.append(cloud_to_array(c));
          return py::make_tuple(seq.names, clouds);
        },
        py::arg("dir"), "Scans of a data folder (scan_*.ply, else *.ply/*.pcd): (names, clouds).");

  m.def("read_poses",
        [](const std::string& path) {
          PoseFileData data = read_poses(path);
          py::dict d;
          d["names"] = data.names;
          d["poses"] = poses_to_array(data.poses);
          d["edges"] = edges_to_list(data.edges);
          d["timestamps"] = data.timestamps;
          return d;
        },
        py::arg("path"));
  m.def("write_poses",
        [](const std::string& path, const std::vector<std::string>& names,
           const py::handle& poses, const py::handle& edges) {
          write_poses(path, names, array_to_poses(poses, "poses"), list_to_edges(edges));
        },
        py::arg("path"), py::arg("names"), py::arg("poses"), py::arg("edges") = py::none());

  m.def("write_tum",
        [](const std::string& path, const py::handle& poses, const std::vector<double>& timestamps) {
          write_tum(path, array_to_poses(poses, "poses"), timestamps);
        },
        py::arg("path"), py::arg("poses"), py::arg("timestamps") = std::vector<double>{});

  m.def("write_kitti",
        [](const std::string& path, const py::handle& poses) { write_kitti(path, array_to_poses(poses, "poses")); },
        py::arg("path"), py::arg("poses"));

  m.def("evaluate",
        [](const py::handle& pred, const py::handle& gt, const py::handle& clouds) {
          const PoseList p = array_to_poses(pred, "pred_poses");
          const PoseList g = array_to_poses(gt, "gt_poses");
          MetricsReport report;
          if (clouds.is_none()) {
            report = evaluate_poses(p, g);
          } else {
            const std::vector<Cloud> c =
                to_clouds(py::reinterpret_borrow<py::sequence>(clouds), false);
            py::gil_scoped_release release;
            report = evaluate_poses(p, g, c);
          }
          return report.to_json().dump();
        },
        py::arg("pred_poses"), py::arg("gt_poses"), py::arg("clouds") = py::none(),
        "Metrics report as a JSON string.");
}
