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
