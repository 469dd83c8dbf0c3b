"""Voxel worlds: the seeded indoor generator (rooms of their own heights, doors with lintels,
furniture a slice misses), a 2-D map extruded, voxel arrays and meshes loaded, bad files refused."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scipy import ndimage

from envs.generators import rooms_map, rooms_plan
from envs.loaders import save_ros_map
from envs.loaders3d import MAX_WORLD_VOXELS, load_mesh, load_voxels, load_world
from envs.maps import GridMap
from envs.worlds3d import VoxelWorld, extrude, generate_world3d


def test_the_plan_is_the_rooms_map_and_its_doors_lie_in_its_walls():
    for seed in range(5):
        plan, doors = rooms_plan(np.random.default_rng(seed))
        assert plan == rooms_map(np.random.default_rng(seed))  # the same draws, the same map
        assert doors.any() and not (doors & plan.occupied).any()
        # A door cell is a gap in a one-cell wall: walls on both sides of it along the wall's line.
        walls = ndimage.binary_dilation(doors, np.ones((3, 3), bool)) & plan.occupied
        assert walls.any()


@pytest.mark.parametrize("seed", range(4))
def test_generated_worlds_have_rooms_doors_and_furniture_a_slice_misses(seed):
    world = generate_world3d(np.random.default_rng(seed))
    again = generate_world3d(np.random.default_rng(seed))
    assert world == again
    occ, res = world.occupied, world.resolution_m
    plan, doors = rooms_plan(np.random.default_rng(seed))
    assert occ[0].all()  # the floor
    np.testing.assert_array_equal(occ[:, plan.occupied].all(axis=0), True)  # walls from floor to top
    lintel = round(2.0 / res)
    assert not occ[1:lintel, doors].any() and occ[lintel:, doors].all()  # doors open below 2 m, closed above
    rooms, n = ndimage.label(~plan.occupied & ~doors)
    heights = set()
    for label in range(1, n + 1):
        column = occ[:, rooms == label]
        ceiling = int(np.argmax(column.all(axis=1)[1:])) + 1  # the first layer above the floor solid over the room
        assert round(2.2 / res) <= ceiling <= round(3.0 / res)
        heights.add(ceiling)
    assert len(heights) > 1  # the rooms are not all of one height
    # Furniture with open undersides: voxels solid at table height above free floor at 0.3 m.
    low, table = occ[round(0.3 / res)], occ[round(0.7 / res) : round(0.8 / res) + 1].any(axis=0)
    assert (table & ~low & ~plan.occupied).sum() > 10
    # The pieces keep their clearance: the free space at 0.3 m is one connected region.
    assert ndimage.label(~low)[1] == 1


def test_a_2d_map_extruded_and_sliced_again():
    plan = rooms_map(np.random.default_rng(0), (20, 24), 0.1)
    world = extrude(plan, 2.5)
    assert world.shape == (25, 20, 24) and world.occupied[0].all() and world.occupied[-1].all()
    assert world.slice_at(1.2) == GridMap(plan.occupied, 0.1, plan.origin_m)
    open_top = extrude(plan, 1.0, floor=False, ceiling=False, z0_m=-0.5)
    assert open_top.extent_m[4:] == (-0.5, 0.5) and not open_top.occupied[-1].all()
    with pytest.raises(ValueError, match="height_m"):
        extrude(plan, 0.1)
    with pytest.raises(ValueError, match="z_m must lie within"):
        world.slice_at(9.0)


def test_voxel_arrays_load_with_their_scale_and_bad_ones_are_refused(tmp_path):
    occ = np.zeros((3, 4, 5), dtype=bool)
    occ[0] = True
    np.savez(tmp_path / "w.npz", occupied=occ, resolution_m=0.2, origin_m=(1.0, 2.0, -0.2))
    world = load_world(tmp_path / "w.npz")
    assert world == VoxelWorld(occ, 0.2, (1.0, 2.0, -0.2)) and world.name == "w"
    np.save(tmp_path / "w.npy", occ.astype(np.uint8))
    assert load_voxels(tmp_path / "w.npy", resolution_m=0.2) == VoxelWorld(occ, 0.2)
    with pytest.raises(ValueError, match="resolution_m is required"):
        load_voxels(tmp_path / "w.npy")
    np.save(tmp_path / "twos.npy", np.full((2, 2, 2), 2, np.int8))
    with pytest.raises(ValueError, match="0 and 1 only"):
        load_voxels(tmp_path / "twos.npy", resolution_m=0.1)
    np.save(tmp_path / "floats.npy", np.zeros((2, 2, 2)))
    with pytest.raises(ValueError, match="bool or integers"):
        load_voxels(tmp_path / "floats.npy", resolution_m=0.1)
    np.save(tmp_path / "objects.npy", np.array([[[None]]], dtype=object), allow_pickle=True)
    with pytest.raises(ValueError, match="cannot read"):
        load_voxels(tmp_path / "objects.npy", resolution_m=0.1)
    np.save(tmp_path / "flat.npy", np.zeros((4, 4), bool))
    with pytest.raises(ValueError, match="3-D array"):
        load_voxels(tmp_path / "flat.npy", resolution_m=0.1)
    np.savez(tmp_path / "other.npz", something=occ)
    with pytest.raises(ValueError, match="'occupied'"):
        load_voxels(tmp_path / "other.npz", resolution_m=0.1)
    (tmp_path / "broken.npz").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(ValueError, match="cannot read"):
        load_voxels(tmp_path / "broken.npz", resolution_m=0.1)


def test_a_huge_array_is_refused_from_its_header_before_its_data(tmp_path):
    side = round(MAX_WORLD_VOXELS ** (1 / 3)) + 2
    path = tmp_path / "huge.npy"
    with path.open("wb") as f:  # a header that claims the voxels, and no data at all
        np.lib.format.write_array_header_1_0(f, {"descr": "|b1", "fortran_order": False, "shape": (side,) * 3})
    with pytest.raises(ValueError, match="more than the"):
        load_voxels(path, resolution_m=0.1)


def test_a_mesh_is_every_voxel_its_surface_passes_through_and_what_it_holds(tmp_path):
    box = trimesh.creation.box(extents=(1.0, 0.6, 0.4))
    box.apply_translation((0.5, 0.3, 0.2))  # the box [0, 1] x [0, 0.6] x [0, 0.4]
    res = 0.1
    for suffix in ("obj", "stl", "ply"):
        box.export(tmp_path / f"box.{suffix}")
        for fill in (True, False):
            world = load_mesh(tmp_path / f"box.{suffix}", res, fill=fill)
            layers, rows, cols = np.indices(world.shape)
            centre = [world.origin_m[i] + (v + 0.5) * res for i, v in enumerate((cols, rows, layers))]
            # A voxel is crossed by the surface (or, filled, lies inside) iff its centre lies within
            # half a voxel of the box (trimesh's voxels are centred on the lattice of the pitch).
            inside = np.all([(c > lo - res / 2 + 1e-9) & (c < hi + res / 2 - 1e-9) for c, lo, hi in
                             zip(centre, (0, 0, 0), (1.0, 0.6, 0.4), strict=True)], axis=0)  # fmt: skip
            deep = np.all([(c > lo + res / 2 + 1e-9) & (c < hi - res / 2 - 1e-9) for c, lo, hi in
                           zip(centre, (0, 0, 0), (1.0, 0.6, 0.4), strict=True)], axis=0)  # fmt: skip
            expected = inside if fill else inside & ~deep
            np.testing.assert_array_equal(world.occupied, expected, err_msg=f"{suffix} fill={fill}")
            assert not world.occupied[0].any()  # a free voxel all round


def test_bad_mesh_files_and_suffixes_are_refused(tmp_path):
    (tmp_path / "bad.stl").write_bytes(b"solid nothing\nendsolid nothing\n")
    with pytest.raises(ValueError, match="bad.stl"):
        load_mesh(tmp_path / "bad.stl", 0.1)
    (tmp_path / "w.xyz").write_text("1 2 3")
    with pytest.raises(ValueError, match="path must be a voxel array"):
        load_world(tmp_path / "w.xyz")
    with pytest.raises(ValueError, match="does not exist"):
        load_world(tmp_path / "missing.npz")
    box = trimesh.creation.box(extents=(100.0, 100.0, 100.0))
    box.export(tmp_path / "big.stl")
    with pytest.raises(ValueError, match="more than the"):
        load_mesh(tmp_path / "big.stl", 0.01)


def test_a_ros_map_extrudes_through_load_world(tmp_path):
    plan = rooms_map(np.random.default_rng(1), (20, 20), 0.1)
    path = save_ros_map(plan, tmp_path / "plan.yaml")
    world = load_world(path, height_m=2.0)
    assert world.shape == (20, 20, 20) and world.slice_at(1.0).occupied.tolist() == plan.occupied.tolist()
    with pytest.raises(ValueError, match="height_m is required"):
        load_world(path)
