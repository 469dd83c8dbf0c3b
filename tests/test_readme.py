"""The README's example runs and prints what the README shows; its tables list what exists and what was measured."""

from __future__ import annotations

import contextlib
import io
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
RESULTS = ROOT / "docs" / "results"

# Each example is a python block followed directly by a plain block holding its output.
EXAMPLES = re.findall(r"```python\n(.*?)```\n\n```\n(.*?)```", README.read_text(), re.S)


def section(title: str) -> str:
    """The README's text from the heading ``## title`` to the next ``## `` heading."""
    text = README.read_text()
    start = text.index(f"## {title}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end >= 0 else None]


def cells(line: str) -> list[str]:
    """The cells of a Markdown table row, bold markers dropped."""
    return [cell.strip().replace("**", "") for cell in line.strip().strip("|").split("|")]


def summary_rows(folder: str) -> tuple[dict[str, list[str]], dict[tuple[str, str], str]]:
    """A results folder's summary table (agent -> cells) and paired table ((row, column) -> cell)."""
    rows: dict[str, list[str]] = {}
    paired: dict[tuple[str, str], str] = {}
    columns: list[str] = []
    for line in (RESULTS / folder / "summary.md").read_text().splitlines():
        if line.startswith("| better than"):
            columns = cells(line)
        elif line.startswith("| ") and not line.startswith("| agent") and columns:
            row = cells(line)
            paired.update({(row[0], column): cell for column, cell in zip(columns[1:], row[1:])})
        elif line.startswith("| ") and " ± " in line:
            rows[cells(line)[0]] = cells(line)
    return rows, paired


def test_the_readme_has_its_example():
    assert len(EXAMPLES) >= 1
    # The front page's example is at most about 20 lines, and it is the site's first example file.
    code, shown = EXAMPLES[0]
    assert len(code.splitlines()) <= 22
    assert code == (ROOT / "docs" / "examples" / "build_a_map.py").read_text()
    assert shown == (ROOT / "docs" / "examples" / "build_a_map.out").read_text()


@pytest.mark.parametrize("index", range(len(EXAMPLES)))
def test_readme_example_output_matches(index):
    code, shown = EXAMPLES[index]
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), {})
    assert out.getvalue() == shown


def test_readme_test_command_is_what_ci_runs():
    ci = (README.parent / ".ci" / "run").read_text()
    commands = re.search(r"```bash\n(.*?)```", README.read_text(), re.S).group(1).strip().splitlines()
    assert len(commands) == 2
    assert commands[0] == "pip install -e . && python scripts/evaluate.py"
    assert commands[1] in ci.splitlines()


def test_readme_lists_every_registered_id():
    import envs

    text = README.read_text()
    for env_id in [*envs.ENV_IDS, *envs.VIEW_ENV_IDS]:
        assert f"`{env_id}`" in text, env_id
    for env_id in envs.ENV_IDS:
        assert f"| `{env_id}` |" in text, env_id
    # The table is the one the site generates from envs.registration.VARIANTS, row for row.
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        import exactmap_docs
    finally:
        sys.path.remove(str(ROOT / "docs" / "_ext"))
    assert exactmap_docs.ids_table() in text


def test_readme_headline_table_is_the_measured_rows():
    explore, explore_paired = summary_rows("explore-v0")
    views, views_paired = summary_rows("views-explore-v0")
    mixed, mixed_paired = summary_rows("protocol-v1-mixed/generated")  # the same 50 episodes
    rows = {**mixed, **views, **explore}  # the planners' rows are equal in every folder
    table = [cells(line) for line in section("Planners against learned agents").splitlines() if " ± " in line]
    assert {row[0] for row in table} >= {"frontier", "infogain", "ppo", "ppo-views", "ppo-mixed", "ppo-views-mixed"}
    header = cells(
        next(ln for ln in section("Planners against learned agents").splitlines() if ln.startswith("| agent"))
    )
    source_header = cells(
        next(ln for ln in (RESULTS / "explore-v0" / "summary.md").read_text().splitlines() if ln.startswith("| agent"))
    )
    for row in table:
        for column, value in zip(header[2:], row[2:]):
            assert rows[row[0]][source_header.index(column)] == value, (row[0], column)
    # The paired counts the text cites.
    text = " ".join(section("Planners against learned agents").split())
    assert explore_paired[("infogain", "frontier")].startswith("47/50") and "in 47 of 50 episodes" in text
    assert views_paired[("ppo-views", "infogain")].startswith("19/50") and "19 of 50" in text
    assert mixed_paired[("ppo-views-mixed", "infogain")].startswith("18/50") and "18 of 50" in text


def test_readme_speed_table_is_the_performance_page():
    performance = (ROOT / "docs" / "performance.md").read_text()
    speed = section("Speed")
    rows = [line for line in speed.splitlines() if line.startswith("| `")]
    assert len(rows) == 3
    for row in rows:
        assert row in performance, row
    for figure in ("28.2 ns", "**62x**", "**11,515 env-steps/s**"):
        assert figure in performance, figure
        assert figure.strip("*").replace(" env-steps/s", "") in speed, figure


def test_readme_picture_and_its_claim():
    text = README.read_text()
    assert "![" in text and (ROOT / "docs" / "logs" / "intel.png").is_file()
    logs = (ROOT / "docs" / "logs.md").read_text()
    exact = float(re.search(r"\| Intel \| prior .*?\n\| \| exact \| \+([\d.]+)", logs, re.S).group(1))
    logodds = float(re.search(r"\| Intel \|.*?\| \| logodds \| \+([\d.]+)", logs, re.S).group(1))
    assert f"{exact - logodds:.2f} nats per ray" in text


def test_readme_links_point_at_files():
    text = README.read_text()
    links = re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", text)
    assert any(link.startswith("docs/") and link.endswith(".md") for link in links)
    for link in links:
        if not link.startswith("http"):
            assert (ROOT / link).exists(), link


def test_readme_is_a_front_page():
    assert len(README.read_text().splitlines()) <= 250


def test_readme_protocol_table_is_the_measured_rows():
    rows, paired = summary_rows("protocol-v1-mixed/dungeon")  # the protocol's rows and the mixed-source models'
    text = section("Your agent, on a protocol you can cite")
    table = [cells(line) for line in text.splitlines() if " ± " in line]
    header = cells(next(ln for ln in text.splitlines() if ln.startswith("| agent")))
    source = (RESULTS / "protocol-v1-mixed" / "dungeon" / "summary.md").read_text().splitlines()
    source_header = cells(next(ln for ln in source if ln.startswith("| agent")))
    assert [row[0] for row in table] == list(rows)  # every agent of the run, in its order
    for row in table:
        for column, value in zip(header[2:], row[2:]):
            assert rows[row[0]][source_header.index(column)] == value, (row[0], column)
    flat = " ".join(text.split())
    assert paired[("lookahead", "infogain")].startswith("19/40") and "in 19 of 40" in flat
    coverage = source_header.index("coverage")
    for agent in ("ppo", "ppo-mixed", "ppo-views-mixed"):
        assert f"{agent}` covers {rows[agent][coverage].split(' ')[0]}" in flat, agent
    assert paired[("ppo-views-mixed", "infogain")].startswith("5/40") and "5 of 40" in flat


def test_readme_team_table_is_the_measured_rows():
    source = (RESULTS / "teams-dungeon-validation" / "teams.md").read_text().splitlines()
    header = cells(next(line for line in source if line.startswith("| agent")))
    measured = {tuple(cells(line)[:2]): cells(line) for line in source if line.startswith("| ") and "---" not in line}
    text = section("Teams of robots")
    lines = text.splitlines()
    mine = cells(next(line for line in lines if line.startswith("| agent")))
    rows = [cells(line) for line in lines if line.startswith("| ") and "---" not in line and "agent" not in line]
    assert {(r[0], r[1]) for r in rows} == {k for k in measured if k[1] in ("2", "4")}
    for row in rows:
        for column, value in zip(mine, row, strict=True):
            assert measured[(row[0], row[1])][header.index(column)] == value, (row[0], row[1], column)
    # The figures the text cites.
    one = {agent: measured[(agent, "1")][header.index("T90 (team steps)")] for agent in ("frontier", "infogain")}
    assert f"{one['frontier']} team steps to 90 % coverage" in " ".join(text.split()) and one["infogain"] in text
    two = measured[("infogain-coord", "2")]
    assert two[header.index("T90 / one robot's")] in text
    assert measured[("infogain-coord", "4")][header.index("speed-up")] in text
    assert two[header.index("lower T90 than uncoordinated")].split("/")[0] + " of" in " ".join(text.split())


def test_readme_3d_table_is_the_measured_rows():
    rows, _ = summary_rows("explore3d-v0")
    source = (RESULTS / "explore3d-v0" / "summary.md").read_text().splitlines()
    source_header = cells(next(ln for ln in source if ln.startswith("| agent")))
    text = section("Three dimensions")
    header = cells(next(ln for ln in text.splitlines() if ln.startswith("| agent")))
    table = [cells(line) for line in text.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert [row[0] for row in table] == list(rows)
    for row in table:
        for column, value in zip(header[1:], row[1:], strict=True):
            assert rows[row[0]][source_header.index(column)] == value, (row[0], column)
