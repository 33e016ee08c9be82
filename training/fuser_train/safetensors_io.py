"""safetensors read/write in pure Python + numpy (F32, F16, I32; also F64, I64, BF16 for reading).

Layout: 8-byte little-endian header length N, N bytes of JSON header, raw little-endian data.
Header entries: name -> {"dtype", "shape", "data_offsets": [begin, end]} relative to the data
section; optional "__metadata__": {str: str}."""
import json
import os
import struct
from typing import Dict, Optional, Tuple

import numpy as np

_DTYPES = {"F32": np.dtype("<f4"), "F16": np.dtype("<f2"), "I32": np.dtype("<i4"),
           "F64": np.dtype("<f8"), "I64": np.dtype("<i8"), "BF16": np.dtype("<u2")}
_WRITE = {np.dtype("float32"): "F32", np.dtype("float16"): "F16", np.dtype("int32"): "I32"}


def save_file(tensors: Dict[str, np.ndarray], path: str, metadata: Optional[Dict[str, str]] = None) -> None:
    header = {}
    if metadata:
        for k, v in metadata.items():
            if not isinstance(k, str) or not isinstance(v, str):
                raise ValueError(f"safetensors metadata must map str to str, got {k!r}: {type(v).__name__}")
        header["__metadata__"] = dict(metadata)
    blobs, offset = [], 0
    for name in tensors:
        arr = np.asarray(tensors[name])
        if name == "__metadata__":
            raise ValueError("'__metadata__' is not a valid tensor name")
        if arr.dtype not in _WRITE:
            raise ValueError(f"tensor '{name}': dtype {arr.dtype} not supported (F32, F16, I32)")
        raw = np.ascontiguousarray(arr).astype(arr.dtype.newbyteorder("<"), copy=False).tobytes()
        header[name] = {"dtype": _WRITE[arr.dtype], "shape": list(arr.shape), "data_offsets": [offset, offset + len(raw)]}
        blobs.append(raw)
        offset += len(raw)
    text = json.dumps(header, separators=(",", ":")).encode("utf-8")
    text += b" " * ((8 - len(text) % 8) % 8)  # align the data section to 8 bytes
    tmp = path + ".tmp"
    with open(tmp, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for b in blobs:
            f.write(b)
    os.replace(tmp, path)


def load_file(path: str) -> Tuple[Dict[str, np.ndarray], Dict[str, str]]:
    """Returns (tensors, metadata). Raises ValueError naming the problem on malformed files."""
    with open(path, "rb") as f:
        buf = f.read()
    if len(buf) < 8:
        raise ValueError(f"{path}: too short for a safetensors file")
    (n,) = struct.unpack("<Q", buf[:8])
    if n > len(buf) - 8:
        raise ValueError(f"{path}: header length {n} exceeds the file size")
    try:
        header = json.loads(buf[8:8 + n].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: header is not valid JSON: {e}") from None
    if not isinstance(header, dict):
        raise ValueError(f"{path}: header must be a JSON object")
    meta = header.pop("__metadata__", None) or {}
    data = memoryview(buf)[8 + n:]
    out = {}
    for name, info in header.items():
        try:
            dt = _DTYPES[info["dtype"]]
            shape = [int(s) for s in info["shape"]]
            b, e = (int(x) for x in info["data_offsets"])
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{path}: tensor '{name}' has a malformed header entry") from None
        count = int(np.prod(shape)) if shape else 1
        if not (0 <= b <= e <= len(data)) or e - b != count * dt.itemsize:
            raise ValueError(f"{path}: tensor '{name}' data offsets [{b}, {e}] do not match shape {shape} "
                             f"and dtype {info['dtype']} within a data section of {len(data)} bytes")
        if info["dtype"] == "BF16":  # pi3 checkpoints may be bfloat16: widen to float32
            raw = np.frombuffer(data[b:e], dtype="<u2").astype(np.uint32) << 16
            out[name] = raw.view(np.float32).reshape(shape).copy()
        else:
            out[name] = np.frombuffer(data[b:e], dtype=dt).reshape(shape).copy()
    return out, meta
