// fuser_eval --data DIR --pred FILE [--json OUT] [--reference K] [--quiet]
//
// Scores predicted poses against a data folder's ground truth (DIR/poses.txt) with the metrics of
// metrics.hpp, and prints them beside the identity-pose baseline (every scan left where its
// sensor frame puts it). --pred takes any pose format by extension (pose_io.hpp); poses are
// matched to DIR's scans by name, or by order for formats without names. Scans without a
// predicted pose count as failed pairs. --reference K gauge-fixes the poses written to --json
// (the metrics use relative poses and do not depend on it).
// Exit codes: 0 ok, 2 bad input, 1 internal error (cli_args.hpp).
#include <iostream>
#include <nlohmann/json.hpp>

#include "pcl_fuser/core/cli_args.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/metrics.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/pcl/pcd_io.hpp"

using namespace pcl_fuser;

namespace {

nlohmann::json poses_json(const PoseList& poses) {
  nlohmann::json a = nlohmann::json::array();
  for (const Pose& T : poses) {
    if (!is_valid_pose(T)) {
      a.push_back(nullptr);
      continue;
    }
    nlohmann::json m = nlohmann::json::array();
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) m.push_back(T(r, c));
    a.push_back(m);
  }
  return a;
}

int run(int argc, char** argv) {
  cli::ArgParser args("fuser_eval", "Scores predicted scan poses against a data folder's ground truth (and the identity baseline).");
  args.option("data", "DIR", "data folder: scans + poses.txt (ground truth)", "", true)
      .option("pred", "FILE", "predicted poses (.txt .log .tum .json .g2o .kitti)", "", true)
      .option("json", "OUT", "also write the metrics (both columns, every pair) as JSON")
      .option("reference", "K", "gauge of the poses written to --json: T_K = I", "0")
      .flag("quiet", "do not print the table")
      .positionals("", "", 0, 0);
  args.parse(argc, argv);

  register_pcd_reader();
  const std::string data_dir = args.get("data");
  const std::string pred_path = args.get("pred");
  const ScanSequence seq = load_scan_folder(data_dir);
  const PoseList gt = load_ground_truth(data_dir, seq.names);
  const long long ref = args.get_int("reference");
  if (ref < 0 || static_cast<std::size_t>(ref) >= seq.size())
    throw InvalidInput("--reference " + std::to_string(ref) + " out of range (the data has " +
                       std::to_string(seq.size()) + " scans)");

  const PoseFileData file = read_poses(pred_path);
  std::vector<std::string> missing;
  const PoseList pred = poses_for_scans(file, seq.names, &missing);
  if (!missing.empty() && missing.size() == seq.size())
    throw InvalidInput(pred_path + ": none of the " + std::to_string(seq.size()) + " scans of " + data_dir +
                       " has a pose in this file (names like '" + seq.names.front() + "' expected)");
  if (!missing.empty()) {
    std::string list;
    for (const auto& m : missing) list += (list.empty() ? "" : ", ") + m;
    std::cerr << "fuser_eval: warning: no predicted pose for " << missing.size()
              << " scan(s) (scored as failed): " << list << "\n";
  }

  const MetricsOptions options;
  const GroundTruthGeometry geometry = compute_gt_geometry(seq.clouds, gt, options);
  const MetricsReport rep = evaluate_poses(pred, gt, &geometry, options);
  const PoseList identity(seq.size(), Pose::Identity());
  const MetricsReport base = evaluate_poses(identity, gt, &geometry, options);

  if (!args.has("quiet")) {
    std::cout << "data: " << data_dir << " (" << seq.size() << " scans)\npred: " << pred_path << "\n\n";
    std::cout << format_metrics_table({{"prediction", &rep}, {"identity", &base}});
  }
  if (args.has("json")) {
    nlohmann::json j;
    j["data"] = data_dir;
    j["pred"] = pred_path;
    j["reference"] = ref;
    j["scans"] = seq.names;
    j["missing_predictions"] = missing;
    j["prediction"] = rep.to_json();
    j["identity"] = base.to_json();
    j["poses"] = poses_json(se3::gauge_fix(pred, static_cast<std::size_t>(ref)));
    j["gt_poses"] = poses_json(se3::gauge_fix(gt, static_cast<std::size_t>(ref)));
    io::write_file_atomic(args.get("json"), j.dump(2) + "\n");
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  return cli::run_cli("fuser_eval", [&] { return run(argc, argv); });
}
