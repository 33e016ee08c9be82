// fuser_eval end to end: tables, JSON, pose formats, name/order matching, exit codes.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sys/wait.h>

#include "foundation_test_util.hpp"
#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/ply_io.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;
using test_util::TempDir;

namespace {

struct EvalRun {
  int code = -1;
  std::string out, err;
};

EvalRun run_eval(const std::string& args, const TempDir& dir) {
  const std::string out = dir.file("stdout.txt"), err = dir.file("stderr.txt");
  const std::string cmd = std::string(PCL_FUSER_BIN_DIR) + "/fuser_eval " + args + " >" + out + " 2>" + err;
  const int status = std::system(cmd.c_str());
  EvalRun r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  r.out = io::read_file(out);
  r.err = io::read_file(err);
  return r;
}

// A data folder: 4 scans of one random box surface seen from different poses.
struct Data {
  std::vector<std::string> names;
  PoseList gt;
};

Data make_data(const std::string& dir) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 2.0f);
  Cloud world;
  for (int k = 0; k < 4000; ++k) {
    Eigen::Vector3f p(u(rng), u(rng), u(rng));
    p[k % 3] = (k % 2) ? 0.0f : 2.0f;  // on the box faces
    world.push_back(p);
  }
  Data d;
  for (int s = 0; s < 4; ++s) {
    const Pose T = test_util::random_pose(rng, 0.5, 0.5);
    const Pose Ti = se3::inverse(T);
    Cloud local;
    for (const auto& p : world) local.push_back((Ti.topLeftCorner<3, 3>() * p.cast<double>() + Ti.topRightCorner<3, 1>()).cast<float>());
    d.names.push_back("scan_00" + std::to_string(s));
    d.gt.push_back(T);
    write_ply(dir + "/" + d.names.back() + ".ply", local);
  }
  std::vector<std::string> file_names;
  for (const auto& n : d.names) file_names.push_back(n + ".ply");
  write_pose_text(dir + "/poses.txt", file_names, d.gt);
  return d;
}

}  // namespace

TEST(FuserEval, GroundTruthAsPredictionBeatsIdentity) {
  TempDir dir;
  std::filesystem::create_directories(dir.file("data"));
  const Data d = make_data(dir.file("data"));
  // Predictions in another gauge and another format (.json with names, in shuffled order).
  std::mt19937 rng(9);
  const Pose G = test_util::random_pose(rng);
  PoseList pred;
  std::vector<std::string> names;
  for (int k : {2, 0, 3, 1}) {
    pred.push_back(G * d.gt[k]);
    names.push_back(d.names[k]);
  }
  write_poses(dir.file("pred.json"), names, pred);
  const EvalRun r = run_eval("--data " + dir.file("data") + " --pred " + dir.file("pred.json") + " --json " + dir.file("m.json"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("prediction"), std::string::npos);
  EXPECT_NE(r.out.find("identity"), std::string::npos);
  EXPECT_NE(r.out.find("RR %"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(io::read_file(dir.file("m.json")));
  EXPECT_DOUBLE_EQ(j["prediction"]["all"]["rr"].get<double>(), 100.0);
  EXPECT_LT(j["prediction"]["all"]["mean_re_deg"].get<double>(), 1e-6);
  EXPECT_EQ(j["prediction"]["all"]["num_pairs"], 6);
  EXPECT_GT(j["identity"]["all"]["mean_re_deg"].get<double>(), 1.0);
  EXPECT_TRUE(j.contains("poses"));
  // The poses in the JSON are gauge-fixed to --reference (0): the first is the identity.
  EXPECT_NEAR(j["poses"][0][0].get<double>(), 1.0, 1e-12);
  EXPECT_NEAR(j["poses"][0][3].get<double>(), 0.0, 1e-12);
}

TEST(FuserEval, UnnamedFormatsMatchByOrderAndMissingScansFail) {
  TempDir dir;
  std::filesystem::create_directories(dir.file("data"));
  const Data d = make_data(dir.file("data"));
  write_poses(dir.file("pred.tum"), {}, d.gt);
  EvalRun r = run_eval("--data=" + dir.file("data") + " --pred=" + dir.file("pred.tum") + " --json " + dir.file("m.json") + " --quiet", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_TRUE(r.out.empty());
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(io::read_file(dir.file("m.json")))["prediction"]["all"]["rr"].get<double>(), 100.0);
  // A .txt that lacks one scan: warning, the 3 pairs of that scan fail.
  write_pose_text(dir.file("part.txt"), {d.names[0], d.names[1], d.names[2]}, {d.gt[0], d.gt[1], d.gt[2]});
  r = run_eval("--data " + dir.file("data") + " --pred " + dir.file("part.txt") + " --json " + dir.file("m.json"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.err.find("warning"), std::string::npos);
  EXPECT_NE(r.err.find("scan_003"), std::string::npos);
  const nlohmann::json j = nlohmann::json::parse(io::read_file(dir.file("m.json")));
  EXPECT_EQ(j["prediction"]["all"]["num_failed_pairs"], 3);
  EXPECT_DOUBLE_EQ(j["prediction"]["all"]["rr"].get<double>(), 50.0);
}

TEST(FuserEval, BadInputExitsWith2) {
  TempDir dir;
  std::filesystem::create_directories(dir.file("data"));
  const Data d = make_data(dir.file("data"));
  write_poses(dir.file("pred.txt"), d.names, d.gt);
  const std::string ok = "--data " + dir.file("data") + " --pred " + dir.file("pred.txt");
  EvalRun r = run_eval("--data " + dir.file("data") + " --pred " + dir.file("missing.txt"), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("fuser_eval: error: "), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("missing.txt"), std::string::npos) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;  // one line
  EXPECT_EQ(run_eval(ok + " --bogus", dir).code, 2);
  EXPECT_EQ(run_eval(ok + " --reference 4", dir).code, 2);
  EXPECT_EQ(run_eval(ok + " --reference x", dir).code, 2);
  EXPECT_EQ(run_eval("--pred " + dir.file("pred.txt"), dir).code, 2);
  EXPECT_EQ(run_eval(ok + " extra", dir).code, 2);
  EXPECT_EQ(run_eval("--data " + dir.file("nodata") + " --pred " + dir.file("pred.txt"), dir).code, 2);
  write_pose_text(dir.file("other.txt"), {"a", "b"}, {d.gt[0], d.gt[1]});
  r = run_eval("--data " + dir.file("data") + " --pred " + dir.file("other.txt"), dir);
  EXPECT_EQ(r.code, 2);
  EXPECT_NE(r.err.find("none of the"), std::string::npos) << r.err;
  write_poses(dir.file("short.tum"), {}, {d.gt[0]});
  EXPECT_EQ(run_eval("--data " + dir.file("data") + " --pred " + dir.file("short.tum"), dir).code, 2);
  r = run_eval("--help", dir);
  EXPECT_EQ(r.code, 0);
  EXPECT_NE(r.out.find("usage: fuser_eval"), std::string::npos);
  EXPECT_EQ(run_eval(ok + " --reference 3", dir).code, 0);
}

TEST(FuserEval, SharedSet) {
  const std::string s = std::string(PCL_FUSER_SHARED_DATA) + "/stanford_bunny";
  if (!std::filesystem::exists(s + "/poses.txt")) GTEST_SKIP() << "shared data missing";
  TempDir dir;
  const EvalRun r = run_eval("--data " + s + " --pred " + s + "/poses.txt --json " + dir.file("m.json"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  const nlohmann::json j = nlohmann::json::parse(io::read_file(dir.file("m.json")));
  EXPECT_DOUBLE_EQ(j["prediction"]["all"]["rr"].get<double>(), 100.0);
  EXPECT_DOUBLE_EQ(j["prediction"]["overlapping"]["rr"].get<double>(), 100.0);
  EXPECT_LT(j["identity"]["all"]["rr_scaled"].get<double>(), 100.0);
}
