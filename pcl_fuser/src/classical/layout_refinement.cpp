#include "pcl_fuser/classical/layout_refinement.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <sstream>

#include "pcl_fuser/classical/classical_pipeline.hpp"
#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/classical/pose_graph.hpp"
#include "pcl_fuser/classical/preprocess.hpp"
#include "pcl_fuser/classical/synchronization.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/pair_selection.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::classical {
namespace {

std::vector<std::pair<int, int>> overlapping_pairs(const std::vector<std::vector<double>>& overlap,
                                                   const PairSelectionOptions& po) {
  std::vector<std::pair<int, int>> pairs;
  for (const auto& p : select_pairs(overlap, po)) pairs.emplace_back(p.i, p.j);
  return pairs;
}

/// layout_rotation_trusted: the layout is the caller's (RANSAC may not overrule its rotations by
/// more than the ICP gate), not one that a per-scan RANSAC fallback just moved scans in; then
/// `verified` (RefineOptions::verified_scans) are the scans it did not move.
AlignResult refine_on_pairs(const std::vector<Cloud>& scans, const PoseList& layout,
                            const std::vector<std::pair<int, int>>& pairs, const LayoutRefineOptions& options,
                            const std::shared_ptr<PreprocessedScans>& preprocessed, bool layout_rotation_trusted,
                            const std::vector<bool>& verified = {}) {
  RefineOptions ro;
  ro.voxel = options.voxel;
  ro.threads = options.threads;
  ro.reference = options.reference;
  if (options.max_correspondence_distance > 0) ro.max_correspondence_distance = options.max_correspondence_distance;
  if (options.iterations > 0) ro.iterations = options.iterations;
  ro.global_fallback_score = options.fallback_score;
  if (layout_rotation_trusted) ro.global_fallback_max_turn_deg = ro.max_rotation_change_deg;
  ro.verified_scans = verified;
  ro.seed = options.seed;
  ro.free_space = options.free_space;
  ro.progress = options.progress;
  ro.preprocessed = preprocessed;
  return refine_with_pairs(scans, layout, pairs, ro);
}

/// Component label of every scan over the accepted ICP edges.
std::vector<int> accepted_components(const AlignResult& r, int n) {
  std::vector<RelativePose> accepted;
  for (const auto& e : r.edges)
    if (e.accepted) accepted.push_back({e.i, e.j, e.T_ij, 1.0});
  return connected_components(n, accepted);
}

/// The classical sparse graph (FPFH descriptors pick the pairs) on every scan, without the
/// first-pass pair cap: after a layout failed, a fallback buys redundancy, not speed.
AlignResult register_sparse(const std::vector<Cloud>& scans, const LayoutRefineOptions& options,
                            const std::shared_ptr<PreprocessedScans>& preprocessed) {
  ClassicalOptions co;
  co.preprocessed = preprocessed;
  co.graph = "sparse";
  co.sparse_pair_cap = false;
  co.voxel = options.voxel;
  co.threads = options.threads;
  co.reference = options.reference;
  co.seed = options.seed;
  co.progress = options.progress;
  return register_classical(scans, co);
}

/// The layout placed most scans where no ICP edge holds: registering the rest against it would
/// trust it where it is wrong, so classical-sparse registers every scan instead.
AlignResult register_sparse_instead(const std::vector<Cloud>& scans, const AlignResult& layout_pass, int tied,
                                    const LayoutRefineOptions& options,
                                    const std::shared_ptr<PreprocessedScans>& preprocessed) {
  AlignResult r = register_sparse(scans, options, preprocessed);
  r.num_pair_registrations += layout_pass.num_pair_registrations;
  r.warnings.insert(r.warnings.begin(), "ICP from " + options.layout_name + " tied only " + std::to_string(tied) + " of " +
                                            std::to_string(scans.size()) +
                                            " scans to the reference: judged unreliable, "
                                            "registered with classical-sparse instead");
  return r;
}

/// Two registered scans placed so that one lies where the other's sensor saw through (free_space.hpp).
struct FreeSpaceConflict {
  int i = 0, j = 0;
  double violation = 0.0;
};

/// The ICP preprocessing of the scans (points, normals, range images) at the refinement's voxel,
/// with each scan's bounding box in its own frame (computed once: placement_violation is asked
/// for every pair and every RANSAC vote).
struct ScanViews {
  const PreprocessedScans* pre = nullptr;
  std::vector<Eigen::AlignedBox3d> local_box;
};

ScanViews scan_views(const std::vector<Cloud>& scans, const LayoutRefineOptions& options, PreprocessedScans& cache) {
  if (cache.scans.size() != scans.size()) {
    PreprocessOptions pre;
    pre.voxel = options.voxel > 0 ? options.voxel : auto_voxel(scans);
    pre.threads = options.threads;
    pre.compute_features = false;
    cache.voxel = pre.voxel;
    cache.scans = preprocess_scans(scans, pre);
  }
  ScanViews v;
  v.pre = &cache;
  for (const auto& f : cache.scans) {
    Eigen::AlignedBox3d box;
    for (const auto& p : *f.points) box.extend(p.getVector3fMap().cast<double>());
    v.local_box.push_back(box);
  }
  return v;
}

/// Whether the free-space check applies to these scans: r's accepted edges pass the sensor-frame
/// test (free_space.hpp). Scans whose origin is not a centre of projection would show
/// contradictions at every placement.
bool free_space_applies(const AlignResult& r, const PreprocessedScans& pre, const FreeSpaceCheck& check) {
  if (check.max_violation >= 1.0) return false;
  std::vector<double> v;
  for (const auto& e : r.edges)
    if (e.accepted && e.score >= check.gate_score && r.registered[e.i] && r.registered[e.j]) {
      const auto& a = pre.scans[e.i];
      const auto& b = pre.scans[e.j];
      v.push_back(pair_free_space_violation(*a.view, *a.points, *b.view, *b.points,
                                            se3::inverse(r.poses[e.i]) * r.poses[e.j], pre.voxel));
    }
  if (static_cast<int>(v.size()) < check.min_pairs) return false;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2] <= check.sensor_frame_median;
}

/// Scans i and j placed at pose_i and pose_j: the lesser of the two directions' free-space
/// violations (pair_free_space_violations), 0 where their world bounding boxes do not meet. A
/// wrong placement puts each scan in space the other saw through; seen one way only, 0.1-0.2 also
/// occurs at the truth (held-out seed 900000313: 0.18 / 0.00 between right scans; bundled room
/// from prior p17, scan 4 turned 121 deg: 0.20 / 0.14).
double placement_violation(const ScanViews& views, int i, const Pose& pose_i, int j, const Pose& pose_j) {
  auto world_box = [&](int v, const Pose& T) {
    Eigen::AlignedBox3d world;
    const Eigen::AlignedBox3d& local = views.local_box[v];
    for (int c = 0; c < 8 && !local.isEmpty(); ++c)
      world.extend(T.topLeftCorner<3, 3>() * local.corner(Eigen::AlignedBox3d::CornerType(c)) +
                   T.topRightCorner<3, 1>());
    return world;
  };
  const Eigen::AlignedBox3d box_i = world_box(i, pose_i), box_j = world_box(j, pose_j);
  if (box_i.isEmpty() || box_j.isEmpty() || !box_i.intersects(box_j)) return 0.0;
  const auto& a = views.pre->scans[i];
  const auto& b = views.pre->scans[j];
  const auto [v_ij, v_ji] = pair_free_space_violations(*a.view, *a.points, *b.view, *b.points,
                                                       se3::inverse(pose_i) * pose_j, views.pre->voxel);
  return std::min(v_ij, v_ji);
}

/// The pairs of registered scans whose placement at r's poses contradicts what their sensors saw
/// (placement_violation above check.max_violation). A wrong placement can be consistent with
/// every edge it has: in a nearly symmetric room a scan turned 121 deg ICP-tied to three partners
/// at normal overlap (bundled room, prior p17), and only a scan it has no edge with saw through it
/// (20% of its points). Call it only where the check applies (free_space_applies): whether it does
/// is a property of the data, decided on a result whose edges are right.
std::vector<FreeSpaceConflict> free_space_conflicts(const AlignResult& r, const ScanViews& views,
                                                    const FreeSpaceCheck& check, int threads) {
  std::vector<FreeSpaceConflict> out;
  const int n = static_cast<int>(views.local_box.size());
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j)
      if (r.registered[i] && r.registered[j]) pairs.emplace_back(i, j);
  std::vector<double> v(pairs.size());
  const int nt = resolve_threads(threads);
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (std::ptrdiff_t k = 0; k < std::ptrdiff_t(pairs.size()); ++k) {
    const auto [i, j] = pairs[k];
    v[k] = placement_violation(views, i, r.poses[i], j, r.poses[j]);
  }
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (v[k] > check.max_violation) out.push_back({pairs[k].first, pairs[k].second, v[k]});
  return out;
}

/// Per scan, the summed overlap scores of its accepted edges.
std::vector<double> edge_strength(const AlignResult& r) {
  std::vector<double> strength(r.registered.size(), 0.0);
  for (const auto& e : r.edges)
    if (e.accepted) strength[e.i] += e.score, strength[e.j] += e.score;
  return strength;
}

/// The scan to blame first: in the most conflicts not yet explained by `blamed`, then the one with
/// the least edge strength; -1 if none is left. `skip` scans are never picked.
int most_contradicted(const std::vector<FreeSpaceConflict>& conflicts, const std::vector<double>& strength,
                      const std::vector<bool>& blamed, const std::vector<bool>& skip) {
  const int n = static_cast<int>(strength.size());
  std::vector<int> degree(n, 0);
  for (const auto& c : conflicts)
    if (!blamed[c.i] && !blamed[c.j]) ++degree[c.i], ++degree[c.j];
  int u = -1;
  for (int v = 0; v < n; ++v)
    if (degree[v] > 0 && !skip[v] &&
        (u < 0 || degree[v] > degree[u] || (degree[v] == degree[u] && strength[v] < strength[u])))
      u = v;
  return u;
}

/// The evidence for a result that nothing contradicts: the summed scores of its accepted edges,
/// without the edges of the fewest scans that explain every conflict (greedy, most_contradicted).
/// One misplaced scan in a room contradicts most of the others, which does not make them wrong;
/// and a scan turned into a wrong minimum of a nearly symmetric room can overlap its partners as
/// much as at the truth. Unregistered scans and wrong minima add little.
double uncontradicted_overlap(const AlignResult& r, const std::vector<FreeSpaceConflict>& conflicts) {
  const std::vector<double> strength = edge_strength(r);
  std::vector<bool> blamed(strength.size(), false);
  for (int u; (u = most_contradicted(conflicts, strength, blamed, blamed)) >= 0;) blamed[u] = true;
  double s = 0.0;
  for (const auto& e : r.edges)
    if (e.accepted && !blamed[e.i] && !blamed[e.j]) s += e.score;
  return s;
}

std::string describe(const std::vector<FreeSpaceConflict>& conflicts) {
  std::ostringstream s;
  s.precision(2);
  s << "at the refined poses " << conflicts.size() << " scan pair(s) contradict what their sensors saw "
    << "(free-space violation):";
  for (std::size_t k = 0; k < conflicts.size() && k < 5; ++k)
    s << ' ' << conflicts[k].i << '-' << conflicts[k].j << " (" << conflicts[k].violation << ')';
  if (conflicts.size() > 5) s << " ...";
  return s.str();
}

/// Each warning once, in first-seen order: every refinement round repeats what is still true
/// (scans not connected to the reference).
AlignResult without_repeated_warnings(AlignResult r) {
  std::vector<std::string> once;
  for (auto& w : r.warnings)
    if (std::find(once.begin(), once.end(), w) == once.end()) once.push_back(std::move(w));
  r.warnings = std::move(once);
  return r;
}

PairSelectionOptions pair_options(const LayoutRefineOptions& options) {
  PairSelectionOptions po;
  po.voxel = options.overlap_voxel;
  po.neighbors = options.neighbors;
  po.min_overlap = options.min_overlap;
  po.threads = options.threads;
  return po;
}

int tied_to_reference(const AlignResult& r, int n, int reference) {
  const std::vector<int> label = accepted_components(r, n);
  int k = 0;
  for (int v = 0; v < n; ++v) k += r.registered[v] && label[v] == label[reference];
  return k;
}

/// The edges into the tied scans that place the untied components. Trusted placements first: per
/// component, the edge whose placement the most other candidate edges of the component agree with
/// (within 5 deg and `max_shift` at the component, weighted by their scores; the best score breaks
/// ties), if another agrees or it keeps the layout's rotation within `max_turn_deg`. A room scores
/// well turned by 90 or 180 deg against a single partner, but the wrong turns of different
/// partners disagree: on the bundled room a scan whose only good partner was misplaced had four
/// edges, 66 to 145 deg off and none agreeing, and the best-scoring one placed it 94 deg off,
/// where ICP then tied it to four scans at overlap ~0.5. If some component has a trusted
/// placement, only those move (the others are tried again once these are placed: their layout
/// may be right, and their partners wrong); if none has, each takes its best-scoring edge and
/// `guessed` is set. An unplaced scan (no layout pose) is a component of its own and always takes
/// its best edge. Edges whose motion `allowed` refuses (where given) do not vote.
/// (scan j of the moved component, G): false refuses the motion.
using PlacementFilter = std::function<bool(int j, const Pose& G)>;
std::map<int, const PairResult*> fallback_placements(const std::vector<PairResult>& results, const PoseList& poses,
                                                     const std::vector<int>& label, double min_score,
                                                     double max_shift, double max_turn_deg,
                                                     const PlacementFilter& allowed, bool& guessed) {
  struct Vote {  // the motion G an edge applies to its component (an unplaced scan: its pose)
    const PairResult* p;
    int comp;
    bool placed;
    Pose G;
    Eigen::Vector3d at;  // where placements are compared: the moved scan's layout position
  };
  std::vector<Vote> votes;
  for (const auto& p : results) {
    if (!p.valid || p.score < min_score) continue;
    const bool placed = is_valid_pose(poses[p.j]);
    const Pose G = placed ? Pose(poses[p.i] * p.T_ij * se3::inverse(poses[p.j])) : Pose(poses[p.i] * p.T_ij);
    const Eigen::Vector3d at = placed ? Eigen::Vector3d(poses[p.j].topRightCorner<3, 1>()) : Eigen::Vector3d::Zero();
    if (allowed && !allowed(p.j, G)) continue;
    votes.push_back({&p, label[p.j], placed, G, at});
  }
  std::map<int, std::pair<double, const Vote*>> best_trusted, best_any;  // component -> (support, vote)
  for (const auto& a : votes) {
    double support = 0.0;
    bool agreed = false;
    for (const auto& b : votes) {
      if (b.comp != a.comp) continue;
      const double drot = se3::rotation_error_deg(a.G.topLeftCorner<3, 3>(), b.G.topLeftCorner<3, 3>());
      const double dt = ((a.G.topLeftCorner<3, 3>() - b.G.topLeftCorner<3, 3>()) * a.at + a.G.topRightCorner<3, 1>() -
                         b.G.topRightCorner<3, 1>()).norm();
      if (drot < 5.0 && dt < max_shift) {
        support += b.p->score;
        agreed = agreed || &b != &a;
      }
    }
    const bool keeps_turn = se3::rotation_error_deg(Eigen::Matrix3d::Identity(), a.G.topLeftCorner<3, 3>()) <= max_turn_deg;
    const bool trusted = !a.placed || agreed || keeps_turn;
    for (auto* m : {&best_trusted, &best_any}) {
      if (m == &best_trusted && !trusted) continue;
      auto it = m->find(a.comp);
      if (it == m->end() || support > it->second.first + 1e-9 ||
          (support > it->second.first - 1e-9 && a.p->score > it->second.second->p->score))
        (*m)[a.comp] = {support, &a};
    }
  }
  bool any_trusted = false;
  for (const auto& [comp, k] : best_trusted) any_trusted = any_trusted || k.second->placed;
  std::map<int, const PairResult*> out;
  guessed = false;
  for (const auto& [comp, k] : any_trusted ? best_trusted : best_any) {
    out[comp] = k.second->p;
    guessed = guessed || (!any_trusted && k.second->placed);  // moved by an edge nothing confirms
  }
  return out;
}

/// The FPFH-preprocessed scans `members` at their poses, merged into one scan in the common frame
/// (points, normals, features, search trees): the tied scans as one target, or a component of
/// untied scans as one rigid block.
ScanFeatures merged_block(const std::vector<ScanFeatures>& scans, const PoseList& poses, const std::vector<int>& members) {
  ScanFeatures out;
  out.points = std::make_shared<CloudN>();
  out.features = std::make_shared<FeatureCloud>();
  // One point per voxel: where scans overlap, their points would be near-duplicates with
  // near-identical features, and mutual feature matching would pair nothing.
  std::set<std::array<std::int64_t, 3>> taken;
  for (int w : members) {
    const Eigen::Matrix3f R = poses[w].topLeftCorner<3, 3>().cast<float>();
    const Eigen::Vector3f t = poses[w].topRightCorner<3, 1>().cast<float>();
    out.voxel = scans[w].voxel;
    for (std::size_t k = 0; k < scans[w].points->size(); ++k) {
      const auto& p = (*scans[w].points)[k];
      PointN q;
      q.getVector3fMap() = R * p.getVector3fMap() + t;
      q.getNormalVector3fMap() = R * p.getNormalVector3fMap();
      const Eigen::Vector3d cell = (q.getVector3fMap().cast<double>() / out.voxel).array().floor();
      if (!taken.insert({std::int64_t(cell.x()), std::int64_t(cell.y()), std::int64_t(cell.z())}).second) continue;
      out.points->push_back(q);
      out.features->push_back((*scans[w].features)[k]);
    }
  }
  build_search_trees(out);
  return out;
}

/// The motion of a component of several untied scans, as one rigid block. Placed by one pairwise
/// RANSAC edge into one of its scans, a block went wrong two ways: the edge's few-degree error
/// swings the far end of the block by decimetres (a 10-scan block turned 2.5 deg put its last scan
/// 0.23 into a tied scan's free space, so the right placement was refused), and the edges of one
/// moved scan against neighbouring tied scans agree on the same wrong turn of a room corner. So
/// each candidate motion (the block's own FPFH + RANSAC against all tied scans first, then the
/// pairwise edges by score; at most `max_candidates` distinct ones) is refined by point-to-plane
/// ICP of the whole block against all tied scans, and of those not `contradicted`, the one with
/// the most overlap (the larger fraction of block points that meet a
/// tied scan or of tied points that meet the block; at least `min_overlap`) wins. False if none.
bool verify_block_motion(const ScanFeatures& tied, const ScanFeatures& block, const std::vector<Pose>& candidates,
                         const std::function<bool(const Pose&)>& contradicted, double voxel, int max_candidates,
                         double min_overlap, Pose& best) {
  std::vector<Pose> distinct;
  for (const Pose& G : candidates) {
    bool seen = false;
    for (const Pose& D : distinct)
      seen = seen || (se3::rotation_error_deg(G.topLeftCorner<3, 3>(), D.topLeftCorner<3, 3>()) < 5.0 &&
                      (G.topRightCorner<3, 1>() - D.topRightCorner<3, 1>()).norm() < 10.0 * voxel);
    if (!seen) distinct.push_back(G);
    if (static_cast<int>(distinct.size()) >= max_candidates) break;
  }
  IcpOptions io;
  io.stages = {{12.0 * voxel, 8}, {6.0 * voxel, 4}, {3.0 * voxel, 2}, {1.5 * voxel, 2}};
  const double cos = PairwiseOptions().fitness_normal_cos;
  std::vector<std::pair<double, Pose>> refined;  // (overlap, motion)
  for (const Pose& G : distinct) {
    const IcpResult ir = icp_point_to_plane(tied, block, G, io);
    if (!ir.valid) continue;
    const double overlap = std::max(overlap_fitness(tied, block, ir.T, 1.5 * voxel, cos),
                                    overlap_fitness(block, tied, se3::inverse(ir.T), 1.5 * voxel, cos));
    if (overlap >= min_overlap) refined.emplace_back(overlap, ir.T);
  }
  // The free-space test is the costly part: most overlap first, the first one it passes wins.
  std::stable_sort(refined.begin(), refined.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  for (const auto& [overlap, M] : refined)
    if (!contradicted(M)) {
      best = M;
      return true;
    }
  return false;
}

/// The motions of r's components of two or more placed untied scans (`ok`: tied), each moved as one
/// block (verify_block_motion) against all tied scans; a component without one is left out.
/// Candidates: the block's own FPFH + RANSAC against the merged tied scans, then `results`' edges
/// into it. The FPFH preprocessing of every scan involved comes from `cache`. `allowed` (where set)
/// refuses motions into observed free space, as for single scans.
std::map<int, Pose> block_motions(const std::vector<Cloud>& scans, const AlignResult& r, const std::vector<int>& label,
                                  const std::vector<bool>& ok, const std::vector<PairResult>& results,
                                  PreprocessedScans& cache, const PreprocessOptions& pre,
                                  const PairwiseOptions& pw, const PlacementFilter& allowed,
                                  const LayoutRefineOptions& options) {
  const int n = static_cast<int>(scans.size());
  std::map<int, std::vector<int>> blocks;  // component -> its placed untied scans
  for (int w = 0; w < n; ++w)
    if (!ok[w] && is_valid_pose(r.poses[w])) blocks[label[w]].push_back(w);
  for (auto it = blocks.begin(); it != blocks.end();) it = it->second.size() < 2 ? blocks.erase(it) : std::next(it);
  std::map<int, Pose> out;
  if (blocks.empty()) return out;
  if (options.progress) options.progress("blocks", 0.0);
  std::vector<int> tied_scans;
  for (int v = 0; v < n; ++v)
    if (ok[v]) tied_scans.push_back(v);
  std::vector<int> needed;
  for (int w = 0; w < n; ++w)
    if (ok[w] || blocks.count(label[w])) needed.push_back(w);
  const std::vector<ScanFeatures>& feats = fpfh_features(scans, needed, pre, cache);
  const ScanFeatures tied = merged_block(feats, r.poses, tied_scans);
  PairwiseOptions pw_block = pw;  // a block and the tied scans hold many scans' points each
  pw_block.max_match_points = 4 * pw.max_match_points;
  for (const auto& [comp, members] : blocks) {
    const ScanFeatures block = merged_block(feats, r.poses, members);
    std::vector<Pose> motions;
    const PairResult whole = register_pair(tied, block, -1, -1, pw_block, pair_seed(options.seed, n + comp, n + comp));
    if (whole.valid) motions.push_back(whole.T_ij);
    std::vector<const PairResult*> edges;
    for (const auto& p : results)
      if (p.valid && p.score >= options.fallback_min_score && label[p.j] == comp) edges.push_back(&p);
    std::stable_sort(edges.begin(), edges.end(), [](const PairResult* a, const PairResult* b) { return a->score > b->score; });
    for (const PairResult* p : edges) motions.push_back(r.poses[p->i] * p->T_ij * se3::inverse(r.poses[p->j]));
    // The filter moves every untied scan of members' component: the block.
    auto contradicted = [&](const Pose& M) { return allowed && !allowed(members.front(), M); };
    Pose G;
    if (verify_block_motion(tied, block, motions, contradicted, pre.voxel, 32, options.fallback_min_score, G))
      out[comp] = G;
  }
  return out;
}

/// Scans `r` left untied to the reference by any ICP edge: the layout put them in the wrong
/// place, or had no pose for them (invalid: method icp with unknown initial poses). Registers each
/// against its most likely partners among the tied scans with FPFH + RANSAC (no prior), moves
/// components by fallback_placements and refines again; `note` names the scans moved (empty:
/// none, and `r` is returned with the RANSAC pairs counted); `guessed`: some component was moved by
/// an edge that no other edge agreed with (see fallback_placements). The likely partners of a placed
/// scan overlap it most in `overlap` (at r's poses); those of an unplaced one are its neighbours
/// in scan order (sequences overlap their neighbours).
AlignResult place_untied_scans(const std::vector<Cloud>& scans, const AlignResult& r,
                               const std::vector<std::vector<double>>& overlap, const LayoutRefineOptions& options,
                               const std::shared_ptr<PreprocessedScans>& preprocessed, std::string& note,
                               bool& guessed) {
  const int n = static_cast<int>(scans.size());
  const std::vector<int> label = accepted_components(r, n);
  std::vector<bool> ok(n);
  for (int v = 0; v < n; ++v) ok[v] = r.registered[v] && label[v] == label[options.reference];
  if (std::all_of(ok.begin(), ok.end(), [](bool b) { return b; })) return r;
  std::vector<std::pair<int, int>> candidates;  // (tied target, untied source)
  for (int u = 0; u < n; ++u) {
    if (ok[u]) continue;
    std::vector<int> partners;
    for (int v = 0; v < n; ++v)
      if (ok[v]) partners.push_back(v);
    if (is_valid_pose(r.poses[u]))
      std::stable_sort(partners.begin(), partners.end(), [&](int a, int b) { return overlap[u][a] > overlap[u][b]; });
    else
      std::stable_sort(partners.begin(), partners.end(), [&](int a, int b) { return std::abs(a - u) < std::abs(b - u); });
    if (static_cast<int>(partners.size()) > options.fallback_candidates) partners.resize(options.fallback_candidates);
    if (n >= kSequenceEdgesFromScans && is_valid_pose(r.poses[u]))
      for (int v : {u - 2, u - 1, u + 1, u + 2})
        if (v >= 0 && v < n && ok[v] && std::find(partners.begin(), partners.end(), v) == partners.end())
          partners.push_back(v);
    for (int v : partners) candidates.emplace_back(v, u);
  }
  if (candidates.empty()) return r;
  PreprocessOptions pre;
  pre.voxel = options.voxel > 0 ? options.voxel : auto_voxel(scans);
  pre.threads = options.threads;
  if (options.progress) options.progress("features", 0.0);
  std::vector<int> needed;  // FPFH only for the scans in a candidate pair
  for (const auto& [v, u] : candidates) needed.insert(needed.end(), {v, u});
  const std::vector<ScanFeatures>& feats = fpfh_features(scans, needed, pre, *preprocessed);
  PairwiseOptions pw;
  pw.voxel = pre.voxel;
  const auto results = register_pairs(feats, candidates, pw, options.threads, options.seed, options.progress);

  // A motion that puts a moved scan into space a tied scan saw through is refused: in a nearly
  // symmetric room the wrong turn can have more agreeing edges than the right one.
  PlacementFilter allowed;
  const ScanViews views = scan_views(scans, options, *preprocessed);
  if (free_space_applies(r, *views.pre, options.free_space))
    allowed = [&](int j, const Pose& G) {
      for (int w = 0; w < n; ++w) {
        const bool moves =
            is_valid_pose(r.poses[j]) ? !ok[w] && label[w] == label[j] && is_valid_pose(r.poses[w]) : w == j;
        if (!moves) continue;
        const Pose at = is_valid_pose(r.poses[j]) ? Pose(G * r.poses[w]) : G;
        const double limit = options.free_space.max_violation;
        for (int x = 0; x < n; ++x)
          if (ok[x] && placement_violation(views, x, r.poses[x], w, at) > limit) return false;
      }
      return true;
    };
  // Components of two or more placed scans move as one block where block_motions finds a motion;
  // the rest (single scans, blocks it finds none for) by fallback_placements' vote.
  const std::map<int, Pose> block_motion =
      block_motions(scans, r, label, ok, results, *preprocessed, pre, pw, allowed, options);
  std::vector<PairResult> vote_results;
  for (const auto& p : results)
    if (!block_motion.count(label[p.j]) || !is_valid_pose(r.poses[p.j])) vote_results.push_back(p);
  const std::map<int, const PairResult*> best = fallback_placements(
      vote_results, r.poses, label, options.fallback_min_score, 10.0 * pre.voxel,
      RefineOptions().max_rotation_change_deg, allowed, guessed);
  const std::size_t spent = r.num_pair_registrations + candidates.size();
  if (best.empty() && block_motion.empty()) {
    AlignResult unchanged = r;
    unchanged.num_pair_registrations = spent;
    unchanged.warnings.push_back("fallback FPFH + RANSAC found no edge for the scans the layout misplaced");
    return unchanged;
  }
  PoseList moved = r.poses;
  std::vector<std::pair<int, int>> pairs2;
  std::ostringstream placed;
  auto move_component = [&](int comp, const Pose& G) {
    for (int w = 0; w < n; ++w)
      if (!ok[w] && label[w] == comp && is_valid_pose(r.poses[w])) {
        moved[w] = G * r.poses[w];
        placed << ' ' << w;
      }
  };
  for (const auto& [comp, p] : best) {
    if (is_valid_pose(r.poses[p->j])) move_component(comp, r.poses[p->i] * p->T_ij * se3::inverse(r.poses[p->j]));
    else {  // an unplaced scan is a component of its own
      moved[p->j] = r.poses[p->i] * p->T_ij;
      placed << ' ' << p->j;
    }
    pairs2.emplace_back(std::min(p->i, p->j), std::max(p->i, p->j));
  }
  for (const auto& [comp, G] : block_motion) move_component(comp, G);
  const PairSelectionOptions po = pair_options(options);
  const auto more = overlapping_pairs(layout_overlap(scans, moved, po), po);
  pairs2.insert(pairs2.end(), more.begin(), more.end());
  std::sort(pairs2.begin(), pairs2.end());
  pairs2.erase(std::unique(pairs2.begin(), pairs2.end()), pairs2.end());
  AlignResult r2 = refine_on_pairs(scans, moved, pairs2, options, preprocessed, false, ok);
  r2.num_pair_registrations = spent + pairs2.size();
  note = "scan(s)" + placed.str() + " were misplaced by " + options.layout_name +
         " or had no pose in it; placed by FPFH + RANSAC and refined";
  return r2;
}

/// Per scan, the size of its component of r's accepted ICP edges.
std::vector<int> tied_component_sizes(const AlignResult& r, int n) {
  const std::vector<int> label = accepted_components(r, n);
  std::map<int, int> size;
  for (int v = 0; v < n; ++v) ++size[label[v]];
  std::vector<int> out(n);
  for (int v = 0; v < n; ++v) out[v] = size[label[v]];
  return out;
}

int largest_tied_component(const AlignResult& r, int n) {
  const std::vector<int> size = tied_component_sizes(r, n);
  return size.empty() ? 0 : *std::max_element(size.begin(), size.end());
}

/// One pass: ICP on the pairs the layout picks, RANSAC for what it misplaced, classical-sparse
/// if the layout was judged unreliable. With `reference_isolated` given, a layout whose ICP edges
/// tie enough scans to each other but not to the reference is not handed over: it is returned
/// as it is with *reference_isolated set, for refine_layout to register from a tied scan.
AlignResult refine_from_layout(const std::vector<Cloud>& scans, const PoseList& layout,
                               const LayoutRefineOptions& options,
                               const std::shared_ptr<PreprocessedScans>& preprocessed, std::string& doubt,
                               bool& sparse_instead, bool* reference_isolated) {
  if (!(options.min_tied_fraction >= 0.0 && options.min_tied_fraction <= 1.0))
    throw InvalidInput("min_tied_fraction must be in [0, 1] (0 = never hand over to classical-sparse), got " +
                       std::to_string(options.min_tied_fraction));
  if (!(options.min_confirmed_fraction >= 0.0 && options.min_confirmed_fraction <= 1.0))
    throw InvalidInput("min_confirmed_fraction must be in [0, 1] (0 = never check against classical-sparse), got " +
                       std::to_string(options.min_confirmed_fraction));
  if (options.progress) options.progress("select pairs", 0.0);
  const PairSelectionOptions po = pair_options(options);
  const auto overlap = layout_overlap(scans, layout, po);
  const auto pairs = overlapping_pairs(overlap, po);
  AlignResult r = refine_on_pairs(scans, layout, pairs, options, preprocessed, true);
  r.num_pair_registrations = pairs.size();
  const int n = static_cast<int>(scans.size());
  const int tied = tied_to_reference(r, n, options.reference);
  // Only where one group holds most scans. The sample room from its saved FUSER layout
  // (tests/data): 4 scans tied to each other, 2 to the reference, 4 of 18 edges accepted;
  // registered from the 4, two scans ended 88 deg off, where classical-sparse registers all.
  if (tied < options.min_tied_fraction * n && reference_isolated) {
    const int largest = largest_tied_component(r, n);
    if (largest >= options.min_tied_fraction * n && 2 * largest > n) {
      *reference_isolated = true;
      return r;
    }
  }
  sparse_instead = tied < options.min_tied_fraction * n;
  if (sparse_instead) return register_sparse_instead(scans, r, tied, options, preprocessed);
  const auto confirmed = std::count_if(r.edges.begin(), r.edges.end(), [](const PairEdge& e) { return e.accepted; });
  if (!pairs.empty() && double(confirmed) < options.min_confirmed_fraction * double(pairs.size()))
    doubt = "ICP from " + options.layout_name + " gave consistent edges on only " + std::to_string(confirmed) +
            " of the " + std::to_string(pairs.size()) + " pairs it picked";
  if (options.fallback_candidates <= 0 || tied == n) return r;
  // Twice at most: the second time for components left where they were the first time.
  std::vector<std::string> placed_notes;
  bool guessed_any = false;
  for (int round = 0; round < 2; ++round) {
    std::string note;
    bool guessed = false;
    r = place_untied_scans(scans, r, round == 0 ? overlap : layout_overlap(scans, r.poses, po), options,
                           preprocessed, note, guessed);
    if (note.empty()) break;
    placed_notes.push_back(note);
    guessed_any = guessed_any || guessed;
  }
  r.warnings.insert(r.warnings.begin(), placed_notes.begin(), placed_notes.end());
  // In a room turned by 90 or 180 deg a scan matches one partner almost as well as right: a
  // placement no second edge agrees with is a guess (the bundled room from p13 + s19's FUSER-DF
  // layout, `fuser+icp --surrogate`: the four RANSAC edges of scan 4 turned it 89-121 deg, the
  // truth was 67), so it is checked too.
  if (guessed_any && options.min_confirmed_fraction > 0.0)
    doubt += std::string(doubt.empty() ? "" : "; ") + "the fallback placed scans by RANSAC edges no other edge agreed with";
  return r;
}

/// Scans of r's free-space conflicts re-placed one at a time (most conflicts first, then the
/// weakest accepted edges): the suspect's edges are cut, FPFH + RANSAC places it against the tied
/// scans with motions into observed free space refused (place_untied_scans), and the result is
/// kept if a second edge confirms the placement, it ties as many scans and has more
/// uncontradicted overlap. At most three suspects.
AlignResult repair_free_space_conflicts(const std::vector<Cloud>& scans, AlignResult r,
                                        std::vector<FreeSpaceConflict>& conflicts, const LayoutRefineOptions& options,
                                        const std::shared_ptr<PreprocessedScans>& preprocessed,
                                        const ScanViews& views) {
  const int n = static_cast<int>(scans.size());
  const PairSelectionOptions po = pair_options(options);
  std::vector<bool> tried(n, false), none(n, false);
  tried[options.reference] = true;  // the gauge stays where it is
  for (int attempt = 0; attempt < 3 && !conflicts.empty(); ++attempt) {
    const int u = most_contradicted(conflicts, edge_strength(r), none, tried);
    if (u < 0) break;
    tried[u] = true;
    AlignResult cut = r;
    for (auto& e : cut.edges)
      if (e.i == u || e.j == u) e.accepted = false;
    LayoutRefineOptions o = options;
    o.fallback_candidates = std::max(options.fallback_candidates, 8);  // its placed partners may be the wrong ones
    std::string note;
    bool guessed = false;
    AlignResult r2 = place_untied_scans(scans, cut, layout_overlap(scans, r.poses, po), o, preprocessed, note, guessed);
    if (!note.empty() && options.reselect_round) r2 = reselect_and_refine(scans, r2, options, preprocessed);
    auto c2 = free_space_conflicts(r2, views, options.free_space, options.threads);
    // A placement no second edge confirms is a guess: better left to the comparison with
    // classical-sparse than taken (held-out seeds 900000225 and 900000302: turned 90-180 deg).
    if (note.empty() || guessed ||
        tied_to_reference(r2, n, options.reference) < tied_to_reference(r, n, options.reference) ||
        uncontradicted_overlap(r2, c2) <= uncontradicted_overlap(r, conflicts)) {
      r.num_pair_registrations = r2.num_pair_registrations;  // the work spent on the attempt
      continue;
    }
    std::vector<std::string> warnings = r.warnings;
    warnings.insert(warnings.begin(), "scan " + std::to_string(u) +
                                          " contradicted what other scans' sensors saw (free-space violation); "
                                          "re-placed by FPFH + RANSAC and refined");
    warnings.insert(warnings.end(), r2.warnings.begin(), r2.warnings.end());
    r = std::move(r2);
    r.warnings = std::move(warnings);
    conflicts = std::move(c2);
  }
  return r;
}

}  // namespace

AlignResult reselect_and_refine(const std::vector<Cloud>& scans, const AlignResult& first,
                                const LayoutRefineOptions& options,
                                const std::shared_ptr<PreprocessedScans>& preprocessed) {
  for (const auto& p : first.poses)
    if (!is_valid_pose(p)) return first;
  // The first pairs were picked, and ICP started, from a layout: where it was a few degrees off,
  // some edges converged to a nearby wrong minimum that a chain of other edges agrees with (the
  // synthetic room of the quick start: scans 5-7 ended 9 cm off). Picked again from the refined
  // poses, the pairs are the ones that really overlap most, and ICP starts within a few voxels.
  // After classical-sparse this helps too (its edges come from RANSAC + ICP on a
  // descriptor-picked graph): synth_30 median RE / TE 0.67 deg / 2.32 cm -> 0.29 / 0.99.
  const PairSelectionOptions po = pair_options(options);
  const auto pairs = overlapping_pairs(layout_overlap(scans, first.poses, po), po);
  LayoutRefineOptions o2 = options;
  o2.max_correspondence_distance = 3.0 * (options.voxel > 0 ? options.voxel : auto_voxel(scans));
  o2.fallback_score = 0.0;  // the poses are already verified; a RANSAC edge would only add noise
  AlignResult r2 = refine_on_pairs(scans, first.poses, pairs, o2,
                                   preprocessed ? preprocessed : std::make_shared<PreprocessedScans>(), true);
  const int n = static_cast<int>(scans.size());
  if (tied_to_reference(r2, n, options.reference) < tied_to_reference(first, n, options.reference)) {
    AlignResult r = first;
    r.num_pair_registrations += pairs.size();
    return r;  // the second round lost an edge the first had: keep the first
  }
  r2.num_pair_registrations = first.num_pair_registrations + pairs.size();
  r2.warnings.insert(r2.warnings.begin(), first.warnings.begin(), first.warnings.end());
  return r2;
}

namespace {

/// refine_layout with the gauge at options.reference; `preprocessed` is shared by its rounds.
/// `reference_isolated`: as for refine_from_layout (then only its first pass is done).
AlignResult refine_layout_at_reference(const std::vector<Cloud>& scans, const PoseList& layout,
                                       const LayoutRefineOptions& options,
                                       const std::shared_ptr<PreprocessedScans>& preprocessed,
                                       bool* reference_isolated = nullptr) {
  std::string doubt;
  bool sparse_instead = false;
  AlignResult r = refine_from_layout(scans, layout, options, preprocessed, doubt, sparse_instead, reference_isolated);
  if (reference_isolated && *reference_isolated) return r;
  if (options.reselect_round) r = reselect_and_refine(scans, r, options, preprocessed);
  // Whether the scans are in sensor frames is decided on the layout's refined edges (mostly right
  // when there is anything to check) and, failing that, on classical-sparse's below.
  const ScanViews views = scan_views(scans, options, *preprocessed);
  bool free_space = !sparse_instead && free_space_applies(r, *views.pre, options.free_space);
  std::vector<FreeSpaceConflict> conflicts;
  if (free_space) {  // not after a hand-over: classical-sparse's result already, nothing to check it against
    conflicts = free_space_conflicts(r, views, options.free_space, options.threads);
    if (!conflicts.empty() && options.fallback_candidates > 0)
      r = repair_free_space_conflicts(scans, r, conflicts, options, preprocessed, views);
    if (!conflicts.empty()) {
      if (options.min_confirmed_fraction > 0.0) doubt += std::string(doubt.empty() ? "" : "; ") + describe(conflicts);
      else r.warnings.push_back(describe(conflicts) + "; not checked against classical-sparse");
    }
  }
  if (doubt.empty()) return without_repeated_warnings(std::move(r));
  // Mostly wrong minima with the layout's scans still tied (a prior that turned part of a room):
  // classical-sparse registers the scans too and the result with more uncontradicted overlap
  // wins. Wrong minima overlap less than right ones, and unregistered scans add nothing: on ten
  // doubtful held-out and sample runs the overlap alone picked the better result 7 times, the
  // worse once.
  AlignResult alt = register_sparse(scans, options, preprocessed);
  if (options.reselect_round) alt = reselect_and_refine(scans, alt, options, preprocessed);
  std::vector<FreeSpaceConflict> alt_conflicts;
  if (!free_space && !sparse_instead && free_space_applies(alt, *views.pre, options.free_space)) {
    free_space = true;
    conflicts = free_space_conflicts(r, views, options.free_space, options.threads);
  }
  if (free_space) alt_conflicts = free_space_conflicts(alt, views, options.free_space, options.threads);
  const double own = uncontradicted_overlap(r, conflicts), other = uncontradicted_overlap(alt, alt_conflicts);
  const bool take_alt = other > own;
  std::ostringstream note;
  note.precision(3);
  note << doubt << "; checked against classical-sparse (accepted-edge overlap " << own << " vs " << other;
  if (!conflicts.empty() || !alt_conflicts.empty())
    note << " without the scans free-space contradictions single out (" << conflicts.size() << " vs "
         << alt_conflicts.size() << " contradicting pairs)";
  note << "): ";
  AlignResult& kept = take_alt ? alt : r;
  note << (take_alt ? "classical-sparse's poses returned" : "kept");
  kept.num_pair_registrations = r.num_pair_registrations + alt.num_pair_registrations;
  kept.warnings.insert(kept.warnings.begin(), note.str());
  return without_repeated_warnings(std::move(kept));
}

int registered_count(const AlignResult& r) {
  return static_cast<int>(std::count(r.registered.begin(), r.registered.end(), true));
}

/// The scan the layout overlaps most with the others (valid poses only; the lowest index on ties),
/// among the scans of the largest component of r's accepted ICP edges.
int best_connected_scan(const std::vector<Cloud>& scans, const PoseList& layout, const AlignResult& r,
                        const LayoutRefineOptions& options) {
  const int n = static_cast<int>(scans.size());
  const std::vector<int> size = tied_component_sizes(r, n);
  const int largest = *std::max_element(size.begin(), size.end());
  const auto overlap = layout_overlap(scans, layout, pair_options(options));
  int best = -1;
  double most = -1.0;
  for (std::size_t i = 0; i < scans.size(); ++i) {
    if (!is_valid_pose(layout[i]) || size[i] < largest) continue;
    double sum = 0.0;
    for (std::size_t j = 0; j < scans.size(); ++j)
      if (j != i) sum += overlap[i][j];
    if (sum > most) {
      most = sum;
      best = static_cast<int>(i);
    }
  }
  return best;
}

}  // namespace

AlignResult refine_layout(const std::vector<Cloud>& scans, const PoseList& layout,
                          const LayoutRefineOptions& options) {
  const auto preprocessed = std::make_shared<PreprocessedScans>();  // every round, same voxel
  bool reference_isolated = false;
  AlignResult r = refine_layout_at_reference(scans, layout, options, preprocessed, &reference_isolated);
  const int n = static_cast<int>(scans.size());
  const int ref = options.reference;
  // Where registering from a tied scan does not apply after all (no anchor, or it registers no
  // more), the isolated layout is handed over as refine_from_layout would have: the same first
  // pass again (its preprocessing cached), then classical-sparse.
  auto handed_over = [&](std::size_t spent) {
    AlignResult s = refine_layout_at_reference(scans, layout, options, preprocessed);
    s.num_pair_registrations += spent;
    return s;
  };
  // An isolated reference's first pass keeps the untied scans at their layout poses.
  const int first_count = reference_isolated ? tied_to_reference(r, n, ref) : registered_count(r);
  if (n < 3 || 2 * first_count >= n) return reference_isolated ? handed_over(r.num_pair_registrations) : r;
  // The reference is tied to few scans (held-out 900000222 from its true poses: scan 0 to none,
  // 6 of the other 7 to each other; 900000319 from FUSER's layout, up to 12 deg off: scan 0 to none,
  // the others to each other, where classical-sparse then registered 5 scans 99-124 deg off), and
  // poses are relative to it, so the rest would stay unregistered. Registered from the
  // best-connected scan instead, the result is put in the reference's frame by the reference's
  // own edges if it has them, else by its layout pose.
  const int anchor = best_connected_scan(scans, layout, r, options);
  if (anchor < 0 || anchor == ref) return reference_isolated ? handed_over(r.num_pair_registrations) : r;
  LayoutRefineOptions o = options;
  o.reference = anchor;
  AlignResult a = refine_layout_at_reference(scans, layout, o, preprocessed);
  a.num_pair_registrations += r.num_pair_registrations;
  if (registered_count(a) <= first_count) {
    if (reference_isolated) return handed_over(a.num_pair_registrations);
    r.num_pair_registrations = a.num_pair_registrations;
    return r;
  }
  const std::vector<int> label = accepted_components(a, n);
  const bool tied = a.registered[ref] && label[ref] == label[anchor];
  const Pose ref_pose = tied ? a.poses[ref] : se3::inverse(layout[anchor]) * layout[ref];
  const Pose to_ref = se3::inverse(ref_pose);
  for (int v = 0; v < n; ++v)
    if (a.registered[v]) a.poses[v] = to_ref * a.poses[v];
  a.poses[ref] = Pose::Identity();
  a.registered[ref] = true;
  a.warnings.insert(a.warnings.begin(),
                    "ICP tied reference scan " + std::to_string(ref) + " to " +
                        std::to_string(tied_to_reference(r, n, ref) - 1) + " other scan(s); registered from scan " +
                        std::to_string(anchor) + ", which it tied to " + std::to_string(tied_to_reference(a, n, anchor) - 1) +
                        ", then put in the reference's frame by " +
                        (tied ? std::string("the reference's edges")
                              : "the reference's pose in " + options.layout_name + " (unverified)"));
  return a;
}

}  // namespace pcl_fuser::classical
