"""Pages generated from the code when the site is built, so that they cannot drift from it.

On Sphinx's ``builder-inited`` event this extension writes Markdown into ``docs/_generated/``
(gitignored): pages, which the hand-written pages link to, and fragments under ``fragments/``
(not pages themselves), which they include:

- ``fragments/ids.md``: the table of registered ids, from :data:`envs.registration.VARIANTS` and
  :data:`envs.registration.VIEW_VARIANTS`;
- ``envs/<name>.md``: one page per registered id (what it is, the settings it changes against
  :class:`envs.EnvConfig`'s defaults, how to make it, its spaces);
- ``fragments/id_pages.md``: the toctree of those pages, in the registry's order;
- ``fragments/settings.md``: the settings table, from the fields of :class:`envs.EnvConfig`, their defaults
  and the ``:param:`` entries of its docstring;
- ``fragments/view_settings.md``: the view-level env's own settings, from the signature and docstring of
  ``ExploreViewsEnv``.

The functions are importable on their own (``tests/test_docs.py`` calls them without Sphinx).
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import re
from fractions import Fraction
from pathlib import Path
from typing import Any

#: Where the pages are written, relative to the Sphinx source folder (docs/).
GENERATED = "_generated"

#: The README sections that docstrings cite ("README, The model"), and where they now live.
#: A page is a ``{doc}`` target, a section a ``{ref}`` label; both resolve from any page.
README_SECTIONS = {
    "The model": "{doc}`The model </model>`",
    "Choose the log-odds settings": "{ref}`choose-the-log-odds-settings`",
    "Use your own map": "{ref}`use-your-own-map`",
    "The learned view agent": "{doc}`The learned view agent </view-agent>`",
    "Parallel and distributed evaluation": "{doc}`Parallel and distributed evaluation </parallel>`",
    "Calibrate the model to a log": "{doc}`Calibrate the model to a log </calibration>`",
}


# ----------------------------------------------------------------------------------------------
# Turning docstrings and values into Markdown


def rst_to_myst(text: str) -> str:
    """The inline reST of a docstring (``literals``, :role:`targets`, README citations) as MyST,
    as a sentence (its first letter capitalised)."""
    text = text[:1].upper() + text[1:]
    text = re.sub(r"``(.+?)``", r"`\1`", text)
    text = re.sub(r":(\w+):`([^`]+)`", r"{py:\1}`\2`", text)

    def cite(match: re.Match[str]) -> str:
        section = match.group(1)
        page = README_SECTIONS.get(section)
        return f"(see {page})" if page else match.group(0)

    text = re.sub(r"\(README,? ([^)]+)\)", cite, text)
    return text.replace("|", "\\|")


def param_docs(doc: str | None) -> tuple[dict[str, str], dict[str, str]]:
    """The ``:param name: text`` entries of a docstring, and the heading each one stands under.

    A heading is an unindented line between the summary and the fields that is not a field itself
    (:class:`envs.EnvConfig` groups its settings under "Map", "Sensor", ...).
    """
    params: dict[str, str] = {}
    groups: dict[str, str] = {}
    group = ""
    current = None
    for line in inspect.cleandoc(doc or "").splitlines()[1:]:
        field = re.match(r"\s*:param (\w+):\s*(.*)", line)
        if field:
            current = field.group(1)
            params[current] = field.group(2).strip()
            groups[current] = group
        elif line and not line[0].isspace() and not line.startswith(":"):
            group, current = line.strip(), None
        elif current is not None and line.strip():
            params[current] += " " + line.strip()
        else:
            current = None
    return params, groups


def _pi_fraction(value: float) -> str | None:
    """``pi / 6`` for 0.5235..., when a value is a simple fraction of pi."""
    if value == 0:
        return None
    ratio = Fraction(value / math.pi).limit_denominator(12)
    if abs(float(ratio) * math.pi - value) > 1e-12:
        return None
    num = "pi" if ratio.numerator == 1 else f"{ratio.numerator} pi"
    return num if ratio.denominator == 1 else f"{num} / {ratio.denominator}"


def describe_sensor(sensor: Any) -> str:
    """A beam model in a few words: its preset name, rays, field of view, ranges and noise."""
    fov = math.degrees(sensor.fov_rad)
    sigma = f"{sensor.sigma_a_m:g} m"
    if sensor.sigma_linear:
        sigma += f" + {sensor.sigma_linear:g} d"
    if sensor.sigma_b_per_m:
        sigma += f" + {sensor.sigma_b_per_m:g} d^2"
    ranges = f"{sensor.z_min_m:g}-{sensor.z_max_m:g} m"
    return f"{sensor.name}: {sensor.n_rays} rays over {fov:.0f} deg, {ranges}, sigma {sigma}"


def format_value(value: Any) -> str:
    """A setting's value as the table shows it (a Markdown code span, or words for a beam model)."""
    if hasattr(value, "fov_rad") and hasattr(value, "n_rays"):
        return describe_sensor(value)
    if isinstance(value, float) and not isinstance(value, bool):
        pi = _pi_fraction(value)
        return f"`{value:.6g}` ({pi})" if pi else f"`{value!r}`"
    if isinstance(value, str):
        return f'`"{value}"`'
    return f"`{value!r}`".replace("|", "\\|")


def field_default(field: dataclasses.Field) -> Any:
    """A dataclass field's default, calling its factory."""
    if field.default is not dataclasses.MISSING:
        return field.default
    if field.default_factory is not dataclasses.MISSING:
        return field.default_factory()
    raise ValueError(f"setting {field.name!r} has no default")


# ----------------------------------------------------------------------------------------------
# The pages


def settings_markdown() -> str:
    """The table of every :class:`envs.EnvConfig` field: one table per docstring group."""
    from envs import EnvConfig

    params, groups = param_docs(EnvConfig.__doc__)
    lines = ["<!-- Generated by docs/_ext/exactmap_docs.py from envs.EnvConfig; do not edit. -->", ""]
    current = None
    for field in dataclasses.fields(EnvConfig):
        group = groups.get(field.name, "Other")
        if group != current:
            lines += ["", f"## {group}", "", "| setting | default | type | meaning |", "|---|---|---|---|"]
            current = group
        meaning = rst_to_myst(params.get(field.name, ""))
        kind = str(field.type).replace("|", "or")
        lines.append(f"| `{field.name}` | {format_value(field_default(field))} | `{kind}` | {meaning} |")
    return "\n".join(lines) + "\n"


def changed_settings(kwargs: dict[str, Any]) -> str:
    """The README's form of an id's changed settings: ``key=value`` code spans, or "none"."""
    if not kwargs:
        return "none"
    return ", ".join(f"`{key}={value!r}`" for key, value in kwargs.items())


def ids_table(link: str | None = None) -> str:
    """The table of the :data:`envs.registration.VARIANTS` ids (the README holds it as is).

    :param link: with a folder (e.g. ``"_generated/envs/"``), each id links to its page there.
    """
    from envs.registration import NAMESPACE, VARIANTS

    lines = ["| id | what it is | settings changed |", "|---|---|---|"]
    for name, (what, kwargs) in VARIANTS.items():
        cell = f"`{NAMESPACE}/{name}`"
        if link is not None:
            cell = f"[{cell}]({link}{name}.md)"
        lines.append(f"| {cell} | {what} | {changed_settings(kwargs)} |")
    return "\n".join(lines) + "\n"


def view_ids_table(link: str | None = None) -> str:
    """The table of the decision-level ids of :data:`envs.registration.VIEW_VARIANTS`."""
    from envs.registration import NAMESPACE, VIEW_VARIANTS

    lines = ["| id | what it is |", "|---|---|"]
    for name, (what, _entry, _kwargs) in VIEW_VARIANTS.items():
        cell = f"`{NAMESPACE}/{name}`"
        if link is not None:
            cell = f"[{cell}]({link}{name}.md)"
        lines.append(f"| {cell} | {what} |")
    return "\n".join(lines) + "\n"


def _spaces(env_id: str) -> tuple[str, str] | None:
    """The observation and action spaces of an id that needs no map folder (made, then closed)."""
    import gymnasium as gym

    env = gym.make(env_id)
    try:
        return repr(env.observation_space), repr(env.action_space)
    finally:
        env.close()


def id_page(name: str) -> str:
    """The page of one :data:`envs.registration.VARIANTS` id."""
    from envs import EnvConfig
    from envs.registration import NAMESPACE, VARIANTS

    what, kwargs = VARIANTS[name]
    env_id = f"{NAMESPACE}/{name}"
    folder = "map_dir" in what
    defaults = {f.name: field_default(f) for f in dataclasses.fields(EnvConfig)}
    make_args = ', map_dir="path/to/maps"' if folder else ""
    lines = [
        "<!-- Generated by docs/_ext/exactmap_docs.py from envs.registration.VARIANTS; do not edit. -->",
        "",
        f"# `{env_id}`",
        "",
        f"{what[0].upper()}{what[1:]}.",
        "",
        "```python",
        "import gymnasium as gym",
        "import envs  # registers the exactmap/ ids",
        "",
        f'env = gym.make("{env_id}"{make_args})                # one env',
        f'venv = gym.make_vec("{env_id}", num_envs=8{make_args})  # the native batch',
        "```",
        "",
        "## Settings changed",
        "",
    ]
    if kwargs:
        lines += [
            "Every other setting keeps the default of the [settings table](../../settings.md).",
            "",
            "| setting | this id | default |",
            "|---|---|---|",
        ]
        config = EnvConfig(**{k: v for k, v in kwargs.items() if k != "map_dir_kwargs"})
        for key, value in kwargs.items():
            shown = getattr(config, key) if key == "sensor" else value
            given = f"`{value!r}`" if key == "sensor" else format_value(shown)
            if key == "sensor":
                given += f" ({describe_sensor(getattr(config, key))})"
            lines.append(f"| `{key}` | {given} | {format_value(defaults[key])} |")
    else:
        lines.append("None: every setting is the default of the [settings table](../../settings.md).")
    lines += ["", "## Spaces", ""]
    if folder:
        lines.append(
            "They depend on the folder's maps: the observation's `\"map\"` is `(1, rows, cols)` of the "
            "largest map, and the actions are those of `exactmap/Explore-v0`."
        )
    else:
        observation, action = _spaces(env_id)
        lines += ["```text", f"observation: {observation}", f"action:      {action}", "```"]
    lines += [
        "",
        "See [the environments](../../envs.md) for what the observation, actions, reward and info mean, and "
        "[the vector env](../../vector-env.md) for the batch.",
    ]
    return "\n".join(lines) + "\n"


def view_settings_markdown() -> str:
    """The view-level env's own settings, from ``ExploreViewsEnv``'s signature and docstring."""
    from envs.views import ExploreViewsEnv

    params, _ = param_docs(ExploreViewsEnv.__doc__)
    lines = ["| setting | default | meaning |", "|---|---|---|"]
    for name, parameter in inspect.signature(ExploreViewsEnv.__init__).parameters.items():
        if name in ("self", "render_mode") or parameter.kind is parameter.VAR_KEYWORD:
            continue
        section = "{ref}`the reward <view-reward>`" if name == "reward" else "{ref}`the settings <view-settings>`"
        meaning = rst_to_myst(params.get(name, "")).replace("module docstring", f"see {section}")
        lines.append(f"| `{name}` | {format_value(parameter.default)} | {meaning} |")
    if "settings" in params:
        lines.append(f"| every other keyword | | {rst_to_myst(params['settings'])} |")
    return "\n".join(lines) + "\n"


def view_id_page(name: str) -> str:
    """The page of one :data:`envs.registration.VIEW_VARIANTS` id."""
    from envs.registration import NAMESPACE, VIEW_VARIANTS

    what, entry, kwargs = VIEW_VARIANTS[name]
    env_id = f"{NAMESPACE}/{name}"
    folder = "map_dir" in what
    make_args = ', map_dir="path/to/maps"' if folder else ""
    lines = [
        "<!-- Generated by docs/_ext/exactmap_docs.py from envs.registration.VIEW_VARIANTS; do not edit. -->",
        "",
        f"# `{env_id}`",
        "",
        f"{what[0].upper()}{what[1:]}. A decision-level id: its action chooses where to go next, and "
        "[the learned view agent](../../view-agent.md) explains the candidates, the observation and the reward.",
        "",
        "```python",
        "import gymnasium as gym",
        "import envs  # registers the exactmap/ ids, the view-level ones too",
        "",
        f'env = gym.make("{env_id}"{make_args})',
        "```",
        "",
        f"Entry point `{entry}` (imported only when the id is made); settings {changed_settings(kwargs)}. "
        "It has no vector entry point.",
        "",
        "## Settings",
        "",
        view_settings_markdown(),
    ]
    return "\n".join(lines) + "\n"


def id_pages_toctree() -> str:
    """The toctree of the id pages, in the registry's order."""
    from envs.registration import VARIANTS, VIEW_VARIANTS

    names = [*VARIANTS, *VIEW_VARIANTS]
    return "\n".join(
        ["```{toctree}", ":maxdepth: 1", ":hidden:", "", *(f"{GENERATED}/envs/{n}" for n in names), "```", ""]
    )


def pages() -> dict[str, str]:
    """Every generated file: its path under ``_generated/`` and its text."""
    from envs.registration import VARIANTS, VIEW_VARIANTS

    out = {
        "fragments/ids.md": ids_table(link=f"{GENERATED}/envs/"),
        "fragments/view_ids.md": view_ids_table(link=f"{GENERATED}/envs/"),
        "fragments/id_pages.md": id_pages_toctree(),
        "fragments/settings.md": settings_markdown(),
        "fragments/view_settings.md": view_settings_markdown(),
    }
    for name in VARIANTS:
        out[f"envs/{name}.md"] = id_page(name)
    for name in VIEW_VARIANTS:
        out[f"envs/{name}.md"] = view_id_page(name)
    return out


def write_pages(folder: Path) -> list[Path]:
    """Write :func:`pages` under ``folder``, touching only files whose text changed."""
    written = []
    for relative, text in pages().items():
        path = folder / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.exists() or path.read_text() != text:
            path.write_text(text)
        written.append(path)
    return written


def tidy_docstring(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    """Two habits of the docstrings that reST reads otherwise, mended for autodoc (in place).

    ``**kwargs`` outside a literal starts emphasis in reST: it is escaped. A line of text right
    after a field list (``:param ...:`` then "Other parameters as ...") must follow a blank line.
    """
    in_fields = False
    out: list[str] = []
    for line in lines:
        parts = re.split(r"(``.*?``)", line)
        line = "".join(p if p.startswith("``") else re.sub(r"(?<![\\*])\*\*(\w)", r"\\*\\*\1", p) for p in parts)
        stripped = line.lstrip()
        if stripped.startswith(":"):
            in_fields = True
        elif in_fields and stripped and len(line) - len(stripped) == 0:
            out.append("")
            in_fields = False
        elif not stripped:
            in_fields = False
        out.append(line)
    lines[:] = out


def _generate(app: Any) -> None:
    write_pages(Path(app.srcdir) / GENERATED)


def setup(app: Any) -> dict[str, Any]:
    app.connect("builder-inited", _generate)
    app.connect("autodoc-process-docstring", tidy_docstring)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
