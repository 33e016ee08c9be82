"""What ICP from a layout does with scans it cannot tie to the reference (method icp from saved or
true poses, so the tests do not depend on the shipped model).

A reference scan that ICP ties to no other scan must not leave the others unregistered. Held-out
sequence 900000222, method icp from the true poses: scan 0 overlaps the rest too little for an
accepted edge, while ICP ties scans 1-3, 6 and others to each other. Poses are relative to the
reference, so all of them stayed unregistered (the layout was judged unreliable and
classical-sparse, from scan 0 too, registered nothing else). Registered from the best-connected
scan and put in scan 0's frame by its initial pose, the tied scans keep their true poses."""
import os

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


def saved_layout(name):
    """A layout from tests/data (scan_NNN names, in scan order)."""
    names, poses = pcl_fuser.read_poses(os.path.join(os.path.dirname(__file__), "..", "data", name))
    assert names == [f"scan_{k:03d}" for k in range(len(names))], names
    return list(poses)


def test_a_layout_tied_together_but_not_to_the_reference_is_not_handed_to_classical_sparse():
    """Before, ICP tying fewer than half of the scans to the reference sent every scan to
    classical-sparse, even when the others were tied to each other: on 900000328 it registered
    them 90-180 deg apart (RR 21%). Now scans 2-7 are registered from one of them and keep the
    layout's ICP-verified relative poses."""
    seq = generate_sequence(900000328, 8)
    gt = seq.poses
    layout = saved_layout("heldout_900000328_fuser_layout.txt")  # 9-38 deg off (against scan 3)
    r = pcl_fuser.register(seq.clouds, method="icp", initial_poses=layout, threads=2)
    assert any(w.startswith("ICP tied reference scan 0 to 1 other scan(s); registered from scan") for w in r.warnings), \
        r.warnings
    assert not any("classical-sparse instead" in w for w in r.warnings), r.warnings
    g3, p3 = np.linalg.inv(gt[3]), np.linalg.inv(r.poses[3])
    for k in (2, 4, 5, 6, 7):
        truth, got = g3 @ gt[k], p3 @ r.poses[k]
        assert rotation_error_deg(got, truth) < 2.0, (k, r.warnings)
        assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 0.05, (k, r.warnings)


def test_placing_an_untied_scan_does_not_flip_the_tied_ones():
    """Held-out 900000227 from FUSER's layout: ICP ties scans 0-6 at their true relative poses
    and leaves scan 7 (52 deg off) untied. Refined again after FPFH + RANSAC placed scan 7, a
    RANSAC edge between two of the tied scans (the room turned 180 deg, overlap 0.64 against the
    verified ICP edge's 0.30) flipped scans 2, 4, 5 and 6 (RR 32%). Edges between scans the first
    pass tied may no longer turn them more than the ICP gate."""
    seq = generate_sequence(900000227, 8)
    gt = seq.poses
    layout = saved_layout("heldout_900000227_fuser_layout.txt")
    r = pcl_fuser.register(seq.clouds, method="icp", initial_poses=layout, threads=2)
    assert any(w.startswith("scan(s) 7 were misplaced") for w in r.warnings), r.warnings
    g0 = np.linalg.inv(gt[0])
    for k in range(1, 7):
        truth = g0 @ gt[k]
        assert rotation_error_deg(r.poses[k], truth) < 2.0, (k, r.warnings)
        assert np.linalg.norm(r.poses[k][:3, 3] - truth[:3, 3]) < 0.05, (k, r.warnings)
