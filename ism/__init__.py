"""exactmap's core: occupancy grids updated by the exact inverse sensor model.

Kaufman, Lee, Ai, Moskowitz, "Bayesian Occupancy Grid Mapping via an Exact Inverse Sensor
Model", ACC 2016. Imports numpy, scipy and numba only; ``ism.logs.bags`` reads ROS bags with
``rosbags``, which it imports inside its functions, so ``import ism`` does not load it.
"""

from ism.approx import approx_update, logodds_update
from ism.batch import BatchScanUpdate, GridBatch, update_scan_batch
from ism.camera import DepthCamera, kinect_depth
from ism.evidence import scan_log_evidence
from ism.exact import ray_posterior, sequential_update, synergistic_update
from ism.grid import OccupancyGrid, cell_entropy_bits, density_prior, entropy_bits
from ism.grid3d import OccupancyGrid3D
from ism.oracles.bruteforce import ray_posterior_bruteforce
from ism.raycast import RayCells, cast_ranges, traverse_ray
from ism.raycast3d import VoxelCells, cast_ranges3d, traverse_ray3d
from ism.scan import ScanUpdate
from ism.scan3d import METHODS3D, update_scan3d, update_scan3d_cells
from ism.sensor import BeamModel, hokuyo, kinect, lidar, xtion
from ism.update import METHODS, update_scan, update_scan_cells

__all__ = [
    "METHODS",
    "METHODS3D",
    "BatchScanUpdate",
    "BeamModel",
    "DepthCamera",
    "GridBatch",
    "OccupancyGrid",
    "OccupancyGrid3D",
    "RayCells",
    "ScanUpdate",
    "VoxelCells",
    "approx_update",
    "cast_ranges",
    "cast_ranges3d",
    "cell_entropy_bits",
    "density_prior",
    "entropy_bits",
    "hokuyo",
    "kinect",
    "kinect_depth",
    "lidar",
    "logodds_update",
    "ray_posterior",
    "ray_posterior_bruteforce",
    "scan_log_evidence",
    "sequential_update",
    "synergistic_update",
    "traverse_ray",
    "traverse_ray3d",
    "update_scan",
    "update_scan3d",
    "update_scan3d_cells",
    "update_scan_batch",
    "update_scan_cells",
    "xtion",
]

__version__ = "0.1.0"
