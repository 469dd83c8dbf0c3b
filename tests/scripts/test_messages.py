"""Refusals at the command line are the project's own message on one line (issue 28, item 6):
without the tail Gymnasium appends to an env's error, and a misspelt nested key named with its
closest allowed key whatever else is missing."""

from __future__ import annotations

import pytest

from agents.cli.arguments import one_line


def test_gymnasiums_creator_tail_is_dropped_and_lines_are_joined():
    raised = ("unknown env setting(s) 'max_stepz' (did you mean 'max_steps'?) was raised from the environment "
              "creator for exactmap/Explore-v0 with kwargs ({'max_stepz': 3}) was raised from the environment "
              "creator for exactmap/ExploreViews-v0 with kwargs ({'base_id': 'exactmap/Explore-v0'})")  # fmt: skip
    assert one_line(raised) == "unknown env setting(s) 'max_stepz' (did you mean 'max_steps'?)"
    yaml_error = "while parsing a node\n  in '<file>', line 3\n      ^"
    assert one_line(yaml_error) == "while parsing a node in '<file>', line 3 ^"


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--env", "exactmap/ExploreViews-v0", "--agents", "ppo-views", "--env-kwargs", '{"max_stepz": 3}'],
         "did you mean 'max_steps'?"),
        (["--env-kwargs", '{"sensor": {"rnage_m": 4}}'],
         "unknown key(s) of sensor 'rnage_m' (did you mean 'max_range_m'?)"),
    ],
)  # fmt: skip
def test_a_refusal_is_one_line_of_the_projects_message(command_of, tmp_path, capsys, argv, expected):
    with pytest.raises(SystemExit):
        command_of("evaluate").main([*argv, "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err.strip()
    assert expected in err and "raised from the environment creator" not in err and "\n" not in err


def test_an_image_past_pillows_bomb_limit_meets_the_projects_own_limit_first(tmp_path):
    import struct
    import zlib

    from envs.loaders import MAX_IMAGE_PIXELS, read_pixels

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)

    header = struct.pack(">IIBBBBB", 20000, 20000, 8, 0, 0, 0, 0)  # 4e8 pixels: past Pillow's 1.8e8 too
    path = tmp_path / "bomb.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IEND", b""))
    with pytest.raises(ValueError, match=f"more than the {MAX_IMAGE_PIXELS} allowed") as err:
        read_pixels(path)
    assert "decompression bomb" not in str(err.value)


def test_a_runs_record_names_each_agent_of_your_own_and_hashes_its_file(tmp_path, monkeypatch):
    import hashlib
    import json
    from pathlib import Path

    from agents.evaluation.runner import evaluate
    from agents.registry import own_agent_source

    root = Path(__file__).resolve().parents[2]
    monkeypatch.chdir(root)
    mine = "docs/examples/own_agent.py:WallBouncer"
    evaluate(tmp_path / "run", agents=("frontier", mine), episodes=1, env_kwargs={"max_steps": 10}, progress=False,
             log=None)  # fmt: skip
    sources = json.loads((tmp_path / "run" / "run.json").read_text())["agent_sources"]
    digest = hashlib.sha256((root / "docs/examples/own_agent.py").read_bytes()).hexdigest()
    assert sources == {mine: {"import_path": mine, "file": "docs/examples/own_agent.py", "sha256": digest}}
    # A module of the tree is hashed too; one outside it (the standard library) is named only.
    assert own_agent_source("agents.planning.frontier:FrontierAgent")["file"] == "agents/planning/frontier.py"
    assert own_agent_source("json:JSONDecoder") == {"import_path": "json:JSONDecoder"}
    assert own_agent_source("frontier") is None
