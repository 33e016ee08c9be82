// fuser_align: registers N scans into one frame with any pcl_fuser method (contract in
// core/cli_args.hpp). Example:
//   fuser_align --method fuser+icp --gt data/poses.txt --out poses.g2o --merged merged.ply data/
//   fuser_align --method icp --init odometry.tum --out refined.txt data/
#include <algorithm>
#include <cstdio>
#include <iostream>
#include <string>

#include "pcl_fuser/core/cli_args.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/metrics.hpp"
#include "pcl_fuser/core/ply_io.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/multiview_registration.hpp"
#include "pcl_fuser/pcl/pcd_io.hpp"
#include "pcl_fuser/core/huge_pages.hpp"
#include "pcl_fuser/core/progress_bar.hpp"
#include "pcl_fuser/core/stage_clock.hpp"
#include "pcl_fuser/core/render_png.hpp"

using namespace pcl_fuser;

namespace {

ScanSequence load_input(const std::vector<std::string>& inputs) {
  if (inputs.size() == 1) return load_scan_folder(inputs[0]);
  return load_scans(inputs);
}

Rgb scan_colour(std::size_t i) {
  static const Rgb palette[] = {{230, 25, 75},  {60, 180, 75},  {255, 225, 25}, {0, 130, 200},
                                {245, 130, 48}, {145, 30, 180}, {70, 240, 240}, {240, 50, 230},
                                {210, 245, 60}, {250, 190, 212}, {0, 128, 128}, {170, 110, 40}};
  return palette[i % (sizeof(palette) / sizeof(palette[0]))];
}

void write_merged(const std::string& path, const ScanSequence& seq, const AlignResult& r) {
  Cloud merged;
  std::vector<Rgb> colours;
  for (std::size_t i = 0; i < seq.size(); ++i) {
    if (!r.registered[i]) continue;
    const Eigen::Matrix4f T = r.poses[i].cast<float>();
    for (const auto& p : seq.clouds[i]) {
      if (!p.allFinite()) continue;
      merged.push_back(T.block<3, 3>(0, 0) * p + T.block<3, 1>(0, 3));
      colours.push_back(scan_colour(i));
    }
  }
  write_ply(path, merged, colours);
}

}  // namespace

int main(int argc, char** argv) {
  reexec_with_huge_pages(argv);
  register_pcd_reader();  // a static library drops pcd_io's self-registration unless called
  return cli::run_cli("fuser_align", [&]() {
    cli::ArgParser args("fuser_align", "register N partially overlapping scans into one common frame");
    args.option("method", "NAME", "fuser+icp | fuser | fuser-df | classical-full | classical-sparse | icp",
                AlignOptions{}.method)
        .option("init", "FILE", "initial poses to refine (method icp): .txt .log .tum .json .g2o .kitti, by scan name or order")
        .option("model", "FILE", "FUSER prior weights (.safetensors); default: the shipped model")
        .option("surrogate", "FILE", "FUSER-DF surrogate weights; default: the shipped model")
        .option("out", "FILE", "write poses; format by extension: .txt .log .tum .json .g2o .kitti")
        .option("gt", "FILE", "ground-truth poses: print the accuracy table (with the identity baseline)")
        .option("reference", "K", "gauge: scan K gets the identity pose", "0")
        .option("threads", "N", "worker threads, 0 = all cores", "0")
        .option("merged", "FILE.ply", "write the merged cloud (one colour per scan)")
        .option("png", "FILE.png", "write a top and side view of the merged cloud")
        .option("voxel", "M", "front-end voxel leaf size in metres (default: the method's)", "0")
        .option("max-points", "N", "cap on points per scan (seeded subsample), 0 = none", "0")
        .option("steps", "N", "FUSER-DF diffusion steps", std::to_string(AlignOptions{}.diffusion_steps))
        .option("seed", "S", "seed for every random choice", "0")
        .flag("timings", "print the wall time of each stage (reading, network, pairs, ...)")
        .flag("quiet", "print nothing but errors")
        .positionals("INPUT", "a folder of scan_*.ply / *.pcd, or two or more cloud files", 1);
    args.parse(argc, argv);
    const bool quiet = args.has("quiet");

    AlignOptions opt;
    opt.method = args.get("method");
    if (args.has("model")) opt.model = args.get("model");
    if (args.has("surrogate")) opt.surrogate = args.get("surrogate");
    opt.reference = args.get_int32("reference");
    opt.threads = args.get_int32("threads");
    opt.voxel = args.get_double("voxel");
    const long long max_points = args.get_int("max-points");
    if (max_points < 0) throw InvalidInput("--max-points must be >= 0");
    opt.max_points_per_cloud = static_cast<std::size_t>(max_points);
    opt.diffusion_steps = args.get_int32("steps");
    const long long seed = args.get_int("seed");
    if (seed < 0) throw InvalidInput("--seed must be >= 0");
    opt.seed = static_cast<std::uint64_t>(seed);
    ProgressBar bar(std::cerr, !quiet);
    StageClock clock;
    opt.progress = [&](const std::string& stage, double f) {
      clock.mark(stage);
      bar.update(stage, f);
    };
    if (args.has("init") && opt.method != "icp")
      throw InvalidInput("--init gives the initial poses of --method icp, not of " + opt.method);
    if (opt.method == "icp" && !args.has("init"))
      throw InvalidInput("--method icp refines initial poses: give them with --init FILE");
    MultiviewRegistration registration(opt);  // validates the options before any file is read
    if (args.has("out")) pose_format_from_path(args.get("out"));  // an unknown format fails before the work

    clock.mark("read");
    const ScanSequence seq = load_input(args.positional());
    clock.mark("setup");
    PoseList gt;
    if (args.has("gt")) {
      std::vector<std::string> missing;
      gt = poses_for_scans(read_poses(args.get("gt")), seq.names, &missing);
      if (!missing.empty()) throw InvalidInput(args.get("gt") + ": no ground-truth pose for scan " + missing.front());
    }

    if (args.has("init")) {
      std::vector<std::string> missing;
      opt.initial_poses = poses_for_scans(read_poses(args.get("init")), seq.names, &missing);
      // Scans the file lacks keep invalid_pose(): method icp places them by FPFH + RANSAC.
      if (missing.size() == seq.size())
        throw InvalidInput(args.get("init") + ": no initial pose for any scan (names do not match, e.g. " +
                           missing.front() + ")");
      if (!missing.empty() && !args.has("quiet"))
        std::cerr << "fuser_align: " << args.get("init") << " has no pose for " << missing.size()
                  << " scan(s) (first: " << missing.front() << "); icp places them by FPFH + RANSAC\n";
      registration.set_options(opt);
    }

    const AlignResult result = registration.align(seq.clouds);
    clock.mark("output");
    bar.finish();
    for (const auto& w : result.warnings)
      if (!quiet) std::cerr << "fuser_align: warning: " << w << "\n";
    for (std::size_t i = 0; i < seq.size(); ++i)
      if (!result.registered[i]) std::cerr << "fuser_align: warning: scan " << seq.names[i] << " could not be registered\n";

    if (args.has("out")) {
      write_poses(args.get("out"), seq.names, result.poses, result.edges);
      const bool any_missing = std::find(result.registered.begin(), result.registered.end(), false) != result.registered.end();
      if (any_missing && pose_format_from_path(args.get("out")) == PoseFormat::Open3DJson)
        std::cerr << "fuser_align: warning: " << args.get("out")
                  << ": unregistered scans have null poses, which Open3D reads as zero matrices\n";
    }
    else if (!quiet) {
      for (std::size_t i = 0; i < seq.size(); ++i) {
        std::printf("%s", seq.names[i].c_str());
        for (int r = 0; r < 4; ++r)
          for (int c = 0; c < 4; ++c) std::printf(" %.9g", result.poses[i](r, c));
        std::printf("\n");
      }
    }
    if (args.has("merged")) write_merged(args.get("merged"), seq, result);
    if (args.has("png")) render_png(args.get("png"), seq.clouds, result.poses, result.registered);

    if (args.has("timings")) std::fprintf(stderr, "fuser_align: stage times: %s\n", clock.summary().c_str());
    if (!quiet) {
      std::printf("method %s: %zu scans, %zu pairwise registrations, %.3f s\n", opt.method.c_str(), seq.size(),
                  result.num_pair_registrations, result.seconds);
      if (!gt.empty()) {
        const auto geometry = compute_gt_geometry(seq.clouds, gt);
        const auto report = evaluate_poses(result.poses, gt, &geometry);
        const auto identity = evaluate_poses(PoseList(seq.size(), Pose::Identity()), gt, &geometry);
        std::printf("%s", format_metrics_table({{opt.method, &report}, {"identity", &identity}}).c_str());
      }
    }
    return 0;
  });
}
