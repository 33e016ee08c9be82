"""A reference scan that ICP ties to no other scan must not leave the others unregistered. Held-out
sequence 900000222, method icp from the true poses: scan 0 overlaps the rest too little for an
accepted edge, while ICP ties scans 1-3, 6 and others to each other. Poses are relative to the
reference, so all of them stayed unregistered (the layout was judged unreliable and
classical-sparse, from scan 0 too, registered nothing else). Registered from the best-connected
scan and put in scan 0's frame by its initial pose, the tied scans keep their true poses."""
import numpy as np
import pytest

pcl_fuser = pytest.importorskip("pcl_fuser", reason="pcl_fuser module not built (build*/python)")
from fuser_train.synth import generate_sequence  # noqa: E402


def rotation_error_deg(A, B):
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def test_scans_tied_to_each_other_but_not_to_the_reference_are_registered():
    seq = generate_sequence(900000222, 8)  # held-out seed (training uses < 10^6)
    gt = seq.poses
    r = pcl_fuser.register(seq.clouds, method="icp", initial_poses=gt, threads=2)
    assert any(w.startswith("ICP tied reference scan 0 to 0 other scan(s); registered from scan")
               and w.endswith("by the reference's pose in the initial poses (unverified)") for w in r.warnings), r.warnings
    assert np.allclose(r.poses[0], np.eye(4))
    g0 = np.linalg.inv(gt[0])
    for k in (1, 2, 3, 6):  # tied by ICP to the anchor; in scan 0's gauge, like the result
        truth = g0 @ gt[k]
        assert rotation_error_deg(r.poses[k], truth) < 3.0, (k, r.warnings)
        assert np.linalg.norm(r.poses[k][:3, 3] - truth[:3, 3]) < 0.10, (k, r.warnings)


# FUSER's layout of held-out sequence 900000328 (shipped prior of session 40, 5 decimals): scans
# 2-7 within a few degrees of each other, scans 0 and 1 off. ICP ties scan 0 only to scan 1, and
# scans 2-7 to each other.
LAYOUT_900000328 = np.array([
    [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]],
    [[0.98358, 0.06436, -0.16858, 0.004], [-0.06305, 0.99792, 0.01316, 0.01184], [0.16908, -0.00232, 0.9856, -0.00929]],
    [[0.08447, 0.40394, -0.91088, -0.15471], [-0.39887, 0.85142, 0.34058, 0.07191], [0.91311, 0.33455, 0.23303, -0.03333]],
    [[-0.52936, 0.30074, -0.79331, -0.07928], [-0.35163, 0.7732, 0.52775, -0.14624], [0.7721, 0.55832, -0.30355, 0.45153]],
    [[-0.90666, 0.09355, -0.41136, 0.24426], [-0.18455, 0.78889, 0.58617, -0.15483], [0.37936, 0.60737, -0.69799, 0.45065]],
    [[-0.9374, 0.06321, -0.34246, 0.19604], [-0.15493, 0.80501, 0.57267, -0.13709], [0.31188, 0.58988, -0.74483, 0.39889]],
    [[-0.90457, 0.09952, -0.41454, 0.1046], [-0.18747, 0.78045, 0.59645, -0.04648], [0.38288, 0.61725, -0.68732, 0.16412]],
    [[-0.98798, -0.08299, 0.13039, 0.00591], [0.03451, 0.70386, 0.7095, -0.02051], [-0.15066, 0.70548, -0.69253, 0.11508]],
])


def rigid(rows):
    """A 3x4 block, rounded, back to a 4x4 rigid transform (nearest rotation)."""
    T = np.eye(4)
    u, _, vt = np.linalg.svd(rows[:, :3])
    T[:3, :3] = u @ vt
    T[:3, 3] = rows[:, 3]
    return T


def test_a_layout_tied_together_but_not_to_the_reference_is_not_handed_to_classical_sparse():
    """Before, ICP tying fewer than half of the scans to the reference sent every scan to
    classical-sparse, even when the others were tied to each other: on 900000328 it registered
    them 90-180 deg apart (RR 21%). Now scans 2-7 are registered from one of them and keep the
    layout's ICP-verified relative poses."""
    seq = generate_sequence(900000328, 8)
    gt = seq.poses
    layout = [rigid(rows) for rows in LAYOUT_900000328]
    r = pcl_fuser.register(seq.clouds, method="icp", initial_poses=layout, threads=2)
    assert any(w.startswith("ICP tied reference scan 0 to 1 other scan(s); registered from scan") for w in r.warnings), \
        r.warnings
    assert not any("classical-sparse instead" in w for w in r.warnings), r.warnings
    g3, p3 = np.linalg.inv(gt[3]), np.linalg.inv(r.poses[3])
    for k in (2, 4, 5, 6, 7):
        truth, got = g3 @ gt[k], p3 @ r.poses[k]
        assert rotation_error_deg(got, truth) < 2.0, (k, r.warnings)
        assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 0.05, (k, r.warnings)
