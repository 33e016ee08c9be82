"""Loaders: PLY/PCD/PNG readers, section-1 folders, 3DMatch RGB-D frames and fragments, exports."""
import os
import shutil
import struct
import zlib

import numpy as np
import pytest

from fuser_train.data import (Sequence, load_3dmatch_fragments, load_3dmatch_rgbd, load_folder,
                              load_frames_export, save_folder)
from fuser_train.overlap import overlap_ratio
from fuser_train.pcd_io import read_pcd_xyz
from fuser_train.ply_io import read_ply_xyz, write_ply_xyz
from fuser_train.png16 import read_png_gray

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SHARED = os.environ.get("PCL_FUSER_SHARED_DATA") or os.path.join(REPO, "..", "shared", "data")
RGBD = os.path.join(SHARED, "3dmatch_toolbox_rgbd_clip10")
FRAG = os.path.join(SHARED, "3dmatch_redkitchen_frag6")
needs_shared = pytest.mark.skipif(not os.path.isdir(RGBD), reason=f"shared data not found at {SHARED}")


# ------------------------------------------------------------------ file formats

def test_ply_roundtrip_and_variants(tmp_path):
    pts = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    write_ply_xyz(tmp_path / "a.ply", pts)
    assert np.array_equal(read_ply_xyz(tmp_path / "a.ply"), pts)
    # big-endian double with extra properties, a preceding element and a face list after
    rec = np.zeros(50, dtype=[("nx", ">f4"), ("x", ">f8"), ("y", ">f8"), ("z", ">f8"), ("red", "u1")])
    rec["x"], rec["y"], rec["z"] = pts.T
    head = ("ply\nformat binary_big_endian 1.0\ncomment test\nelement camera 1\nproperty int id\n"
            "element vertex 50\nproperty float nx\nproperty double x\nproperty double y\n"
            "property double z\nproperty uchar red\nelement face 1\nproperty list uchar int vertex_indices\n"
            "end_header\n").encode()
    (tmp_path / "b.ply").write_bytes(head + struct.pack(">i", 7) + rec.tobytes() + b"\x03" + b"\x00" * 12)
    assert np.allclose(read_ply_xyz(tmp_path / "b.ply"), pts)
    lines = "\n".join(f"{x} {y} {z} 1 2" for x, y, z in pts.astype(np.float64))
    (tmp_path / "c.ply").write_text("ply\nformat ascii 1.0\nelement vertex 50\nproperty float x\n"
                                    "property float y\nproperty float z\nproperty int a\nproperty int b\n"
                                    f"end_header\n{lines}\n")
    assert np.allclose(read_ply_xyz(tmp_path / "c.ply"), pts, atol=1e-6)


def test_ply_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="nope.ply"):
        read_ply_xyz(tmp_path / "nope.ply")
    (tmp_path / "bad.ply").write_bytes(b"hello\n")
    with pytest.raises(ValueError, match="bad.ply.*not a PLY"):
        read_ply_xyz(tmp_path / "bad.ply")
    write_ply_xyz(tmp_path / "t.ply", np.zeros((10, 3)))
    data = (tmp_path / "t.ply").read_bytes()
    (tmp_path / "t.ply").write_bytes(data[:-5])
    with pytest.raises(ValueError, match="truncated"):
        read_ply_xyz(tmp_path / "t.ply")
    (tmp_path / "noz.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\n"
                                      "property float y\nend_header\n1 2\n")
    with pytest.raises(ValueError, match="lacks"):
        read_ply_xyz(tmp_path / "noz.ply")


def test_pcd_ascii_and_binary(tmp_path):
    pts = np.random.default_rng(1).normal(size=(20, 3)).astype(np.float32)
    head = "VERSION .7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n" \
           "WIDTH 20\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 20\n"
    body = "\n".join(f"{x:.9g} {y:.9g} {z:.9g} 5" for x, y, z in pts)
    (tmp_path / "a.pcd").write_text(head + "DATA ascii\n" + body + "\n")
    assert np.allclose(read_pcd_xyz(tmp_path / "a.pcd"), pts)
    rec = np.zeros(20, dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("i", "<f4")])
    rec["x"], rec["y"], rec["z"] = pts.T
    rec["x"][3] = np.nan  # organised-cloud padding is dropped
    (tmp_path / "b.pcd").write_bytes((head + "DATA binary\n").encode() + rec.tobytes())
    got = read_pcd_xyz(tmp_path / "b.pcd")
    assert got.shape == (19, 3) and np.array_equal(got, np.delete(pts, 3, axis=0))
    (tmp_path / "c.pcd").write_bytes((head + "DATA binary_compressed\n").encode())
    with pytest.raises(ValueError, match="binary_compressed"):
        read_pcd_xyz(tmp_path / "c.pcd")


def _encode_png16(img, filters):
    """Reference encoder: 16-bit grayscale PNG, row ``y`` using filter ``filters[y]``."""
    h, w = img.shape
    raw = np.zeros((h, w, 2), dtype=np.int64)
    raw[:, :, 0], raw[:, :, 1] = img >> 8, img & 255
    raw = raw.reshape(h, w * 2)
    out = bytearray()
    for y in range(h):
        prior = raw[y - 1] if y > 0 else np.zeros(w * 2, dtype=np.int64)
        row, f = raw[y], filters[y]
        line = []
        for i in range(w * 2):
            a = row[i - 2] if i >= 2 else 0
            b = prior[i]
            c = prior[i - 2] if i >= 2 else 0
            if f == 0:
                pred = 0
            elif f == 1:
                pred = a
            elif f == 2:
                pred = b
            elif f == 3:
                pred = (a + b) // 2
            else:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                pred = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            line.append((row[i] - pred) % 256)
        out += bytes([f] + line)

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 16, 0, 0, 0, 0)) +
            chunk(b"IDAT", zlib.compress(bytes(out))) + chunk(b"IEND", b""))


def test_png16_all_filters(tmp_path):
    rng = np.random.default_rng(2)
    img = rng.integers(0, 65536, size=(10, 13)).astype(np.int64)
    img[4:7] = 1000 + np.arange(13)  # smooth rows too
    filters = [0, 1, 2, 3, 4, 4, 3, 2, 1, 0]
    (tmp_path / "f.png").write_bytes(_encode_png16(img, filters))
    got = read_png_gray(tmp_path / "f.png")
    assert got.dtype == np.uint16 and np.array_equal(got, img)
    (tmp_path / "g.png").write_bytes(_encode_png16(img, [2] * 10))  # fast path (None/Up only)
    assert np.array_equal(read_png_gray(tmp_path / "g.png"), img)
    (tmp_path / "x.png").write_bytes(b"notapng")
    with pytest.raises(ValueError, match="not a PNG"):
        read_png_gray(tmp_path / "x.png")


@needs_shared
def test_png16_matches_pil_on_real_depth():
    Image = pytest.importorskip("PIL.Image")
    p = os.path.join(RGBD, "raw", "rgbd-frames__frame-000008.depth.png")
    assert np.array_equal(read_png_gray(p), np.array(Image.open(p)).astype(np.uint16))


# ------------------------------------------------------------------ folders

def test_save_load_roundtrip_and_errors(tmp_path):
    rng = np.random.default_rng(3)
    clouds = [rng.normal(size=(n, 3)).astype(np.float32) for n in (5, 7)]
    poses = np.stack([np.eye(4), np.eye(4)])
    poses[1, :3, 3] = [0.1, 0.2, 0.3]
    save_folder(Sequence(clouds, poses), tmp_path / "s", "# test\n")
    seq = load_folder(tmp_path / "s")
    assert seq.names == ["scan_000", "scan_001"]
    assert all(np.array_equal(a, b) for a, b in zip(seq.clouds, clouds))
    assert np.array_equal(seq.poses, poses)
    with open(tmp_path / "s" / "poses.txt", "a") as f:
        f.write("scan_002.ply 1 0 0\n")
    with pytest.raises(ValueError, match=r"poses.txt:3"):
        load_folder(tmp_path / "s")
    with pytest.raises(FileNotFoundError, match="poses.txt"):
        load_folder(tmp_path)
    with pytest.raises(ValueError):
        Sequence(clouds, poses[:1])


@needs_shared
@pytest.mark.parametrize("name", ["3dmatch_redkitchen_frag6", "3dmatch_toolbox_rgbd_clip10", "stanford_bunny"])
def test_load_shared_folders(name):
    folder = os.path.join(SHARED, name)
    seq = load_folder(folder)
    counts = {}
    with open(os.path.join(folder, "name_map.txt")) as f:
        for line in f:
            tok = line.split()
            counts[os.path.splitext(tok[0])[0]] = int(tok[2])
    assert len(seq) == len(counts) >= 6
    for n, c, T in zip(seq.names, seq.clouds, seq.poses):
        assert len(c) == counts[n]
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-4)


# ------------------------------------------------------------------ 3DMatch

@needs_shared
def test_rgbd_frames_reproduce_shared_scans():
    ref = load_folder(RGBD)
    seq = load_3dmatch_rgbd(os.path.join(RGBD, "raw"), frames=range(8, 58, 5), stride=2, max_depth=6.0)
    assert seq.names[0] == "frame-000008" and len(seq) == 10
    for a, b in zip(seq.clouds, ref.clouds):
        assert a.shape == b.shape
        assert np.abs(a - b).max() < 1e-6
    assert np.abs(seq.poses - ref.poses).max() < 1e-4  # poses.txt holds SO(3)-projected rotations
    # GT check: scan 9 onto scan 0 overlaps with the GT poses, not with inverted ones
    w = seq.world_clouds()
    good = overlap_ratio(w[9], w[0], radius=0.03, max_points=3000)
    inv = [np.linalg.inv(T) for T in seq.poses]
    wi = [c.astype(np.float64) @ T[:3, :3].T + T[:3, 3] for c, T in zip(seq.clouds, inv)]
    bad = overlap_ratio(wi[9], wi[0], radius=0.03, max_points=3000)
    assert good > 0.7 and bad < 0.3, (good, bad)
    with pytest.raises(FileNotFoundError, match="frame 7"):
        load_3dmatch_rgbd(os.path.join(RGBD, "raw"), frames=[7])


def _shared_log():
    return os.path.join(FRAG, "gt_3DMatch_7-scenes-redkitchen.log")


@needs_shared
def test_fragments_with_gt_log(tmp_path):
    for k in range(6):
        os.symlink(os.path.join(FRAG, f"scan_{k:03d}.ply"), tmp_path / f"cloud_bin_{k}.ply")
    seq = load_3dmatch_fragments(tmp_path, _shared_log())
    ref = load_folder(FRAG)
    assert seq.names == [f"cloud_bin_{k}" for k in range(6)]
    assert np.allclose(seq.poses[0], np.eye(4))
    assert np.abs(seq.poses - ref.poses).max() < 1e-6
    w = seq.world_clouds()
    assert overlap_ratio(w[1], w[0], radius=0.03, max_points=3000) > 0.6
    # a fragment without any pair to the others is an error naming it
    (tmp_path / "lonely").mkdir()
    for k in (0, 59):
        os.symlink(os.path.join(FRAG, "scan_000.ply"), tmp_path / "lonely" / f"cloud_bin_{k}.ply")
    log = tmp_path / "one.log"
    log.write_text("0 1 60\n1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n")
    with pytest.raises(ValueError, match=r"\[59\]"):
        load_3dmatch_fragments(tmp_path / "lonely", log)
    log.write_text("0 1 60\n1 0 0\n")
    with pytest.raises(ValueError, match="one.log"):
        load_3dmatch_fragments(tmp_path, log)


@needs_shared
def test_frames_export_layout(tmp_path):
    raw = os.path.join(RGBD, "raw")
    (tmp_path / "depth").mkdir()
    (tmp_path / "pose").mkdir()
    (tmp_path / "intrinsic").mkdir()
    K = np.loadtxt(os.path.join(raw, "camera-intrinsics.txt"))
    K4 = np.eye(4)
    K4[:3, :3] = K
    np.savetxt(tmp_path / "intrinsic" / "intrinsic_depth.txt", K4)
    for stem, fid in ((0, 8), (1, 13), (2, 18), (10, 23)):
        shutil.copy(os.path.join(raw, f"rgbd-frames__frame-{fid:06d}.depth.png"), tmp_path / "depth" / f"{stem}.png")
        shutil.copy(os.path.join(raw, f"rgbd-frames__frame-{fid:06d}.pose.txt"), tmp_path / "pose" / f"{stem}.txt")
    np.savetxt(tmp_path / "pose" / "2.txt", np.full((4, 4), -np.inf))  # lost tracking -> skipped
    seq = load_frames_export(tmp_path)
    ref = load_3dmatch_rgbd(raw, frames=[8, 13, 23])
    assert seq.names == ["0", "1", "10"]  # numeric order, invalid pose skipped
    for a, b in zip(seq.clouds, ref.clouds):
        assert np.array_equal(a, b)
    assert np.allclose(seq.poses, ref.poses)
    os.remove(tmp_path / "intrinsic" / "intrinsic_depth.txt")
    with pytest.raises(FileNotFoundError, match="intrinsic"):
        load_frames_export(tmp_path)
