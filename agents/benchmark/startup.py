"""The start-up figures, each in a fresh interpreter (this process has loaded everything already):

- ``cli_help_s``: the slowest ``--help`` of the scripts, and ``cli_help_s_per_script`` each one's
  (seconds from starting ``python scripts/<name>.py --help`` to its exit; ``python -m
  agents.commands.<name> --help`` where the package has no ``scripts/`` beside it, an install);
- ``worker_start_s``: a planner-only evaluation worker, from starting the interpreter to a
  :class:`agents.parallel.spec.WorkerState` made (its imports included); ``worker_loads_torch``
  says whether torch was loaded by then (it should not be);
- ``import_s_ism``, ``import_s_envs``, ``import_s_agents``: ``import <package>`` alone, timed inside
  the interpreter.

Every figure is the best of its passes, in seconds.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

import agents

__all__ = [
    "commands",
    "PACKAGES",
    "STARTUP_KEYS",
    "help_seconds",
    "import_seconds",
    "startup_table",
    "time_startup",
    "worker_start",
]

#: The packages whose import is timed.
PACKAGES = ("ism", "envs", "agents")
#: The figures of :func:`time_startup` at the top level of the results.
STARTUP_KEYS = ("cli_help_s", "worker_start_s", *(f"import_s_{p}" for p in PACKAGES))

#: The folder that holds the packages this process runs (a checkout's root, or site-packages).
ROOT = Path(agents.__file__).resolve().parents[1]


def commands() -> list[str]:
    """The scripts timed: those of ``scripts/`` in a checkout; in an install, the modules of
    :mod:`agents.commands` that the distribution's ``exactmap-*`` entry points run."""
    folder = ROOT / "scripts"
    if folder.is_dir():
        return sorted(p.stem for p in folder.glob("*.py") if not p.name.startswith("_"))
    points = metadata.entry_points(group="console_scripts")
    return sorted(p.value.split(":")[0].rsplit(".", 1)[1] for p in points if p.value.startswith("agents.commands."))


#: A planner-only worker's start: its imports and its WorkerState, then whether torch is loaded.
WORKER_PROBE = """
from agents.parallel.spec import EvalSpec, WorkerState
state = WorkerState(EvalSpec("exactmap/Explore-v0", {}, ("frontier",), 0, None, None, {}, 1), check_files=False)
import sys
print("torch" in sys.modules, flush=True)
state.close()
"""


def _environment() -> dict[str, str]:
    """This process's environment, with the packages it runs first on the path of the child."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return env


def help_seconds(name: str, passes: int = 1) -> float:
    """Seconds of ``--help`` of the command ``name`` in a fresh interpreter, best of ``passes``."""
    script = ROOT / "scripts" / f"{name}.py"
    argv = [str(script)] if script.is_file() else ["-m", f"agents.commands.{name}"]
    best = float("inf")
    for _ in range(passes):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, *argv, "--help"], env=_environment(), stdout=subprocess.DEVNULL, check=True)
        best = min(best, time.perf_counter() - t0)
    return best


def worker_start(passes: int = 1) -> tuple[float, bool]:
    """``(seconds, torch loaded)`` of a planner-only worker's start (module docstring), best of ``passes``."""
    best, torch_loaded = float("inf"), False
    for _ in range(passes):
        t0 = time.perf_counter()
        with subprocess.Popen(
            [sys.executable, "-c", WORKER_PROBE], env=_environment(), stdout=subprocess.PIPE, text=True
        ) as proc:
            assert proc.stdout is not None
            line = proc.stdout.readline()
            seconds = time.perf_counter() - t0
            proc.stdout.read()
        if proc.returncode != 0 or line.strip() not in ("True", "False"):
            raise RuntimeError(f"the worker start-up probe failed (exit code {proc.returncode})")
        best, torch_loaded = min(best, seconds), torch_loaded or line.strip() == "True"
    return best, torch_loaded


def import_seconds(package: str, passes: int = 1) -> float:
    """Seconds of ``import <package>`` in a fresh interpreter (timed inside it), best of ``passes``."""
    code = f"import time\nt0 = time.perf_counter()\nimport {package}\nprint(time.perf_counter() - t0)"
    best = float("inf")
    for _ in range(passes):
        out = subprocess.run(
            [sys.executable, "-c", code], env=_environment(), capture_output=True, text=True, check=True
        ).stdout
        best = min(best, float(out.strip().splitlines()[-1]))
    return best


def time_startup(quick: bool) -> dict:
    """Every start-up figure (module docstring)."""
    passes = 1 if quick else 3
    per_script = {name: help_seconds(name, passes) for name in commands()}
    out: dict = {"cli_help_s": max(per_script.values()), "cli_help_s_per_script": per_script}
    out["worker_start_s"], out["worker_loads_torch"] = worker_start(passes)
    for package in PACKAGES:
        out[f"import_s_{package}"] = import_seconds(package, passes)
    slowest = max(per_script, key=per_script.__getitem__)
    print(f"  --help of the scripts        {out['cli_help_s']:>8.2f} s at most ({slowest})", file=sys.stderr)
    print(f"  planner-only worker start    {out['worker_start_s']:>8.2f} s", file=sys.stderr)
    return out


def startup_table(results: dict) -> str:
    """The start-up figures as a Markdown table."""
    lines = ["| start-up (fresh interpreter) | s |", "|---|---:|"]
    for name, seconds in results["cli_help_s_per_script"].items():
        lines.append(f"| scripts/{name}.py --help | {seconds:.2f} |")
    torch_note = ", torch loaded" if results["worker_loads_torch"] else ", no torch"
    lines.append(f"| planner-only evaluation worker ready{torch_note} | {results['worker_start_s']:.2f} |")
    for package in PACKAGES:
        lines.append(f"| import {package} | {results[f'import_s_{package}']:.2f} |")
    return "\n".join(lines)
