"""fuser_align on bad input, through a subprocess: exit 2 with a one-line 'fuser_align: error:'
message that names the problem (and the file), never a crash, a traceback or a partial output
file; exit 0 on a good run. (Exit 1 = internal error; no user input should reach it.)"""
import os
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin"))
ALIGN = BIN / "fuser_align"

pytestmark = pytest.mark.skipif(not ALIGN.exists(), reason=f"fuser_align not built in {BIN}")


def write_ply(path, pts):
    pts = np.asarray(pts, dtype="<f4")
    header = (f"ply\nformat binary_little_endian 1.0\nelement vertex {len(pts)}\n"
              "property float x\nproperty float y\nproperty float z\nend_header\n").encode()
    Path(path).write_bytes(header + pts.tobytes())


def room(seed, n=3000):
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(0, 2, n), rng.uniform(0, 2, n)
    k = np.arange(n) % 3
    p = np.where((k == 0)[:, None], np.c_[a, b, 0 * a], np.where((k == 1)[:, None], np.c_[a, 0 * a, b / 2],
                                                                 np.c_[0 * a, b, a / 2]))
    return p + rng.normal(0, 0.003, p.shape)


@pytest.fixture()
def scans(tmp_path):
    d = tmp_path / "scans"
    d.mkdir()
    base = room(1)
    write_ply(d / "scan_000.ply", base)
    c, s = np.cos(0.2), np.sin(0.2)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    write_ply(d / "scan_001.ply", (base - [0.1, 0.05, 0]) @ R)
    return d


def run(*args, timeout=120):
    p = subprocess.run([str(ALIGN), *map(str, args)], capture_output=True, text=True, timeout=timeout)
    assert "Traceback" not in p.stderr and "terminate called" not in p.stderr, p.stderr
    assert p.returncode >= 0, f"killed by signal {-p.returncode}: {p.stderr}"
    return p


def expect_error(p, *parts):
    assert p.returncode == 2, (p.returncode, p.stdout, p.stderr)
    assert "fuser_align: error:" in p.stderr, p.stderr
    for part in parts:
        assert part in p.stderr, (part, p.stderr)


FAST = ("--method", "classical-sparse", "--voxel", "0.1", "--threads", "2", "--quiet")


def test_good_run_exits_0_and_writes_atomically(scans, tmp_path):
    out = tmp_path / "poses.txt"
    p = run(*FAST, "--out", out, scans)
    assert p.returncode == 0, p.stderr
    lines = out.read_text().split("\n")
    assert lines[0].startswith("scan_000 1 0 0 0")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["poses.txt", "scans"]


def test_timings_and_huge_pages_do_not_change_poses(scans, tmp_path):
    # --timings names every stage; the huge-page re-exec (default), opting out of it, and a
    # user's own GLIBC_TUNABLES give the same poses.
    outs = []
    for k, env in enumerate([{}, {"PCL_FUSER_HUGE_PAGES": "0"}, {"GLIBC_TUNABLES": "glibc.malloc.hugetlb=0"}]):
        out = tmp_path / f"poses{k}.txt"
        p = subprocess.run([str(ALIGN), "--method", "fuser+icp", "--threads", "2", "--quiet", "--timings",
                            "--out", str(out), str(scans)], capture_output=True, text=True, timeout=120,
                           env={**os.environ, **env})
        assert p.returncode == 0, p.stderr
        line = [x for x in p.stderr.splitlines() if "stage times:" in x]
        assert len(line) == 1, p.stderr
        for stage in ("read", "load model", "fuser", "pairs", "total"):
            assert stage in line[0], line[0]
        outs.append(out.read_text())
    assert outs[0] == outs[1] == outs[2]


def test_missing_input_and_too_few_scans(scans, tmp_path):
    expect_error(run(*FAST, tmp_path / "nope"), str(tmp_path / "nope"))
    expect_error(run(*FAST, scans / "scan_000.ply"), "scan_000.ply", "not a folder")  # one positional = a folder
    one = tmp_path / "one"
    one.mkdir()
    write_ply(one / "scan_000.ply", room(3))
    expect_error(run(*FAST, one), "at least two")
    empty = tmp_path / "empty"
    empty.mkdir()
    expect_error(run(*FAST, empty), str(empty))


@pytest.mark.parametrize("args, message", [
    (("--method", "fuzer"), "unknown method 'fuzer'"),
    (("--voxel", "-1"), "voxel size"),
    (("--voxel", "abc"), "abc"),
    (("--threads", "-2"), "thread count"),
    (("--reference", "5"), "reference index 5 is out of range for 2 scans"),
    (("--steps", "0"), "diffusion steps"),
    (("--method", "fuser-df", "--steps", "1000000000"), "diffusion steps must be in 1..1000"),
    (("--threads", "100000"), "thread count must be in 0..1024"),
    (("--threads", "4294967297"), "--threads: 4294967297 is out of range"),
    (("--reference", "4294967297"), "--reference: 4294967297 is out of range"),
    (("--max-points", "-5"), "--max-points"),
    (("--no-such-option",), "no-such-option"),
])
def test_bad_parameters(scans, args, message):
    base = ["--method", "classical-sparse", "--voxel", "0.1", "--threads", "2", "--quiet"]
    for k in range(0, len(args) - 1, 2):  # later options override earlier ones
        if args[k] in base:
            i = base.index(args[k])
            del base[i:i + 2]
    expect_error(run(*base, *args, scans), message)


def write_pcd(path, pts):
    pts = np.asarray(pts, dtype="<f4")
    header = (f"# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
              f"WIDTH {len(pts)}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {len(pts)}\nDATA binary\n").encode()
    Path(path).write_bytes(header + pts.tobytes())


def test_pcd_input_and_a_dangling_scan_link(scans, tmp_path):
    # .pcd files as arguments and as a folder give the PLY run's poses (the CLI registers PCL's reader).
    pcd = tmp_path / "pcd"
    pcd.mkdir()
    ply_out, pcd_out, folder_out = tmp_path / "ply.txt", tmp_path / "pcd.txt", tmp_path / "folder.txt"
    assert run(*FAST, "--out", ply_out, scans / "scan_000.ply", scans / "scan_001.ply").returncode == 0
    for k in range(2):
        data = (scans / f"scan_00{k}.ply").read_bytes()
        write_pcd(pcd / f"scan_00{k}.pcd", np.frombuffer(data[data.index(b"end_header\n") + 11:], "<f4").reshape(-1, 3))
    p = run(*FAST, "--out", pcd_out, pcd / "scan_000.pcd", pcd / "scan_001.pcd")
    assert p.returncode == 0, p.stderr
    assert run(*FAST, "--out", folder_out, pcd).returncode == 0
    assert pcd_out.read_text() == folder_out.read_text()
    assert pcd_out.read_text().split("\n")[1].split()[1:] == ply_out.read_text().split("\n")[1].split()[1:]
    # A scan name that points nowhere is named, whatever the folder's listing order.
    (scans / "scan_002.ply").symlink_to(tmp_path / "missing.ply")
    expect_error(run(*FAST, scans), "scan_002.ply", "cannot read scan file")


def test_damaged_scan_files_are_named(scans):
    data = (scans / "scan_001.ply").read_bytes()
    (scans / "scan_001.ply").write_bytes(data[:-100])
    expect_error(run(*FAST, scans), "scan_001.ply", "truncated")
    (scans / "scan_001.ply").write_bytes(b"ply\nformat binary_middle_endian 1.0\nend_header\n")
    expect_error(run(*FAST, scans), "scan_001.ply", "format")
    (scans / "scan_001.ply").write_bytes(b"\x00\x01garbage")
    expect_error(run(*FAST, scans), "scan_001.ply", "not a PLY")
    nan = np.full((100, 3), np.nan)
    write_ply(scans / "scan_001.ply", nan)
    expect_error(run(*FAST, scans), "scan 1 has no finite points")


def test_bad_ground_truth_and_model_files(scans, tmp_path):
    gt = tmp_path / "gt.txt"
    gt.write_text("scan_000 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\nscan_001 1 0 0 0 0 1 0 0 0 0 1 0\n")
    expect_error(run(*FAST, "--gt", gt, scans), str(gt), "line 2")
    gt.write_text("scan_000 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n")
    expect_error(run(*FAST, "--gt", gt, scans), "scan_001")
    log = tmp_path / "gt.log"
    log.write_text("0 1 2\n1 0 0 0\n0 5 0 0\n0 0 1 0\n0 0 0 1\n")
    expect_error(run(*FAST, "--gt", log, scans), str(log), "not a rotation")
    expect_error(run(*FAST, "--gt", tmp_path / "gt.xyz", scans), "gt.xyz")
    model = tmp_path / "model.safetensors"
    model.write_bytes(struct.pack("<Q", 1000) + b"{}")
    expect_error(run("--method", "fuser", "--model", model, "--quiet", scans), str(model), "header length")
    model.write_bytes(b"\x01\x02")
    expect_error(run("--method", "fuser", "--model", model, "--quiet", scans), str(model), "truncated")


def test_icp_refines_the_initial_poses_of_init(scans, tmp_path):
    # scan_001 = (scan_000 - d) @ R, so its pose (into scan_000) is p = R q + d.
    c, s = np.cos(0.2), np.sin(0.2)
    truth = np.eye(4)
    truth[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    truth[:3, 3] = [0.1, 0.05, 0.0]
    start = truth.copy()
    start[:3, 3] += [0.06, -0.04, 0.03]  # a few cm and ...
    c2, s2 = np.cos(0.06), np.sin(0.06)  # ... 3.4 deg off
    start[:3, :3] = start[:3, :3] @ np.array([[c2, -s2, 0], [s2, c2, 0], [0, 0, 1]])
    init = tmp_path / "init.txt"
    init.write_text("scan_000 " + " ".join(map(str, np.eye(4).ravel())) + "\n"
                    "scan_001 " + " ".join(map(str, start.ravel())) + "\n")
    out = tmp_path / "refined.txt"
    p = run("--method", "icp", "--init", init, "--threads", "2", "--quiet", "--out", out, scans)
    assert p.returncode == 0, p.stderr
    got = np.array(out.read_text().split("\n")[1].split()[1:], dtype=float).reshape(4, 4)
    assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 0.01, got
    assert np.abs(got[:3, :3] - truth[:3, :3]).max() < 0.01, got
    expect_error(run("--method", "icp", "--quiet", scans), "--method icp", "--init")
    expect_error(run(*FAST, "--init", init, scans), "--init", "classical-sparse")
    init.write_text("scan_000 " + " ".join(map(str, np.eye(4).ravel())) + "\n")  # scan_001 unknown
    p = run("--method", "icp", "--init", init, "--threads", "2", "--out", out, scans)
    assert p.returncode == 0, p.stderr
    assert "has no pose for 1 scan(s) (first: scan_001); icp places them by FPFH + RANSAC" in p.stderr, p.stderr
    got = np.array(out.read_text().split("\n")[1].split()[1:], dtype=float).reshape(4, 4)
    assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 0.01, got
    assert np.abs(got[:3, :3] - truth[:3, :3]).max() < 0.01, got
    init.write_text("other_000 " + " ".join(map(str, np.eye(4).ravel())) + "\n")
    expect_error(run("--method", "icp", "--init", init, "--quiet", scans), str(init), "no initial pose for any scan")
    # A KITTI / KISS-ICP pose file (12 values a line, no names: by order), in and out.
    kitti = tmp_path / "poses_kitti.txt"
    kitti.write_text("\n".join(" ".join(map(str, T[:3].ravel())) for T in (np.eye(4), start)) + "\n")
    out = tmp_path / "refined.kitti"
    p = run("--method", "icp", "--init", kitti, "--threads", "2", "--quiet", "--out", out, scans)
    assert p.returncode == 0, p.stderr
    rows = [line.split() for line in out.read_text().splitlines()]
    assert [len(r) for r in rows] == [12, 12], rows
    got = np.vstack([np.array(rows[1], dtype=float).reshape(3, 4), [0, 0, 0, 1]])
    assert np.linalg.norm(got[:3, 3] - truth[:3, 3]) < 0.01, got
    assert np.abs(got[:3, :3] - truth[:3, :3]).max() < 0.01, got
    kitti.write_text(" ".join(map(str, np.eye(4)[:3].ravel())) + "\n")  # one pose for two scans
    expect_error(run("--method", "icp", "--init", kitti, "--quiet", scans), str(kitti), "1 poses and no names")


def test_failed_outputs_leave_no_partial_file(scans, tmp_path):
    target = tmp_path / "out.g2o"
    target.mkdir()
    expect_error(run(*FAST, "--out", target, scans), "out.g2o")
    assert list(target.iterdir()) == []
    expect_error(run(*FAST, "--out", tmp_path / "no" / "dir" / "p.txt", scans), "p.txt")
    expect_error(run(*FAST, "--out", tmp_path / "poses.xyz", scans), "poses.xyz")
    merged = tmp_path / "merged.ply"
    merged.mkdir()
    expect_error(run(*FAST, "--merged", merged, scans), "merged.ply")
    assert sorted(x.name for x in tmp_path.iterdir()) == ["merged.ply", "out.g2o", "scans"]


def test_unknown_output_format_fails_before_the_work(tmp_path):
    # Checked before the scans are read: the error names the --out file, not the missing folder.
    expect_error(run(*FAST, "--out", tmp_path / "poses.xyz", tmp_path / "no_such_folder"), "poses.xyz",
                 "unknown pose file extension")
