// Pose file formats: round trips, conventions against known data, and error reporting.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "foundation_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;
using test_util::max_abs_diff;
using test_util::TempDir;
using test_util::write_text;

namespace {

PoseList random_poses(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  PoseList p;
  for (std::size_t k = 0; k < n; ++k) p.push_back(test_util::random_pose(rng));
  return p;
}

std::vector<std::string> names_for(std::size_t n) {
  std::vector<std::string> v;
  for (std::size_t k = 0; k < n; ++k) v.push_back("scan_" + std::to_string(k));
  return v;
}

std::vector<PairEdge> random_edges(const PoseList& poses, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.1, 10.0);
  std::vector<PairEdge> edges;
  for (int i = 0; i < static_cast<int>(poses.size()); ++i)
    for (int j = i + 1; j < static_cast<int>(poses.size()); j += 2) {
      PairEdge e;
      e.i = i;
      e.j = j;
      e.T_ij = se3::inverse(poses[i]) * poses[j];
      Eigen::Matrix<double, 6, 6> A = Eigen::Matrix<double, 6, 6>::Random();
      e.information = A * A.transpose() + u(rng) * Matrix6d::Identity();
      e.score = u(rng) / 10.0;
      e.fitness = 0.5;
      e.rmse = 0.01;
      e.accepted = (i + j) % 3 != 0;
      edges.push_back(e);
    }
  return edges;
}

// Message of the FileError thrown by f (empty if none).
template <typename F>
std::string file_error_of(F&& f) {
  try {
    f();
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

void expect_same_poses(const PoseList& a, const PoseList& b, double tol) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) {
    ASSERT_EQ(is_valid_pose(a[k]), is_valid_pose(b[k])) << k;
    if (is_valid_pose(a[k])) {
      EXPECT_LT(max_abs_diff(a[k], b[k]), tol) << k;
    }
  }
}

}  // namespace

// --- ours ----------------------------------------------------------------------------------------
TEST(PoseText, RoundTripIsExact) {
  TempDir dir;
  PoseList poses = random_poses(5, 1);
  poses[3] = invalid_pose();
  const auto names = names_for(5);
  write_poses(dir.file("p.txt"), names, poses);
  const PoseFileData d = read_poses(dir.file("p.txt"));
  EXPECT_EQ(d.names, names);
  expect_same_poses(d.poses, poses, 1e-15);
  // No temporary file left behind.
  std::size_t files = 0;
  for (auto& e : std::filesystem::directory_iterator(dir.path())) (void)e, ++files;
  EXPECT_EQ(files, 1u);
}

TEST(PoseText, ProjectsNearRotationsAndSkipsComments) {
  TempDir dir;
  write_text(dir.file("p.txt"),
             "# a comment\n\n"
             "a 1 0.0002 0 1   0 1 0 2   0 0 1 3   0 0 0 1  # trailing\r\n"
             "b 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  const PoseFileData d = read_pose_text(dir.file("p.txt"));
  ASSERT_EQ(d.poses.size(), 2u);
  EXPECT_TRUE(se3::is_rotation(d.poses[0].topLeftCorner<3, 3>(), 1e-12));
  EXPECT_NEAR(d.poses[0](0, 1), 0.0001, 1e-6);  // projected half-way
  EXPECT_EQ(d.poses[0](2, 3), 3.0);
  EXPECT_EQ(d.names[1], "b");
}

TEST(PoseText, ErrorsNameFileAndLine) {
  TempDir dir;
  const std::string f = dir.file("bad.txt");
  write_text(f, "a 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nb 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0\n");
  std::string msg = file_error_of([&] { read_pose_text(f); });
  EXPECT_NE(msg.find(f), std::string::npos) << msg;
  EXPECT_NE(msg.find("line 2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("17 columns"), std::string::npos) << msg;

  write_text(f, "a 1 0 0 0 0 1 0 0 0 0 1 x 0 0 0 1\n");
  msg = file_error_of([&] { read_pose_text(f); });
  EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
  EXPECT_NE(msg.find("'x'"), std::string::npos) << msg;

  write_text(f, "a 1 0 0 0 0 1 0 0 0 0 2 0 0 0 0 1\n");
  msg = file_error_of([&] { read_pose_text(f); });
  EXPECT_NE(msg.find("not a rotation"), std::string::npos) << msg;

  write_text(f, "a 1 0 0 0 0 -1 0 0 0 0 1 0 0 0 0 1\n");  // reflection
  EXPECT_NE(file_error_of([&] { read_pose_text(f); }).find("not a rotation"), std::string::npos);

  write_text(f, "a 1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1\n");
  EXPECT_NE(file_error_of([&] { read_pose_text(f); }).find("bottom row"), std::string::npos);

  write_text(f, "a 1 0 0 inf 0 1 0 0 0 0 1 0 0 0 0 1\n");
  EXPECT_NE(file_error_of([&] { read_pose_text(f); }).find("non-finite"), std::string::npos);

  write_text(f, "a 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\na 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  EXPECT_NE(file_error_of([&] { read_pose_text(f); }).find("duplicate"), std::string::npos);

  EXPECT_NE(file_error_of([&] { read_pose_text(dir.file("missing.txt")); }).find("missing.txt"), std::string::npos);
}

TEST(PoseText, WriterNeedsNames) {
  TempDir dir;
  EXPECT_THROW(write_poses(dir.file("p.txt"), {}, random_poses(2, 2)), InvalidInput);
  EXPECT_THROW(write_poses(dir.file("p.txt"), {"a", "a"}, random_poses(2, 2)), InvalidInput);
  EXPECT_THROW(write_poses(dir.file("p.txt"), {"a b", "c"}, random_poses(2, 2)), InvalidInput);
  EXPECT_THROW(write_poses(dir.file("nodir/p.txt"), {"a", "b"}, random_poses(2, 2)), FileError);
}

TEST(PoseText, ReadsEverySharedGroundTruth) {
  const auto sets = test_util::shared_sets();
  if (sets.empty()) GTEST_SKIP() << "shared data not found at " << PCL_FUSER_SHARED_DATA;
  for (const auto& s : sets) {
    const PoseFileData d = read_poses(s + "/poses.txt");
    ASSERT_GE(d.poses.size(), 2u) << s;
    ASSERT_EQ(d.names.size(), d.poses.size());
    for (std::size_t k = 0; k < d.poses.size(); ++k) {
      EXPECT_TRUE(is_valid_pose(d.poses[k])) << s << " " << k;
      EXPECT_TRUE(se3::is_rotation(d.poses[k].topLeftCorner<3, 3>(), 1e-12)) << s << " " << k;
      EXPECT_EQ(d.names[k].rfind("scan_", 0), 0u) << d.names[k];
    }
  }
}

// --- 3DMatch .log --------------------------------------------------------------------------------
TEST(PoseLog, GlobalPosesRoundTripInTheGaugeOfScan0) {
  TempDir dir;
  const PoseList poses = random_poses(6, 3);
  write_poses(dir.file("p.log"), {}, poses);
  const PoseFileData d = read_poses(dir.file("p.log"));
  expect_same_poses(d.poses, se3::gauge_fix(poses, 0), 1e-12);
  EXPECT_EQ(d.edges.size(), 5u);  // entries (0, k)
  for (const auto& e : d.edges) EXPECT_EQ(e.i, 0);
}

TEST(PoseLog, InvalidFirstPoseUsesTheNextAsReference) {
  TempDir dir;
  PoseList poses = random_poses(4, 4);
  poses[0] = invalid_pose();
  poses[2] = invalid_pose();
  write_3dmatch_log(dir.file("p.log"), poses);
  const PoseFileData d = read_3dmatch_log(dir.file("p.log"));
  ASSERT_EQ(d.poses.size(), 4u);
  EXPECT_FALSE(is_valid_pose(d.poses[0]));
  EXPECT_FALSE(is_valid_pose(d.poses[2]));
  EXPECT_LT(max_abs_diff(d.poses[1], Pose::Identity()), 1e-15);
  EXPECT_LT(max_abs_diff(d.poses[3], se3::inverse(poses[1]) * poses[3]), 1e-12);
}

TEST(PoseLog, SingleScan) {
  TempDir dir;
  write_3dmatch_log(dir.file("p.log"), {Pose::Identity()});
  const PoseFileData d = read_3dmatch_log(dir.file("p.log"));
  ASSERT_EQ(d.poses.size(), 1u);
  EXPECT_TRUE(is_valid_pose(d.poses[0]));
}

TEST(PoseLog, CameraTrajectoryEntriesAreGlobalPoses) {
  // Redwood / Open3D write_pinhole_camera_trajectory: `k k k+1` + camera -> world.
  TempDir dir;
  const PoseList poses = random_poses(3, 13);
  std::string text;
  for (int k = 0; k < 3; ++k) {
    text += std::to_string(k) + " " + std::to_string(k) + " " + std::to_string(k + 1) + "\n";
    for (int r = 0; r < 4; ++r) {
      for (int c = 0; c < 4; ++c) text += io::format_double(poses[k](r, c)) + " ";
      text += "\n";
    }
  }
  write_text(dir.file("t.log"), text);
  const PoseFileData d = read_poses(dir.file("t.log"));
  EXPECT_TRUE(d.edges.empty());
  expect_same_poses(d.poses, poses, 1e-12);  // as written, not gauge-fixed
}

TEST(PoseLog, PairLogRoundTripAndChain) {
  TempDir dir;
  const PoseList poses = random_poses(5, 5);
  std::vector<PairEdge> chain;
  for (int k = 0; k + 1 < 5; ++k) {
    PairEdge e;
    e.i = k;
    e.j = k + 1;
    e.T_ij = se3::inverse(poses[k]) * poses[k + 1];
    chain.push_back(e);
  }
  write_3dmatch_log_pairs(dir.file("c.log"), chain, 5);
  const PoseFileData d = read_3dmatch_log(dir.file("c.log"));
  ASSERT_EQ(d.edges.size(), 4u);
  for (std::size_t k = 0; k < 4; ++k) {
    EXPECT_EQ(d.edges[k].i, chain[k].i);
    EXPECT_EQ(d.edges[k].j, chain[k].j);
    EXPECT_LT(max_abs_diff(d.edges[k].T_ij, chain[k].T_ij), 1e-15);
  }
  expect_same_poses(d.poses, se3::gauge_fix(poses, 0), 1e-12);  // chained
  EXPECT_THROW(write_3dmatch_log_pairs(dir.file("x.log"), chain, 3), InvalidInput);
}

TEST(PoseLog, EntryWithIGreaterThanJIsNormalised) {
  TempDir dir;
  const Pose M = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(1, 2, 3));
  std::string text = "1 0 2\n";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) text += std::to_string(M(r, c)) + " ";
    text += "\n";
  }
  write_text(dir.file("p.log"), text);
  const PoseFileData d = read_3dmatch_log(dir.file("p.log"));
  ASSERT_EQ(d.edges.size(), 1u);
  EXPECT_EQ(d.edges[0].i, 0);
  EXPECT_EQ(d.edges[0].j, 1);
  // M maps 0 into 1, so T_1 = M^-1.
  EXPECT_LT(max_abs_diff(d.poses[1], se3::inverse(M)), 1e-5);
}

TEST(PoseLog, Errors) {
  TempDir dir;
  const std::string f = dir.file("bad.log");
  write_text(f, "0 1 2\n1 0 0 0\n0 1 0 0\n0 0 1 0\n");
  std::string msg = file_error_of([&] { read_3dmatch_log(f); });
  EXPECT_NE(msg.find("ends inside"), std::string::npos) << msg;
  write_text(f, "0 1\n");
  msg = file_error_of([&] { read_3dmatch_log(f); });
  EXPECT_NE(msg.find("line 1"), std::string::npos) << msg;
  write_text(f, "0 1 2\n1 0 0 0\n0 1 0 0 9\n0 0 1 0\n0 0 0 1\n");
  msg = file_error_of([&] { read_3dmatch_log(f); });
  EXPECT_NE(msg.find("line 3"), std::string::npos) << msg;
  write_text(f, "0 -1 2\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n");
  EXPECT_FALSE(file_error_of([&] { read_3dmatch_log(f); }).empty());
}

TEST(PoseLog, RedkitchenGtLogMatchesPosesTxt) {
  const std::string dirp = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_redkitchen_frag6";
  if (!std::filesystem::exists(dirp + "/gt_3DMatch_7-scenes-redkitchen.log")) GTEST_SKIP() << "shared data missing";
  const PoseFileData log = read_poses(dirp + "/gt_3DMatch_7-scenes-redkitchen.log");
  const PoseFileData txt = read_poses(dirp + "/poses.txt");
  EXPECT_EQ(log.poses.size(), 60u);  // the log covers all 60 fragments
  ASSERT_GE(log.poses.size(), txt.poses.size());
  // poses.txt holds T_k = M_0k (projected), printed with 9 significant digits.
  for (std::size_t k = 0; k < txt.poses.size(); ++k) EXPECT_LT(max_abs_diff(log.poses[k], txt.poses[k]), 1e-7) << k;
  // Every pair entry among 0..5 agrees with T_i^-1 T_j (to the ~6e-5 non-orthonormality of the
  // log's rotations, which poses.txt and our reader project away: ~1e-5 m over 0.5 m).
  for (const auto& e : log.edges) {
    if (e.j >= static_cast<int>(txt.poses.size())) continue;
    const Pose expect = se3::inverse(txt.poses[e.i]) * txt.poses[e.j];
    EXPECT_LT(se3::rotation_error_deg(expect.topLeftCorner<3, 3>(), e.T_ij.topLeftCorner<3, 3>()), 1e-4);
    EXPECT_LT((expect.topRightCorner<3, 1>() - e.T_ij.topRightCorner<3, 1>()).norm(), 5e-5);
  }
}

// --- TUM -----------------------------------------------------------------------------------------
TEST(PoseTum, RoundTrip) {
  TempDir dir;
  PoseList poses = random_poses(4, 6);
  poses[1] = invalid_pose();
  write_poses(dir.file("p.tum"), {}, poses);
  const PoseFileData d = read_poses(dir.file("p.tum"));
  expect_same_poses(d.poses, poses, 1e-14);
  EXPECT_TRUE(d.names.empty());
  ASSERT_EQ(d.timestamps.size(), 4u);
  EXPECT_EQ(d.timestamps[3], 3.0);
  write_tum(dir.file("q.tum"), poses, {0.5, 1.5, 2.5, 3.5});
  EXPECT_EQ(read_tum(dir.file("q.tum")).timestamps[2], 2.5);
}

TEST(PoseTum, KnownLineAndErrors) {
  TempDir dir;
  const std::string f = dir.file("t.tum");
  // 90 degrees about z: q = (0, 0, sin 45, cos 45).
  write_text(f, "# header\n1305031102.175304 1 2 3 0 0 0.70710678118654757 0.70710678118654757\n");
  const PoseFileData d = read_tum(f);
  ASSERT_EQ(d.poses.size(), 1u);
  EXPECT_NEAR(d.poses[0](0, 1), -1.0, 1e-12);
  EXPECT_NEAR(d.poses[0](1, 0), 1.0, 1e-12);
  EXPECT_EQ(d.poses[0](2, 3), 3.0);
  EXPECT_DOUBLE_EQ(d.timestamps[0], 1305031102.175304);
  write_text(f, "0 1 2 3 0 0 0 2\n");
  EXPECT_NE(file_error_of([&] { read_tum(f); }).find("unit"), std::string::npos);
  write_text(f, "0 1 2 3 0 0 0\n");
  EXPECT_NE(file_error_of([&] { read_tum(f); }).find("8 columns"), std::string::npos);
}

// --- KITTI ---------------------------------------------------------------------------------------
TEST(PoseKitti, RoundTripAndTheSameFileAsTxt) {
  TempDir dir;
  PoseList poses = random_poses(4, 13);
  poses[2] = invalid_pose();
  write_poses(dir.file("p.kitti"), {}, poses);
  const PoseFileData d = read_poses(dir.file("p.kitti"));
  EXPECT_TRUE(d.names.empty());
  expect_same_poses(d.poses, poses, 1e-15);
  // KITTI's poses/NN.txt and KISS-ICP's *_poses_kitti.txt are .txt files: recognised by 12 columns.
  std::filesystem::copy_file(dir.file("p.kitti"), dir.file("p.txt"));
  const PoseFileData t = read_poses(dir.file("p.txt"));
  EXPECT_TRUE(t.names.empty());
  expect_same_poses(t.poses, poses, 1e-15);
  EXPECT_EQ(poses_for_scans(t, {"a", "b", "c", "d"}).size(), 4u);  // by order
}

TEST(PoseKitti, KnownLinesUnnamed4x4AndErrors) {
  TempDir dir;
  const std::string f = dir.file("k.txt");
  // KITTI odometry sequence 00, frames 0 and 1 (camera 0 -> world).
  write_text(f,
             "1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 2.392370e-10 "
             "3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 -4.440892e-16\n"
             "9.999978e-01 5.272628e-04 -2.066935e-03 -4.690294e-02 -5.296506e-04 9.999992e-01 "
             "-1.154865e-03 -2.839928e-02 2.066324e-03 1.155958e-03 9.999971e-01 8.586941e-01\n");
  const PoseFileData d = read_poses(f);
  ASSERT_EQ(d.poses.size(), 2u);
  EXPECT_NEAR(d.poses[1](2, 3), 0.8586941, 1e-12);
  EXPECT_NEAR(d.poses[1](0, 2), -2.066935e-03, 1e-6);
  EXPECT_EQ(d.poses[1](3, 3), 1.0);
  EXPECT_TRUE(se3::is_rotation(d.poses[1].topLeftCorner<3, 3>(), 1e-12));

  write_text(f, "1 0 0 1 0 1 0 2 0 0 1 3 0 0 0 1\n1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");  // 4x4, no names
  const PoseFileData m = read_poses(f);
  ASSERT_EQ(m.poses.size(), 2u);
  EXPECT_TRUE(m.names.empty());
  EXPECT_EQ(m.poses[0](1, 3), 2.0);

  // Every line follows the first one's layout.
  write_text(f, "1 0 0 0 0 1 0 0 0 0 1 0\nscan_1 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  std::string msg = file_error_of([&] { read_poses(f); });
  EXPECT_NE(msg.find("line 2"), std::string::npos) << msg;
  EXPECT_NE(msg.find("KITTI"), std::string::npos) << msg;
  write_text(f, "1 0 0 0 0 1 0 0 0 0 1\n");  // 11 numbers
  msg = file_error_of([&] { read_poses(f); });
  EXPECT_NE(msg.find("12 (KITTI"), std::string::npos) << msg;
  write_text(f, "1 0 0 0 0 1 0 0 0 0 2 0\n");
  EXPECT_NE(file_error_of([&] { read_poses(f); }).find("not a rotation"), std::string::npos);
  const std::string k = dir.file("k.kitti");
  write_text(k, "1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n");
  EXPECT_NE(file_error_of([&] { read_poses(k); }).find("expected 12 columns"), std::string::npos);
  write_text(k, "1 0 0 0 0 1 0 0 0 0 1 nan\n");
  EXPECT_NE(file_error_of([&] { read_poses(k); }).find("non-finite"), std::string::npos);
}

// --- Open3D PoseGraph JSON -----------------------------------------------------------------------
TEST(PoseOpen3D, RoundTripWithEdges) {
  TempDir dir;
  PoseList poses = random_poses(5, 7);
  poses[4] = invalid_pose();
  const auto edges = random_edges(poses, 8);
  const auto names = names_for(5);
  write_poses(dir.file("g.json"), names, poses, edges);
  const PoseFileData d = read_poses(dir.file("g.json"));
  expect_same_poses(d.poses, poses, 1e-15);
  EXPECT_EQ(d.names, names);
  ASSERT_EQ(d.edges.size(), edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) {
    EXPECT_EQ(d.edges[k].i, edges[k].i);
    EXPECT_EQ(d.edges[k].j, edges[k].j);
    if (is_valid_pose(edges[k].T_ij)) {
      EXPECT_LT(max_abs_diff(d.edges[k].T_ij, edges[k].T_ij), 1e-15);
    }
    EXPECT_LT((d.edges[k].information - edges[k].information).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_EQ(d.edges[k].accepted, edges[k].accepted);
    EXPECT_DOUBLE_EQ(d.edges[k].score, edges[k].score);
  }
}

TEST(PoseOpen3D, OnlyAcceptedOdometryEdgesAreCertain) {
  // Open3D's global_optimization refuses a graph whose certain edge has a confidence below 1.
  TempDir dir;
  const PoseList poses = random_poses(3, 9);
  std::vector<PairEdge> edges(3);
  const int ij[3][2] = {{0, 1}, {1, 2}, {0, 2}};
  for (int k = 0; k < 3; ++k) {
    edges[k].i = ij[k][0];
    edges[k].j = ij[k][1];
    edges[k].T_ij = se3::inverse(poses[ij[k][0]]) * poses[ij[k][1]];
    edges[k].information = Matrix6d::Identity();
  }
  edges[1].accepted = false;
  write_poses(dir.file("g.json"), names_for(3), poses, edges);
  const auto doc = nlohmann::json::parse(io::read_file(dir.file("g.json")));
  ASSERT_EQ(doc["edges"].size(), 3u);
  EXPECT_FALSE(doc["edges"][0]["uncertain"].get<bool>());  // accepted (0, 1)
  EXPECT_TRUE(doc["edges"][1]["uncertain"].get<bool>());   // rejected (1, 2)
  EXPECT_EQ(doc["edges"][1]["confidence"].get<double>(), 0.0);
  EXPECT_TRUE(doc["edges"][2]["uncertain"].get<bool>());   // loop closure (0, 2)
}

TEST(PoseOpen3D, ReadsWhatOpen3DWrites) {
  // Written by o3d.io.write_pose_graph (Open3D 0.16) for nodes I and T, edge source 0 -> target 1
  // with transformation X = T^-1 (maps 0 into 1, as in Open3D's multiway tutorial) and an
  // information matrix; all column-major.
  const Pose T = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0.2, -0.1, 0.5)), Eigen::Vector3d(1, 2, 3));
  const Pose X = se3::inverse(T);
  Matrix6d info;
  for (int r = 0; r < 6; ++r)
    for (int c = 0; c < 6; ++c) info(r, c) = (r == c ? 10.0 : 0.0) + 0.1 * (r + c);
  auto colmajor = [](const auto& M) {
    std::string s = "[";
    for (int c = 0; c < M.cols(); ++c)
      for (int r = 0; r < M.rows(); ++r) s += (s.size() > 1 ? "," : "") + std::to_string(M(r, c));
    return s + "]";
  };
  const std::string json = std::string("{\"class_name\":\"PoseGraph\",\"edges\":[{\"class_name\":\"PoseGraphEdge\",") +
                           "\"confidence\":1.0,\"information\":" + colmajor(info) +
                           ",\"source_node_id\":0,\"target_node_id\":1,\"transformation\":" + colmajor(X) +
                           ",\"uncertain\":false,\"version_major\":1,\"version_minor\":0}],"
                           "\"nodes\":[{\"class_name\":\"PoseGraphNode\",\"pose\":" + colmajor(Pose::Identity().eval()) +
                           ",\"version_major\":1,\"version_minor\":0},{\"class_name\":\"PoseGraphNode\",\"pose\":" +
                           colmajor(T) + ",\"version_major\":1,\"version_minor\":0}],\"version_major\":1,\"version_minor\":0}";
  TempDir dir;
  write_text(dir.file("o3d.json"), json);
  const PoseFileData d = read_open3d_pose_graph(dir.file("o3d.json"));
  ASSERT_EQ(d.poses.size(), 2u);
  EXPECT_LT(max_abs_diff(d.poses[1], T), 1e-5);  // node pose = scan -> world
  ASSERT_EQ(d.edges.size(), 1u);
  EXPECT_EQ(d.edges[0].i, 0);
  EXPECT_EQ(d.edges[0].j, 1);
  EXPECT_LT(max_abs_diff(d.edges[0].T_ij, se3::inverse(d.poses[0]) * d.poses[1]), 1e-5);
  // Information moved to the (0 <- 1) edge: Ad(X)^T L Ad(X).
  const Matrix6d A = se3::adjoint(se3::inverse(d.edges[0].T_ij));  // X as read
  EXPECT_LT((d.edges[0].information - A.transpose() * info * A).cwiseAbs().maxCoeff(), 1e-4);
  EXPECT_TRUE(d.names.empty());
}

TEST(PoseOpen3D, Errors) {
  TempDir dir;
  const std::string f = dir.file("bad.json");
  write_text(f, "{\"nodes\": [ {\"pose\": [1,0,0]} ]}");
  EXPECT_NE(file_error_of([&] { read_poses(f); }).find("nodes[0].pose"), std::string::npos);
  write_text(f, "{\"nodes\": [");
  EXPECT_NE(file_error_of([&] { read_poses(f); }).find("JSON"), std::string::npos);
  write_text(f, "{\"nodes\": [], \"edges\": [{\"source_node_id\": 0, \"target_node_id\": 3}]}");
  EXPECT_NE(file_error_of([&] { read_poses(f); }).find("out of range"), std::string::npos);
}

// --- g2o -----------------------------------------------------------------------------------------
TEST(PoseG2o, RoundTripWithEdges) {
  TempDir dir;
  const PoseList poses = random_poses(5, 9);
  const auto edges = random_edges(poses, 10);
  write_poses(dir.file("g.g2o"), {}, poses, edges);
  const PoseFileData d = read_poses(dir.file("g.g2o"));
  expect_same_poses(d.poses, poses, 1e-14);
  ASSERT_EQ(d.edges.size(), edges.size());
  for (std::size_t k = 0; k < edges.size(); ++k) {
    EXPECT_EQ(d.edges[k].i, edges[k].i);
    EXPECT_EQ(d.edges[k].j, edges[k].j);
    EXPECT_LT(max_abs_diff(d.edges[k].T_ij, edges[k].T_ij), 1e-14);
    EXPECT_LT((d.edges[k].information - edges[k].information).cwiseAbs().maxCoeff(),
              1e-9 * edges[k].information.cwiseAbs().maxCoeff());
  }
}

TEST(PoseG2o, InformationConvention) {
  // Identity measurement: ours diag(a (rot), b (trans)) -> g2o [t, q]: diag(b, 4a).
  Matrix6d ours = Matrix6d::Zero();
  ours.diagonal() << 1, 2, 3, 10, 20, 30;
  const Matrix6d g = information_to_g2o(ours, Pose::Identity());
  Matrix6d expect = Matrix6d::Zero();
  expect.diagonal() << 10, 20, 30, 4, 8, 12;
  EXPECT_LT((g - expect).cwiseAbs().maxCoeff(), 1e-12);
  // First-order check against g2o's error definition for a general measurement: for a small left
  // perturbation d of T_ij, e = toVectorMQT(Z^-1 Exp(d) Z) and e^T L_g2o e ~= d^T L_ours d.
  const Pose Z = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0.3, -0.5, 0.2)), Eigen::Vector3d(1, -2, 0.5));
  Matrix6d Lg = Matrix6d::Identity();
  Lg(0, 4) = Lg(4, 0) = 0.3;
  const Matrix6d L = information_from_g2o(Lg, Z);
  Vector6d d;
  d << 1e-5, -2e-5, 0.5e-5, 3e-5, 1e-5, -1e-5;
  const Pose delta = se3::inverse(Z) * se3::exp(d) * Z;
  Eigen::Quaterniond q(Eigen::Matrix3d(delta.topLeftCorner<3, 3>()));
  if (q.w() < 0) q.coeffs() *= -1.0;
  Vector6d e;
  e << delta(0, 3), delta(1, 3), delta(2, 3), q.x(), q.y(), q.z();
  const double lhs = e.dot(Lg * e), rhs = d.dot(L * d);
  EXPECT_NEAR(lhs / rhs, 1.0, 1e-4);
}

TEST(PoseG2o, ArbitraryIdsAndErrors) {
  TempDir dir;
  const std::string f = dir.file("a.g2o");
  write_text(f,
             "VERTEX_SE3:QUAT 10 0 0 0 0 0 0 1\n"
             "VERTEX_SE3:QUAT 7 1 2 3 0 0 0 1\n"
             "FIX 7\n"
             "EDGE_SE3:QUAT 10 7 1 2 3 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n");
  const PoseFileData d = read_g2o(f);
  ASSERT_EQ(d.poses.size(), 2u);
  EXPECT_EQ(d.poses[0](0, 3), 1.0);  // id 7 comes first
  ASSERT_EQ(d.edges.size(), 1u);
  EXPECT_EQ(d.edges[0].i, 0);
  EXPECT_EQ(d.edges[0].j, 1);
  EXPECT_LT(max_abs_diff(d.edges[0].T_ij, se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-1, -2, -3))), 1e-15);
  write_text(f, "VERTEX_SE2 0 0 0 0\n");
  EXPECT_NE(file_error_of([&] { read_g2o(f); }).find("unsupported"), std::string::npos);
  write_text(f, "VERTEX_SE3:QUAT 0 0 0 0 0 0 0 1\nEDGE_SE3:QUAT 0 5 0 0 0 0 0 0 1 1 0 0 0 0 0 1 0 0 0 0 1 0 0 0 1 0 0 1 0 1\n");
  EXPECT_NE(file_error_of([&] { read_g2o(f); }).find("unknown vertex"), std::string::npos);
  write_text(f, "VERTEX_SE3:QUAT 0 0 0 0 0 0 1\n");
  EXPECT_NE(file_error_of([&] { read_g2o(f); }).find("line 1"), std::string::npos);
}

// --- dispatch and matching -----------------------------------------------------------------------
TEST(PoseFiles, UnknownExtension) {
  EXPECT_THROW(read_poses("x.csv"), InvalidInput);
  EXPECT_THROW(write_poses("x", {}, {}), InvalidInput);
  EXPECT_EQ(pose_format_from_path("a/B.JSON"), PoseFormat::Open3DJson);
  EXPECT_EQ(pose_format_from_path("00.KITTI"), PoseFormat::Kitti);
}

TEST(PoseFiles, PosesForScans) {
  PoseFileData f;
  f.names = {"scan_001.ply", "scan_000.ply", "other"};
  const PoseList p = random_poses(3, 11);
  f.poses = p;
  std::vector<std::string> missing;
  const PoseList got = poses_for_scans(f, {"scan_000", "scan_001", "scan_002", "other"}, &missing);
  EXPECT_LT(max_abs_diff(got[0], p[1]), 1e-300);
  EXPECT_LT(max_abs_diff(got[1], p[0]), 1e-300);
  EXPECT_FALSE(is_valid_pose(got[2]));
  EXPECT_LT(max_abs_diff(got[3], p[2]), 1e-300);
  EXPECT_EQ(missing, std::vector<std::string>{"scan_002"});
  PoseFileData unnamed;
  unnamed.poses = p;
  EXPECT_EQ(poses_for_scans(unnamed, {"a", "b", "c"}).size(), 3u);
  EXPECT_THROW(poses_for_scans(unnamed, {"a", "b"}), InvalidInput);
  unnamed.path = "run/init.log";  // read_poses sets it: a count mismatch names the file
  try {
    poses_for_scans(unnamed, {"a", "b"});
    ADD_FAILURE() << "no error";
  } catch (const InvalidInput& e) {
    EXPECT_EQ(std::string(e.what()).rfind("run/init.log has 3 poses", 0), 0u) << e.what();
  }
}

TEST(PoseFiles, PosesFromEdgesSkipsBadEdges) {
  const PoseList p = random_poses(4, 12);
  std::vector<PairEdge> e(3);
  e[0].i = 0, e[0].j = 2, e[0].T_ij = se3::inverse(p[0]) * p[2];
  e[1].i = 2, e[1].j = 3, e[1].T_ij = se3::inverse(p[2]) * p[3];
  e[2].i = 0, e[2].j = 1, e[2].T_ij = invalid_pose();
  const PoseList got = poses_from_edges(e, 4);
  EXPECT_FALSE(is_valid_pose(got[1]));
  EXPECT_LT(max_abs_diff(got[3], se3::inverse(p[0]) * p[3]), 1e-12);
}
