"""Minimal PCD reader (ascii and binary) returning xyz as float32."""
import os

import numpy as np

_PCD_TYPES = {("F", 4): "f4", ("F", 8): "f8", ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4",
              ("I", 8): "i8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8"}


def read_pcd_xyz(path):
    """Return the x, y, z fields of a PCD file (ascii or binary) as (M, 3) float32.

    Points with a non-finite coordinate (PCL's NaN padding of organised clouds) are dropped.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: PCD file not found")
    with open(path, "rb") as f:
        header = {}
        while True:
            line = f.readline()
            if not line:
                raise ValueError(f"{path}: PCD header has no DATA line")
            tok = line.decode("ascii", "replace").split()
            if not tok or tok[0].startswith("#"):
                continue
            header[tok[0].upper()] = tok[1:]
            if tok[0].upper() == "DATA":
                break
        body = f.read()
    try:
        fields = header["FIELDS"]
        sizes = [int(s) for s in header["SIZE"]]
        types = header["TYPE"]
        counts = [int(c) for c in header.get("COUNT", ["1"] * len(fields))]
        npts = int(header["POINTS"][0]) if "POINTS" in header else \
            int(header["WIDTH"][0]) * int(header["HEIGHT"][0])
    except (KeyError, ValueError, IndexError):
        raise ValueError(f"{path}: PCD header lacks FIELDS/SIZE/TYPE/POINTS") from None
    missing = [c for c in "xyz" if c not in fields]
    if missing:
        raise ValueError(f"{path}: PCD has no fields {missing}")
    mode = header["DATA"][0].lower()
    if mode == "ascii":
        rows = body.decode("ascii", "replace").split("\n")
        rows = [r for r in rows if r.strip()][:npts]
        table = np.array([r.split() for r in rows], dtype=np.float64).reshape(len(rows), -1)
        col, cols = 0, {}
        for name, cnt in zip(fields, counts):
            cols[name] = col
            col += cnt
        xyz = table[:, [cols["x"], cols["y"], cols["z"]]]
    elif mode == "binary":
        dt = []
        for name, size, typ, cnt in zip(fields, sizes, types, counts):
            if (typ.upper(), size) not in _PCD_TYPES:
                raise ValueError(f"{path}: unsupported PCD field type {typ}{size}")
            base = "<" + _PCD_TYPES[(typ.upper(), size)]
            dt.append((name if name != "_" else f"_pad{len(dt)}", base, (cnt,) if cnt > 1 else ()))
        dtype = np.dtype(dt)
        if len(body) < dtype.itemsize * npts:
            raise ValueError(f"{path}: PCD binary data truncated")
        data = np.frombuffer(body, dtype=dtype, count=npts)
        xyz = np.stack([data["x"], data["y"], data["z"]], axis=1)
    else:
        raise ValueError(f"{path}: PCD DATA '{mode}' not supported (ascii or binary only)")
    xyz = xyz[np.isfinite(xyz).all(axis=1)]
    return np.ascontiguousarray(xyz.astype(np.float32))
