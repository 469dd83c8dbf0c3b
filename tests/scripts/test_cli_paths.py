"""Every script given a path of the wrong kind (a file for a folder, a folder for a file, a missing
input, a parent that cannot be made, a folder it cannot write in) exits with status 2 and one line
naming the argument, before any work and without a traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

SCRIPTS = sorted(p.stem for p in (Path(__file__).resolve().parents[2] / "scripts").glob("*.py"))


def _writable(folder: Path) -> bool:
    try:
        (folder / "exactmap-probe").mkdir()
    except OSError:
        return False
    (folder / "exactmap-probe").rmdir()
    return True


def _unwritable_folder(tmp_path: Path) -> Path | None:
    """A folder this user cannot write in: a read-only one, or for root (whom permission bits do not
    stop) sysfs, which refuses new files to everyone; None if there is neither."""
    locked = tmp_path / "locked"
    locked.mkdir(exist_ok=True)
    locked.chmod(0o555)
    if not _writable(locked):
        return locked
    sysfs = Path("/sys")
    return sysfs if sysfs.is_dir() and not _writable(sysfs) else None


@pytest.fixture
def paths(tmp_path) -> dict[str, str | None]:
    """A file, a folder, a missing path, a path under a file, and paths in a folder nobody can write."""
    file = tmp_path / "a_file.txt"
    file.write_text("not a folder\n")
    (tmp_path / "a_folder").mkdir()
    locked = _unwritable_folder(tmp_path)
    yield {
        "file": str(file),
        "folder": str(tmp_path / "a_folder"),
        "missing": str(tmp_path / "missing" / "x.log"),
        "under_file": str(file / "sub"),
        "unwritable": None if locked is None else str(locked / "out"),
        "unwritable_file": None if locked is None else str(locked / "report.json"),
    }
    (tmp_path / "locked").chmod(0o755)


# script -> (argument as the error names it, the command line with {kind} for the bad path, the kinds tried)
CASES = {
    "evaluate": [
        ("--out", ["--out", "{}"], ["file", "under_file", "unwritable"]),
        ("--ppo-model", ["--ppo-model", "{}"], ["file", "missing"]),
        ("--views-model", ["--views-model", "{}"], ["file", "missing"]),
        ("--map", ["--map", "{}"], ["folder", "missing"]),
        ("--map-dir", ["--map-dir", "{}"], ["file", "missing"]),
    ],
    "train": [
        ("--out", ["--out", "{}"], ["file", "under_file", "unwritable"]),
        ("--tensorboard", ["--tensorboard", "{}"], ["file", "unwritable"]),
        ("--map", ["--map", "{}"], ["folder", "missing"]),
        ("--map-dir", ["--map-dir", "{}"], ["file", "missing"]),
    ],
    "map_log": [
        ("log", ["{}"], ["missing"]),  # a folder is a ROS 2 bag
        ("--out", ["LOG", "--out", "{}"], ["file", "under_file", "unwritable"]),
        ("--json", ["LOG", "--json", "{}"], ["folder", "under_file", "unwritable_file"]),
    ],
    "map_depth": [
        ("sequence", ["{}"], ["missing"]),  # a folder is a TUM sequence
        ("--out", ["LOG", "--out", "{}"], ["file", "under_file", "unwritable"]),
    ],
    "soak": [
        ("--map-dir", ["--map-dir", "{}"], ["file", "missing"]),
        ("--json", ["--json", "{}"], ["folder", "under_file", "unwritable_file"]),
    ],
    "benchmark": [("--json", ["--json", "{}"], ["folder", "under_file", "unwritable_file"])],
    "reproduce_paper": [("--out", ["--out", "{}"], ["file", "under_file", "unwritable"])],
    "regenerate_docs": [],  # it takes no path: its one check is below
}


def test_an_unwritable_folder_exists(tmp_path):
    found = _unwritable_folder(tmp_path)
    try:
        if found is None:
            pytest.skip("no folder here refuses writes to this user: the unwritable cases were not tried")
        # What the path cases call unwritable refuses a new folder, and is the locked one or sysfs.
        assert found in (tmp_path / "locked", Path("/sys")) and not _writable(found)
    finally:
        (tmp_path / "locked").chmod(0o755)


def test_every_script_is_covered():
    assert sorted(CASES) == SCRIPTS


@pytest.mark.parametrize("script", sorted(CASES))
def test_a_path_of_the_wrong_kind_is_one_line_and_status_2(script, paths, command_of, capsys, tmp_path):
    main = command_of(script).main
    for name, template, kinds in CASES[script]:
        for kind in kinds:
            if paths[kind] is None:
                continue  # no unwritable folder on this machine (test_an_unwritable_folder_exists says so)
            args = [paths["file"] if a == "LOG" else a.format(paths[kind]) for a in template]
            with pytest.raises(SystemExit) as stop:
                main(args)
            err = capsys.readouterr().err
            lines = err.strip().splitlines()
            assert stop.value.code == 2, (script, args, err)
            assert len(lines) == 1 and "Traceback" not in err, (script, args, err)
            assert f"error: argument {name}: " in lines[0] and paths[kind] in lines[0], (script, args, err)
    assert not (tmp_path / "missing").exists() and sorted(p.name for p in (tmp_path / "a_folder").iterdir()) == []


def test_other_refusals_are_one_line_too(command_of, capsys):
    for script, args, named in [
        ("regenerate_docs", ["--only", "nothing"], "--only"),
        ("evaluate", ["--episodes", "0"], "--episodes"),
        ("train", ["--algo", "sarsa"], "--algo"),
    ]:
        with pytest.raises(SystemExit) as stop:
            command_of(script).main(args)
        lines = capsys.readouterr().err.strip().splitlines()
        assert stop.value.code == 2 and len(lines) == 1 and named in lines[0] and lines[0].endswith("(see --help)")


def test_missing_output_folders_are_made_with_their_parents(command_of, tmp_path, capsys):
    out = tmp_path / "new" / "deeper"
    log = tmp_path / "one.log"
    from tests.ism.test_io import flaser

    log.write_text(flaser([1.0, 2.0, 3.0]) * 3)
    code = command_of("map_log").main([str(log), "--out", str(out), "--json", str(tmp_path / "new2" / "r.json")])
    assert code == 0 and (out / "one_exact.npz").is_file() and (tmp_path / "new2" / "r.json").is_file()
