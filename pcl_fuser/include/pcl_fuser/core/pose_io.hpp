#pragma once
// Pose file formats (PCL-free). Every pose follows DESIGN section 1: T_i maps scan i into the
// common frame; an edge (i, j, T_ij) with i < j maps scan j into scan i (T_ij = T_i^-1 T_j).
// A missing pose is a NaN matrix in memory; every writer stores it as NaN ("nan" in text, null
// in JSON) and every reader turns an all-NaN pose back into invalid_pose(). Open3D reads a
// JSON null as 0 (a zero matrix, no warning): fuser_align warns when it writes one.
//
// Formats, chosen by extension in read_poses / write_poses:
//   .txt   ours: one line a scan, `name r00 r01 r02 t0 r10 r11 r12 t1 r20 r21 r22 t2 0 0 0 1`.
//          '#' starts a comment. Names must be unique and contain no whitespace. Reading also
//          takes lines without names, matched to the scans by order: 12 numbers (the KITTI
//          odometry layout, 3x4 row-major, as KITTI's poses/NN.txt and KISS-ICP's *_kitti.txt)
//          or 16 (a 4x4 row-major matrix). The first line decides; every line must follow it.
//   .kitti KITTI odometry: one line a scan, `r00 r01 r02 t0 r10 r11 r12 t1 r20 r21 r22 t2`
//          (scan -> world, as ours), no names: order defines the scan.
//   .log   3DMatch: entries `i j n` + 4 lines of a 4x4 matrix M that maps fragment j into
//          fragment i (p_i = M p_j, i.e. M = T_i^-1 T_j); n = number of fragments.
//          Reading gives every entry as an edge (normalised to i < j) and global poses by
//          breadth-first search over the edges from scan 0 (T_0 = I, T_j = T_i M_ij). Entries
//          i == j are ignored, except in a file of nothing else: a camera trajectory (Redwood,
//          Open3D's write_pinhole_camera_trajectory: `k k k+1` + camera -> world), read as T_k = M.
//          That covers both ways global poses are stored in a .log: a star of entries (0, k)
//          (3DMatch gt.log: world = frame of fragment 0; direct entries win, being visited first)
//          and a chain (k, k+1). Scans that no entry reaches are invalid.
//          Writing global poses: entries (r, k) for every k != r with M = T_r^-1 T_k, r = the
//          first valid scan (0 normally), so the file reads back to the poses gauge-fixed to r.
//          write_3dmatch_log_pairs writes a list of edges instead (a pair log, as gt.log).
//   .tum   TUM RGB-D trajectory: `timestamp tx ty tz qx qy qz qw` (camera -> world, as ours).
//          No names: order defines the scan. Written timestamps default to the scan index.
//   .json  Open3D PoseGraph as o3d.io.write_pose_graph writes it: nodes[k].pose (column-major
//          16 values) = T_k; edges with source_node_id s, target_node_id t, transformation X
//          (column-major) mapping source into target (X = T_t^-1 T_s), information (6x6,
//          [w, v], column-major), uncertain, confidence. Our edge (i < j, T_ij) is written as
//          s = j, t = i, X = T_ij, so its information needs no change; an Open3D edge with
//          s < t is read as i = s, j = t, T_ij = X^-1, information moved by the adjoint.
//          Scan names, edge score, fitness and rmse travel in extra keys ("pcl_fuser_names",
//          "pcl_fuser_score", ...) that Open3D ignores. confidence = 1 for accepted edges, 0
//          otherwise; uncertain = false only for accepted edges (i, i + 1), Open3D's odometry
//          edges. Reading, accepted = confidence >= 0.25 (Open3D's edge_prune_threshold).
//   .g2o   VERTEX_SE3:QUAT id x y z qx qy qz qw (= T_id) and EDGE_SE3:QUAT i j x y z qx qy qz qw
//          + 21 upper-triangular information entries. The measurement is T_i^-1 T_j (= our
//          T_ij). g2o's information is over its error [t, q_xyz] of the right perturbation
//          Z^-1 T_i^-1 T_j; it is converted to/from ours exactly to first order (order [t, rot]
//          <-> [w, v], q_xyz = w / 2, frame change by the adjoint). FIX lines are ignored;
//          other records are an error. Vertex ids may be any integers: sorted ids give the
//          scan order. Edge score, fitness and rmse are not stored (the .json keeps them).
//
// Edge information convention (PairEdge::information): the 6x6 information of a left
// perturbation Exp(d) T_ij, d = [w, v] expressed in frame i (what Open3D's
// get_information_matrix_from_point_clouds returns for source j, target i).
//
// Readers throw FileError naming the file and line on: wrong column counts, tokens that are not
// numbers, a bottom row other than 0 0 0 1, non-finite values (other than an all-NaN missing
// pose), rotations that are not rotations to 1e-3 (they are then projected onto SO(3), as the
// rotations in 3DMatch's gt.log are orthonormal only to ~6e-5), non-unit quaternions
// (|q| - 1 > 1e-3; then normalised), indices out of range. Writers write a temporary file and
// rename it over the target.
#include <string>
#include <vector>

#include "pcl_fuser/core/result.hpp"
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

/// Everything a pose file can carry.
struct PoseFileData {
  std::vector<std::string> names;  ///< one per pose, or empty when the format has none
  PoseList poses;                  ///< global poses; invalid_pose() where missing
  std::vector<PairEdge> edges;     ///< relative measurements (i < j), where the format has them
  std::vector<double> timestamps;  ///< TUM only, one per pose
  std::string path;                ///< the file read_poses read (for messages); empty otherwise
};

enum class PoseFormat { Text, Log3DMatch, Tum, Open3DJson, G2o, Kitti };

/// Format from the file extension (.txt .log .tum .json .g2o .kitti, case-insensitive); InvalidInput
/// naming the supported extensions otherwise.
PoseFormat pose_format_from_path(const std::string& path);

/// Reads any supported format (by extension).
PoseFileData read_poses(const std::string& path);

/// Writes any supported format (by extension). names: required (one per pose) for .txt, optional
/// otherwise (kept in .json only). edges: kept by .json and .g2o; ignored by .txt, .tum, .kitti and .log
/// (use write_3dmatch_log_pairs for a pair log).
void write_poses(const std::string& path, const std::vector<std::string>& names,
                 const PoseList& poses, const std::vector<PairEdge>& edges = {});

/// Poses in the order of scan_names. With names in the file: matched by name, exactly or by file
/// stem ("scan_000" matches "scan_000.ply"); scans the file lacks get invalid_pose() and their
/// names are added to *missing (if given). Without names: by order; the counts must agree
/// (InvalidInput otherwise).
PoseList poses_for_scans(const PoseFileData& file, const std::vector<std::string>& scan_names,
                         std::vector<std::string>* missing = nullptr);

// Per-format access.
PoseFileData read_pose_text(const std::string& path);
void write_pose_text(const std::string& path, const std::vector<std::string>& names,
                     const PoseList& poses);

PoseFileData read_3dmatch_log(const std::string& path);
void write_3dmatch_log(const std::string& path, const PoseList& poses);
void write_3dmatch_log_pairs(const std::string& path, const std::vector<PairEdge>& edges,
                             std::size_t num_scans);

PoseFileData read_kitti(const std::string& path);
void write_kitti(const std::string& path, const PoseList& poses);

PoseFileData read_tum(const std::string& path);
void write_tum(const std::string& path, const PoseList& poses,
               const std::vector<double>& timestamps = {});

PoseFileData read_open3d_pose_graph(const std::string& path);
void write_open3d_pose_graph(const std::string& path, const PoseList& poses,
                             const std::vector<PairEdge>& edges = {},
                             const std::vector<std::string>& names = {});

PoseFileData read_g2o(const std::string& path);
void write_g2o(const std::string& path, const PoseList& poses,
               const std::vector<PairEdge>& edges = {});

/// Global poses from relative edges by breadth-first search from root (T_root = I): T_j = T_i T_ij.
/// Edges with a non-finite T_ij are skipped; unreachable scans get invalid_pose().
PoseList poses_from_edges(const std::vector<PairEdge>& edges, std::size_t num_scans,
                          std::size_t root = 0);

/// g2o EDGE_SE3:QUAT information ([t, q_xyz], right perturbation) <-> ours ([w, v], left
/// perturbation in frame i) for measurement T_ij.
Matrix6d information_from_g2o(const Matrix6d& info_g2o, const Pose& T_ij);
Matrix6d information_to_g2o(const Matrix6d& info, const Pose& T_ij);

}  // namespace pcl_fuser
