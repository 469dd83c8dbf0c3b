"""The README's examples run and print what the README shows; its tables list what exists."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"

# Each example is a python block followed directly by a plain block holding its output.
EXAMPLES = re.findall(r"```python\n(.*?)```\n\n```\n(.*?)```", README.read_text(), re.S)


def test_the_readme_has_its_examples():
    assert len(EXAMPLES) >= 2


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
    assert commands[1] in ci.splitlines()


def test_readme_lists_every_registered_id_and_every_setting():
    import envs

    text = README.read_text()
    for env_id in envs.ENV_IDS:
        assert f"| `{env_id}` |" in text, env_id
    settings = text[text.index("### Settings") :]
    for field in dataclasses.fields(envs.EnvConfig):
        assert f"`{field.name}`" in settings, field.name
