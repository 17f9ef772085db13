"""Point cloud files: read and write PLY, PCD, XYZ and NPY; find or check their units.

Every API works in metres. A file may hold millimetres (the real weld-bead scans do); the reader
detects that from the cloud's extent and point spacing, or takes ``units`` from the caller, and
scales to metres. A cloud whose declared units contradict what its numbers say, or whose numbers
fit no plausible unit, is an ``InputError`` rather than a toolpath a thousand times too large.

Open3D reads and writes PLY/PCD/XYZ (binary PCD with padding fields included; binary
little-endian PLY is read with numpy, see ``_read_ply_fast``); NPY is an
``(N, 3)`` float array. Open3D silently drops non-finite points on read, so for PLY/PCD/XYZ we
count points in the header first and report clouds that lost points as holding NaN/inf values.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from app.errors import InputError
from app.io_utils import atomic_write

Array = NDArray[np.float64]

SUFFIXES = (".ply", ".pcd", ".xyz", ".npy")
UNIT_SCALE = {"m": 1.0, "mm": 1e-3}

# Plausible sizes of a scanned part, in metres: a patch of a few mm up to a 3 m weldment, and a
# depth-camera point spacing of 10 µm to 10 mm. A cloud is read in the unit that puts it there.
_EXTENT_M = (0.003, 3.0)
_SPACING_M = (1e-5, 1e-2)


@dataclass(frozen=True)
class Cloud:
    """Points in metres (float64, (N, 3)), the unit the file held and how it was decided."""

    points: Array
    units: str
    units_source: str  # "declared" or "detected"
    path: str

    def __len__(self) -> int:
        return int(self.points.shape[0])


def median_spacing(points: Array, sample: int = 2000, seed: int = 0) -> float:
    """Median nearest-neighbour distance over a random sample of points (file units)."""
    from scipy.spatial import cKDTree

    n = points.shape[0]
    if n < 2:
        return 0.0
    rng = np.random.default_rng(seed)
    idx = rng.choice(n, size=min(sample, n), replace=False)
    dist, _ = cKDTree(points).query(points[idx], k=2)
    return float(np.median(dist[:, 1]))


def _plausible(extent_m: float, spacing_m: float) -> bool:
    return _EXTENT_M[0] <= extent_m <= _EXTENT_M[1] and _SPACING_M[0] <= spacing_m <= _SPACING_M[1]


def detect_units(points: Array, where: str = "cloud") -> str:
    """Return ``"m"`` or ``"mm"``: the unit in which extent and spacing look like a real part.

    Metres and millimetres differ by 1000×, so a part of 5–3000 mm with 0.01–10 mm spacing fits
    exactly one of them. Neither fitting raises ``InputError`` (a cloud in µm, inches of a huge
    scene, or a degenerate cloud).
    """
    extent = float(np.linalg.norm(np.ptp(points, axis=0)))
    spacing = median_spacing(points)
    fits = [u for u, s in UNIT_SCALE.items() if _plausible(extent * s, spacing * s)]
    if len(fits) == 1:
        return fits[0]
    if not fits:
        raise InputError(
            f"{where}: units: expected a part in metres or millimetres (extent 3 mm-3 m, "
            f"spacing 0.01-10 mm), got extent {extent:.4g} and spacing {spacing:.4g} in file "
            "units; declare --units m|mm if the cloud is right"
        )
    # Both fit (a 3-10 mm cloud in mm overlaps a 3-10 m one in m): spacing decides; depth
    # cameras sample 0.05-2 mm.
    return "mm" if spacing > 0.02 else "m"


def check_units(points: Array, units: str, where: str = "cloud") -> None:
    """``InputError`` when declared ``units`` put the cloud outside any plausible part size."""
    if units not in UNIT_SCALE:
        raise InputError(f"{where}: units: expected one of m, mm, got {units!r}")
    s = UNIT_SCALE[units]
    extent = float(np.linalg.norm(np.ptp(points, axis=0))) * s
    spacing = median_spacing(points) * s
    if not _plausible(extent, spacing):
        raise InputError(
            f"{where}: units: declared {units} gives a part {extent:.4g} m across with "
            f"{spacing * 1e3:.4g} mm spacing; expected 0.003-3 m and 0.01-10 mm — wrong --units?"
        )


def _header_count(path: Path) -> int | None:
    """Point count from a PLY/PCD header (None for XYZ, counted by lines instead)."""
    suffix = path.suffix.lower()
    with path.open("rb") as fh:
        head = fh.read(4096)
    text = head.decode("latin-1")
    if suffix == ".ply":
        for line in text.splitlines():
            if line.startswith("element vertex"):
                return int(line.split()[2])
            if line.strip() == "end_header":
                break
    elif suffix == ".pcd":
        for line in text.splitlines():
            if line.startswith("POINTS"):
                return int(line.split()[1])
            if line.startswith("DATA"):
                break
    return None


def _read_xyz(path: Path) -> Array:
    try:
        data = np.loadtxt(path, dtype=np.float64, ndmin=2, usecols=(0, 1, 2))
    except ValueError as exc:
        raise InputError(f"{path}: expected 'x y z' per line, could not parse ({exc})") from None
    return data.reshape(-1, 3)


_PLY_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}  # fmt: skip


def _read_ply_fast(path: Path) -> Array | None:
    """x y z of a binary little-endian PLY whose first element is the vertices, with numpy.

    Why our own: this is the format depth cameras and our own writer produce, and reading it
    with Open3D means importing Open3D (0.6-1.1 s of a cold command, measured). Any other
    layout (ASCII, big-endian, list properties in the vertices, faces first) returns None
    and Open3D reads the file. NaN/inf are kept, so ``load_cloud`` can report them.
    """
    with path.open("rb") as fh:
        head = fh.read(65536)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return None
    nl = head.find(b"\n", end)
    if nl < 0:
        return None
    lines = head[:end].decode("latin-1").splitlines()
    if "format binary_little_endian 1.0" not in [ln.strip() for ln in lines]:
        return None
    fields: list[tuple[str, str]] = []
    count = None
    for ln in lines:
        parts = ln.split()
        if not parts:
            continue
        if parts[0] == "element":
            if count is not None:
                break  # a later element: the vertices come first, stop here
            if parts[1] != "vertex":
                return None
            count = int(parts[2])
        elif parts[0] == "property" and count is not None:
            if parts[1] == "list" or parts[1] not in _PLY_TYPES:
                return None
            fields.append((parts[2], "<" + _PLY_TYPES[parts[1]]))
    names = [f[0] for f in fields]
    if count is None or not {"x", "y", "z"} <= set(names) or len(set(names)) != len(names):
        return None
    dtype = np.dtype(fields)
    data = np.fromfile(path, dtype=dtype, count=count, offset=nl + 1)
    if len(data) != count:
        raise InputError(f"{path}: header says {count} points, read {len(data)}")
    return np.column_stack([data["x"], data["y"], data["z"]]).astype(np.float64)


def read_points(path: str | os.PathLike[str]) -> Array:
    """Raw points as float64 ``(N, 3)`` in file units, in file order; InputError on bad files."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: point cloud file not found")
    suffix = p.suffix.lower()
    if suffix not in SUFFIXES:
        raise InputError(f"{p}: expected a .ply, .pcd, .xyz or .npy point cloud, got {suffix!r}")
    if p.stat().st_size == 0:
        raise InputError(f"{p}: point cloud file is empty")
    if suffix == ".npy":
        try:
            arr = np.load(p, allow_pickle=False)
        except ValueError as exc:
            raise InputError(
                f"{p}: expected an (N, 3) float array, could not load ({exc})"
            ) from None
        if arr.ndim != 2 or arr.shape[1] < 3 or not np.issubdtype(arr.dtype, np.number):
            raise InputError(f"{p}: expected an (N, 3) numeric array, got {arr.shape} {arr.dtype}")
        pts = np.asarray(arr[:, :3], dtype=np.float64)
    elif suffix == ".xyz":
        pts = _read_xyz(p)
    elif suffix == ".ply" and (fast := _read_ply_fast(p)) is not None:
        pts = fast
    else:
        import open3d as o3d

        expected = _header_count(p)
        cloud = o3d.io.read_point_cloud(
            str(p), remove_nan_points=False, remove_infinite_points=False
        )
        pts = np.asarray(cloud.points, dtype=np.float64).reshape(-1, 3)
        if expected is not None and pts.shape[0] != expected:
            if pts.shape[0] == 0:
                raise InputError(
                    f"{p}: could not read {expected} points (unsupported or corrupt file)"
                )
            raise InputError(f"{p}: header says {expected} points, read {pts.shape[0]}")
    return pts


def load_cloud(path: str | os.PathLike[str], units: str | None = None) -> Cloud:
    """Read a cloud, check it holds finite points, decide its units and return it in metres.

    ``units``: "m" or "mm" declared by the caller (checked for plausibility), or None to detect.
    """
    p = Path(path)
    pts = read_points(p)
    if pts.shape[0] == 0:
        raise InputError(f"{p}: expected a point cloud with points, got 0 points")
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise InputError(
            f"{p}: expected finite x y z, got {int(bad.sum())} of {pts.shape[0]} points with "
            "NaN/inf"
        )
    if pts.shape[0] < 10:
        raise InputError(f"{p}: expected at least 10 points, got {pts.shape[0]}")
    if units is None:
        unit = detect_units(pts, where=str(p))
        source = "detected"
    else:
        check_units(pts, units, where=str(p))
        unit = units
        source = "declared"
    return Cloud(points=pts * UNIT_SCALE[unit], units=unit, units_source=source, path=str(p))


def write_points(path: str | os.PathLike[str], points: Array, binary: bool = True) -> Path:
    """Write ``(N, 3)`` points (already in the unit wanted) atomically; format by suffix.

    PLY/PCD are written binary by default, float64 for PLY so a metre-scale cloud keeps µm
    precision far from the origin; point order is kept.
    """
    p = Path(path)
    suffix = p.suffix.lower()
    pts = np.ascontiguousarray(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    if suffix not in SUFFIXES:
        raise InputError(f"{p}: expected a .ply, .pcd, .xyz or .npy target, got {suffix!r}")
    if suffix == ".npy":
        return atomic_write(p, lambda tmp: np.save(tmp, pts))
    if suffix == ".xyz":
        return atomic_write(p, lambda tmp: np.savetxt(tmp, pts, fmt="%.9g"))
    import open3d as o3d

    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))

    def _write(tmp: Path) -> None:
        if not o3d.io.write_point_cloud(str(tmp), cloud, write_ascii=not binary):
            raise OSError(f"{p}: Open3D could not write the cloud")

    return atomic_write(p, _write)
