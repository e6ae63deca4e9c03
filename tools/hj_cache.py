"""Read ecam's HJ value-function files (`ecam hj build`, `ecam hj air3d`; format in docs/hj.md)."""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np

MAGIC = b"ECAMHJV\0"


def read(path: str | Path) -> tuple[dict, np.ndarray]:
    """(header, values) with values shaped like the grid (row-major, float32)."""
    data = Path(path).read_bytes()
    if data[:8] != MAGIC:
        raise ValueError(f"{path}: not an ecam HJ value function (bad magic)")
    (version,) = struct.unpack("<I", data[8:12])
    (hl,) = struct.unpack("<Q", data[12:20])
    header = json.loads(data[20 : 20 + hl].decode())
    shape = tuple(header["spec"]["grid"]["n"])
    values = np.frombuffer(data[20 + hl :], dtype="<f4")
    if values.size != int(np.prod(shape)):
        raise ValueError(f"{path}: {values.size} values for grid {shape}")
    header["format_version"] = version
    return header, values.reshape(shape)
