"""Minimal PLY reader/writer for xyz point clouds (numpy only).

Reads binary little/big-endian and ascii PLY; keeps only the x, y, z properties of the
``vertex`` element (float or double), skipping any other properties and elements that
come before it. Writes binary little-endian float32 xyz.
"""
import os

import numpy as np

_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


def _parse_header(path, f):
    first = f.readline()
    if first.strip() != b"ply":
        raise ValueError(f"{path}: not a PLY file (missing 'ply' magic)")
    fmt = None
    elements = []  # [name, count, [(prop_name, dtype or ('list', count_t, item_t))]]
    while True:
        line = f.readline()
        if not line:
            raise ValueError(f"{path}: PLY header has no 'end_header'")
        tok = line.decode("ascii", "replace").split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        if tok[0] == "end_header":
            break
        if tok[0] == "format":
            fmt = tok[1]
        elif tok[0] == "element":
            elements.append([tok[1], int(tok[2]), []])
        elif tok[0] == "property":
            if not elements:
                raise ValueError(f"{path}: PLY property before any element")
            if tok[1] == "list":
                if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES:
                    raise ValueError(f"{path}: unknown PLY list type in '{line.strip()}'")
                elements[-1][2].append((tok[4], ("list", _PLY_TYPES[tok[2]], _PLY_TYPES[tok[3]])))
            else:
                if tok[1] not in _PLY_TYPES:
                    raise ValueError(f"{path}: unknown PLY property type '{tok[1]}'")
                elements[-1][2].append((tok[2], _PLY_TYPES[tok[1]]))
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise ValueError(f"{path}: unsupported PLY format '{fmt}'")
    return fmt, elements


def read_ply_xyz(path):
    """Return the vertex positions of a PLY file as an (M, 3) float32 array."""
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: PLY file not found")
    with open(path, "rb") as f:
        fmt, elements = _parse_header(path, f)
        names = [e[0] for e in elements]
        if "vertex" not in names:
            raise ValueError(f"{path}: PLY has no 'vertex' element")
        if fmt == "ascii":
            return _read_ascii(path, f, elements)
        endian = "<" if fmt == "binary_little_endian" else ">"
        for name, count, props in elements:
            if any(isinstance(t, tuple) for _, t in props):
                if name == "vertex":
                    raise ValueError(f"{path}: list properties in 'vertex' are not supported")
                raise ValueError(f"{path}: element '{name}' with list properties precedes 'vertex'")
            dtype = np.dtype([(p, endian + t) for p, t in props])
            raw = f.read(dtype.itemsize * count)
            if len(raw) != dtype.itemsize * count:
                raise ValueError(f"{path}: PLY truncated in element '{name}'")
            if name == "vertex":
                data = np.frombuffer(raw, dtype=dtype, count=count)
                return _xyz_from_struct(path, data)
    raise AssertionError("unreachable")


def _xyz_from_struct(path, data):
    missing = [c for c in "xyz" if c not in data.dtype.names]
    if missing:
        raise ValueError(f"{path}: PLY vertex element lacks properties {missing}")
    xyz = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
    return np.ascontiguousarray(xyz)


def _read_ascii(path, f, elements):
    lines = f.read().decode("ascii", "replace").splitlines()
    pos = 0
    for name, count, props in elements:
        if name != "vertex":
            pos += count  # one line per item in ascii PLY
            continue
        pnames = [p for p, _ in props]
        if any(isinstance(t, tuple) for _, t in props):
            raise ValueError(f"{path}: list properties in 'vertex' are not supported")
        missing = [c for c in "xyz" if c not in pnames]
        if missing:
            raise ValueError(f"{path}: PLY vertex element lacks properties {missing}")
        rows = lines[pos:pos + count]
        if len(rows) != count:
            raise ValueError(f"{path}: PLY truncated: {len(rows)} of {count} vertices")
        try:
            table = np.array([r.split()[:len(pnames)] for r in rows], dtype=np.float64)
        except ValueError as exc:
            raise ValueError(f"{path}: bad ascii PLY vertex line ({exc})") from None
        if table.ndim != 2 or table.shape[1] != len(pnames):
            raise ValueError(f"{path}: ascii PLY vertex lines have too few values")
        cols = [pnames.index(c) for c in "xyz"]
        return np.ascontiguousarray(table[:, cols].astype(np.float32))
    raise AssertionError("unreachable")


def write_ply_xyz(path, points):
    """Write an (M, 3) array as binary little-endian float32 xyz PLY."""
    pts = np.asarray(points, dtype=np.float32)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{path}: points must have shape (M, 3), got {pts.shape}")
    header = ("ply\nformat binary_little_endian 1.0\n"
              f"element vertex {len(pts)}\nproperty float x\nproperty float y\n"
              "property float z\nend_header\n")
    with open(path, "wb") as f:
        f.write(header.encode("ascii"))
        f.write(np.ascontiguousarray(pts, dtype="<f4").tobytes())
