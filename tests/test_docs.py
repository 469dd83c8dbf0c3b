"""The documentation site: its examples run and print what the pages show; its generated pages cover the code.

The site itself is built by ``sphinx-build -W -b html docs docs/_build/html`` (the ``docs`` extra);
these tests need no Sphinx.
"""

from __future__ import annotations

import dataclasses
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
EXAMPLES = sorted((DOCS / "examples").glob("*.py"))
PAGES = sorted(DOCS.glob("*.md")) + sorted((DOCS / "api").glob("*.md"))

sys.path.insert(0, str(DOCS / "_ext"))
import exactmap_docs  # noqa: E402  (docs/_ext is no package)

sys.path.remove(str(DOCS / "_ext"))


def test_there_are_examples():
    assert len(EXAMPLES) >= 7


@pytest.mark.slow
@pytest.mark.parametrize("example", EXAMPLES, ids=[path.stem for path in EXAMPLES])
def test_example_prints_its_expected_output(example, tmp_path):
    # Run as a user would (python docs/examples/NAME.py), on this checkout's packages.
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run(
        [sys.executable, str(example)], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout == example.with_suffix(".out").read_text()


@pytest.mark.parametrize("example", EXAMPLES, ids=[path.stem for path in EXAMPLES])
def test_every_example_and_its_output_are_on_a_page(example):
    text = "".join(page.read_text() for page in PAGES)
    assert f"```{{literalinclude}} examples/{example.name}" in text
    assert f"```{{literalinclude}} examples/{example.stem}.out" in text


def test_generated_settings_page_lists_every_envconfig_field():
    import envs

    page = exactmap_docs.settings_markdown()
    params, _ = exactmap_docs.param_docs(envs.EnvConfig.__doc__)
    for field in dataclasses.fields(envs.EnvConfig):
        assert f"| `{field.name}` |" in page, field.name
        assert params.get(field.name), f"{field.name} has no :param: entry in EnvConfig's docstring"
    # Defaults as the dataclass holds them (a callable's default is called).
    assert '| `map_source` | `"rooms"` |' in page
    assert "| `max_steps` | `400` |" in page
    assert "`0.523599` (pi / 6)" in page
    assert "lidar: 90 rays over 360 deg, 0.1-3 m" in page


def test_generated_view_settings_list_every_argument():
    import inspect

    from envs.views import ExploreViewsEnv

    page = exactmap_docs.view_settings_markdown()
    for name, parameter in inspect.signature(ExploreViewsEnv.__init__).parameters.items():
        if name not in ("self", "render_mode") and parameter.kind is not parameter.VAR_KEYWORD:
            assert f"| `{name}` |" in page, name


def test_every_registered_id_has_a_generated_page(tmp_path):
    import envs

    written = exactmap_docs.write_pages(tmp_path)
    assert all(path.is_file() for path in written)
    toctree = (tmp_path / "fragments" / "id_pages.md").read_text()
    for env_id in [*envs.ENV_IDS, *envs.VIEW_ENV_IDS]:
        name = env_id.split("/", 1)[1]
        page = (tmp_path / "envs" / f"{name}.md").read_text()
        assert f"# `{env_id}`" in page
        assert f"_generated/envs/{name}" in toctree
        assert f"`{env_id}`" in (tmp_path / "fragments" / ("view_ids.md" if "Views" in name else "ids.md")).read_text()
    # A second write changes nothing (Sphinx then rereads nothing).
    before = {path: path.stat().st_mtime_ns for path in written}
    exactmap_docs.write_pages(tmp_path)
    assert before == {path: path.stat().st_mtime_ns for path in written}


def test_settings_changed_by_an_id_are_its_registered_ones():
    from envs.registration import VARIANTS

    for name, (_, kwargs) in VARIANTS.items():
        page = exactmap_docs.id_page(name)
        for key in kwargs:
            assert f"| `{key}` |" in page, (name, key)


def test_docstring_tidying_escapes_kwargs_outside_literals_and_ends_field_lists():
    lines = ["f(rng, **kwargs) -> map, ``{**kw}``", ":param a: one", "    more", "Other parameters as b."]
    exactmap_docs.tidy_docstring(None, "function", "f", None, None, lines)
    assert lines == [
        "f(rng, \\*\\*kwargs) -> map, ``{**kw}``",
        ":param a: one",
        "    more",
        "",
        "Other parameters as b.",
    ]


def test_api_pages_cover_every_module():
    import importlib
    import pkgutil

    for package in ("ism", "envs", "agents"):
        page = (DOCS / "api" / f"{package}.md").read_text()
        documented = set(re.findall(r"\.\. automodule:: (\S+)", page))
        modules = importlib.import_module(package).__path__
        for info in pkgutil.walk_packages(modules, prefix=f"{package}."):
            if not info.name.rsplit(".", 1)[1].startswith("_"):
                assert info.name in documented, f"{info.name}: run python docs/_ext/api_pages.py"
        assert page.startswith("% API reference")


def test_pages_link_to_files_that_exist():
    for page in PAGES:
        text = page.read_text()
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text):
            if target.startswith(("http", "_generated/")):
                continue
            assert (page.parent / target).exists(), (page.name, target)
        for target in re.findall(r"```\{(?:include|literalinclude)\} (\S+)", text):
            if not target.startswith("_generated/"):
                assert (page.parent / target).exists(), (page.name, target)


def test_the_docs_extra_pins_the_site_builders():
    text = (ROOT / "pyproject.toml").read_text()
    table = text.split("[project.optional-dependencies]", 1)[1].split("\n[", 1)[0]
    block = re.search(r"^docs = \[(.*?)^\]", table, re.S | re.M).group(1)
    extra = re.findall(r'"([^"]+)"', block)
    names = {re.split(r"[<>=!~ ]", requirement, maxsplit=1)[0] for requirement in extra}
    assert {"sphinx", "myst-parser", "furo"} <= names
    assert all("<" in requirement for requirement in extra)  # upper bounds: new majors break -W builds
