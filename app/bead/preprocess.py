"""Point cloud preprocessing with Open3D: voxel filter, outlier removal, DBSCAN, normals, Poisson.

All functions take and return numpy arrays in metres, so callers never hold Open3D objects;
where a step drops points it also returns the indices of the points it kept (into its input),
so per-point results can be mapped back to the original cloud.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from app.errors import NothingFoundError

Array = NDArray[np.float64]
Index = NDArray[np.int64]


def _o3d_cloud(points: Array):  # type: ignore[no-untyped-def]
    import open3d as o3d

    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))


def voxel_filter(points: Array, voxel: float) -> tuple[Array, Index]:
    """One point per occupied voxel (the voxel's mean) and, per output, one input index in it.

    The mean averages sensor noise (σ/√n), which the surface fit wants; the index lets a caller
    look up any per-point property of a representative input point.
    """
    cloud = _o3d_cloud(points)
    down, _, idx_lists = cloud.voxel_down_sample_and_trace(
        voxel, cloud.get_min_bound(), cloud.get_max_bound(), False
    )
    rep = np.array([int(np.asarray(ix)[0]) for ix in idx_lists], dtype=np.int64)
    return np.asarray(down.points, dtype=np.float64), rep


def voxel_grid_filter(points: Array, voxel: float) -> tuple[Array, Index]:
    """Numpy voxel filter: mean of each occupied voxel and the voxel index of every input point.

    Faster than Open3D's trace for 100k points, and gives the inverse map (input -> voxel)
    that per-point labelling needs.
    """
    keys = np.floor((points - points.min(0)) / voxel).astype(np.int64)
    dims = keys.max(0) + 1
    flat = (keys[:, 0] * dims[1] + keys[:, 1]) * dims[2] + keys[:, 2]
    _, inverse, counts = np.unique(flat, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    sums = np.zeros((counts.size, 3))
    np.add.at(sums, inverse, points)
    return sums / counts[:, None], inverse


def remove_statistical_outliers(
    points: Array, neighbours: int = 16, std_ratio: float = 2.5
) -> Index:
    """Indices of points whose mean distance to their neighbours is not abnormally large."""
    cloud = _o3d_cloud(points)
    _, kept = cloud.remove_statistical_outlier(nb_neighbors=neighbours, std_ratio=std_ratio)
    return np.asarray(kept, dtype=np.int64)


def keep_largest_cluster(points: Array, eps: float, min_points: int = 5) -> Index:
    """Indices of the largest DBSCAN cluster (the part); stray points and specks are dropped."""
    cloud = _o3d_cloud(points)
    labels = np.asarray(cloud.cluster_dbscan(eps=eps, min_points=min_points, print_progress=False))
    if labels.size == 0 or labels.max() < 0:
        raise NothingFoundError("DBSCAN found no cluster of points: the cloud is too sparse")
    counts = np.bincount(labels[labels >= 0])
    return np.flatnonzero(labels == int(np.argmax(counts))).astype(np.int64)


def largest_cluster(points: Array, eps: float, min_points: int = 5) -> Index:
    """``keep_largest_cluster`` with scipy: DBSCAN's largest cluster, without Open3D.

    Same rule as Open3D's DBSCAN: a core point has at least ``min_points`` points (itself
    included) within ``eps``; clusters are core points linked within ``eps`` plus the border
    points next to them. Used on the command line's path, where importing Open3D costs
    0.6-1.1 s (measured) for a few thousand coarse voxels.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    n = len(points)
    if n == 0:
        raise NothingFoundError("DBSCAN found no cluster of points: the cloud is too sparse")
    pairs = cKDTree(points).query_pairs(eps, output_type="ndarray")
    i, j = pairs[:, 0], pairs[:, 1]
    degree = np.bincount(np.concatenate([i, j]), minlength=n) + 1
    core = degree >= min_points
    if not core.any():
        raise NothingFoundError("DBSCAN found no cluster of points: the cloud is too sparse")
    both = core[i] & core[j]
    graph = coo_matrix((np.ones(int(both.sum())), (i[both], j[both])), shape=(n, n))
    _, comp = connected_components(graph, directed=False)
    label = np.where(core, comp, -1)
    # Border points: a non-core point takes the cluster of a core neighbour.
    for a, b in ((i, j), (j, i)):
        edge = ~core[a] & core[b]
        label[a[edge]] = comp[b[edge]]
    counts = np.bincount(label[label >= 0])
    return np.flatnonzero(label == int(np.argmax(counts))).astype(np.int64)


def estimate_normals(points: Array, radius: float, towards: Array | None = None) -> Array:
    """Unit normals from local PCA within ``radius``; oriented towards ``towards`` if given."""
    import open3d as o3d

    cloud = _o3d_cloud(points)
    cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius, max_nn=30))
    normals = np.asarray(cloud.normals, dtype=np.float64)
    if towards is not None:
        flip = ((np.asarray(towards) - points) * normals).sum(1) < 0
        normals[flip] *= -1
    return normals


@dataclass(frozen=True)
class Resampled:
    points: Array
    normals: Array


def poisson_resample(
    points: Array,
    normals: Array,
    spacing: float,
    depth: int = 8,
    density_quantile: float = 0.05,
    seed: int = 0,
) -> Resampled:
    """Poisson surface reconstruction, trimmed where poorly supported, resampled uniformly.

    Poisson closes holes and dropouts with a watertight surface; the parts it invents far from
    any data have low vertex density, so vertices below the ``density_quantile`` are removed
    before sampling. Sampling is Poisson-disk with about ``spacing`` between points, which
    evens out a scanner's uneven density before segmentation.
    """
    import open3d as o3d

    cloud = _o3d_cloud(points)
    cloud.normals = o3d.utility.Vector3dVector(np.asarray(normals, np.float64))
    mesh, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        cloud, depth=depth, linear_fit=True
    )
    density = np.asarray(density)
    mesh.remove_vertices_by_mask(density < np.quantile(density, density_quantile))
    # Also trim what Poisson extrapolated beyond the data's bounding box.
    mesh = mesh.crop(cloud.get_axis_aligned_bounding_box())
    area = mesh.get_surface_area()
    if area <= 0 or len(mesh.triangles) == 0:
        raise NothingFoundError("Poisson reconstruction gave an empty surface")
    n = max(100, int(area / (spacing**2)))
    o3d.utility.random.seed(seed)
    sampled = mesh.sample_points_poisson_disk(n, init_factor=3)
    return Resampled(
        points=np.asarray(sampled.points, dtype=np.float64),
        normals=np.asarray(sampled.normals, dtype=np.float64),
    )
