"""ism.files: the one atomic write keeps the old file whole when a write fails or is interrupted."""

from __future__ import annotations

import numpy as np
import pytest

from ism import OccupancyGrid
from ism.files import temporary_name, write_atomic, write_text_atomic


@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError, ValueError])
def test_an_interrupted_write_keeps_the_old_file_and_removes_its_temporary(tmp_path, error):
    path = tmp_path / "result.json"
    write_text_atomic(path, "old")

    def half_then_fail(tmp):
        tmp.write_text("ne")  # part of the new content is on disk when the write stops
        raise error("stopped")

    with pytest.raises(error):
        write_atomic(path, half_then_fail)
    assert path.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.json"]


def test_the_temporary_keeps_the_suffix_so_writers_choose_the_same_format(tmp_path):
    assert temporary_name(tmp_path / "a.b.npz") == tmp_path / "a.b.tmp.npz"
    path = write_atomic(tmp_path / "x.npz", lambda tmp: np.savez(tmp, v=np.arange(3)))  # numpy would add .npz
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.npz"]
    assert np.load(path)["v"].tolist() == [0, 1, 2]


def test_grids_are_saved_through_it(tmp_path, monkeypatch):
    grid = OccupancyGrid((4, 5), 0.1)
    grid.save(tmp_path / "g")
    assert OccupancyGrid.load(tmp_path / "g.npz") == grid
    monkeypatch.setattr(np, "savez_compressed", lambda *a, **k: (_ for _ in ()).throw(KeyboardInterrupt))
    with pytest.raises(KeyboardInterrupt):
        OccupancyGrid((2, 2), 0.1).save(tmp_path / "g.npz")
    assert OccupancyGrid.load(tmp_path / "g.npz") == grid and sorted(p.name for p in tmp_path.iterdir()) == ["g.npz"]
