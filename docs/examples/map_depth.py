"""Record depth images in a generated world as a TUM RGB-D sequence, then map it with scripts/map_depth.py."""

import math
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation

import ism
from envs.worlds3d import generate_world3d
from ism.camera import body_rotation

world = generate_world3d(np.random.default_rng(7))  # 6.4 x 6.4 m of rooms, 10 cm voxels
camera = ism.DepthCamera(160, 120, 144.0, 144.0, beam=ism.kinect_depth().beam)  # 160 x 120 pixels, 57 deg across
rng = np.random.default_rng(0)
folder = Path(tempfile.mkdtemp()) / "drive"
(folder / "depth").mkdir(parents=True)
depth_txt, truth_txt = [], []
x, y, z = 1.55, 1.55, 1.2
for k in range(12):  # a turn on the spot, a depth image every 30 degrees
    yaw = k * math.pi / 6
    view, right = [math.cos(yaw), math.sin(yaw), 0.0], [math.sin(yaw), -math.cos(yaw), 0.0]
    optical = np.array([right, [0.0, 0.0, -1.0], view]).T  # the optical frame: x right, y down, z along the view
    directions = camera.world_rays(body_rotation(optical))
    first = ism.cast_ranges3d(world.occupied, world.blank_grid(0.5), (x, y, z), directions, 4.5)
    depth = camera.ranges_to_depth(camera.beam.sample(first, rng))  # NaN where there is no depth
    Image.fromarray(np.round(np.nan_to_num(depth) * 5000).astype(np.uint16)).save(folder / f"depth/{k}.png")
    depth_txt.append(f"{k}.0 depth/{k}.png")
    truth_txt.append(f"{k}.0 {x} {y} {z} " + " ".join(f"{q:.12f}" for q in Rotation.from_matrix(optical).as_quat()))
(folder / "depth.txt").write_text("\n".join(depth_txt) + "\n")
(folder / "groundtruth.txt").write_text("\n".join(truth_txt) + "\n")

out = folder.parent / "maps"
script = Path(__file__).resolve().parents[2] / "scripts" / "map_depth.py"
command = [sys.executable, str(script), str(folder), "--ism", "exact,approx", "--resolution-m", "0.1",
           "--pixel-stride", "2", "--intrinsics", "144,144,79.5,59.5", "--out", str(out), "--no-progress"]  # fmt: skip
result = subprocess.run(command, capture_output=True, text=True, check=True)
for line in result.stdout.splitlines():
    print(line.replace(str(out), "MAPS").replace(str(folder), "drive").split(", updates")[0])
print(sorted(p.name for p in out.iterdir()))
