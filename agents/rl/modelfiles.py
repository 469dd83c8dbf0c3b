"""Checking a model folder before SB3 loads it.

**An SB3 model file can run code when it is loaded.** Its ``data`` member holds cloudpickled
Python objects (spaces, schedules, the policy class), which SB3 unpickles. Load only models from
sources you trust. These checks do not make an untrusted model safe; they refuse folders that are
not what ``scripts/train.py`` writes before anything is unpickled, and a shipped model that is not
the one this package was released with:

- the folder exists and holds ``config.json`` (a JSON object of at most :data:`MAX_CONFIG_BYTES`
  whose ``algo`` is a known algorithm and whose ``crop_kwargs``, if any, is an object) and the
  model file;
- the model file is a zip archive holding SB3's ``data`` and ``policy.pth``, no member outside the
  archive (``..`` or absolute names), and at most :data:`MAX_MODEL_BYTES` uncompressed;
- the shipped models (:data:`SHIPPED_MODEL_DIR`, the low-level PPO, and :data:`SHIPPED_VIEWS_DIR`,
  the view agent's MaskablePPO) match the SHA-256 recorded in ``models/SHA256SUMS``
  (:data:`SHIPPED_MODEL_SHA256`, :data:`SHIPPED_VIEWS_SHA256`). :func:`ship_model` writes that file
  when it copies a run folder in (``python -m agents.rl.modelfiles RUN_DIR NAME``); nobody edits it
  by hand.
"""

from __future__ import annotations

import hashlib
import importlib
import json
import shutil
import sys
import zipfile
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = [
    "MAX_CONFIG_BYTES",
    "MAX_MODEL_BYTES",
    "MOVED_MODULES",
    "MODELS_DIR",
    "SHIPPED_MODEL_DIR",
    "SHIPPED_MODEL_SHA256",
    "SHIPPED_VIEWS_DIR",
    "SHIPPED_VIEWS_SHA256",
    "check_model_archive",
    "file_sha256",
    "read_sums",
    "ship_model",
    "moved_modules",
    "verify_model_dir",
]

#: The folder of the shipped models and of their ``SHA256SUMS``.
MODELS_DIR = Path(__file__).resolve().parent / "models"
#: The model shipped with the package (what ``--agents ppo`` loads).
SHIPPED_MODEL_DIR = MODELS_DIR / "ppo-explore-v0"
#: The view agent's model shipped with the package (what ``--agents ppo-views`` loads).
SHIPPED_VIEWS_DIR = MODELS_DIR / "ppo-views"
#: What a shipped folder holds beside ``model.zip`` and ``config.json``, where the run has it.
SHIPPED_EXTRAS = ("learning_curve.csv", "learning_curve.png", "teacher/fit.csv", "teacher/fit.json", "teacher/fit.png")
#: ``config.json`` is a few hundred bytes; anything above this is not one.
MAX_CONFIG_BYTES = 1 << 20
#: The uncompressed size a model archive may claim (the shipped one is 2.2 MB).
MAX_MODEL_BYTES = 1 << 30
#: The members SB3 writes and needs.
REQUIRED_MEMBERS = ("data", "policy.pth")


def file_sha256(path: str | Path) -> str:
    """Hex SHA-256 of a file, read in 1 MB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def read_sums(models_dir: str | Path = MODELS_DIR) -> dict[str, str]:
    """``models/SHA256SUMS`` as ``{model name: SHA-256 of its model.zip}`` (``sha256sum`` format)."""
    path = Path(models_dir) / "SHA256SUMS"
    sums = {}
    for line in path.read_text().splitlines() if path.is_file() else []:
        digest, _, name = line.partition("  ")
        sums[Path(name).parent.name] = digest
    return sums


def ship_model(run_dir: str | Path, name: str, models_dir: str | Path = MODELS_DIR) -> Path:
    """Copy a run folder's final model into the package as ``models/<name>`` and record its SHA-256
    in ``models/SHA256SUMS``; what the run does not hold of :data:`SHIPPED_EXTRAS` is left out.

    :param run_dir: a run folder of ``scripts/train.py`` (checked first, as a load would).
    :param name: the shipped folder's name: letters, digits, ``-`` and ``_``.
    :return: the shipped folder.
    """
    # Deferred for start-up time: the registry, and so every script's --help, reads this module.
    from ism.files import write_text_atomic

    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_" for c in name):
        raise ValueError(f"name must be letters, digits, '-' and '_', got {name!r}")
    run = Path(run_dir)
    verify_model_dir(run, "model.zip", _KNOWN_ALGORITHMS)
    out = Path(models_dir) / name
    staging = Path(models_dir) / f".{name}.tmp"
    shutil.rmtree(staging, ignore_errors=True)
    for rel in ("model.zip", "config.json", *SHIPPED_EXTRAS):
        if (run / rel).is_file():
            (staging / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(run / rel, staging / rel)
    shutil.rmtree(out, ignore_errors=True)
    staging.rename(out)
    sums = read_sums(models_dir)
    sums[name] = file_sha256(out / "model.zip")
    text = "".join(f"{digest}  {model}/model.zip\n" for model, digest in sorted(sums.items()))
    write_text_atomic(Path(models_dir) / "SHA256SUMS", text)
    return out


def _read_config(path: Path, algorithms: Iterable[str]) -> dict[str, Any]:
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: a model folder must be one written by scripts/train.py")
    if path.stat().st_size > MAX_CONFIG_BYTES:
        raise ValueError(f"{path} is {path.stat().st_size} bytes, more than a config.json can be ({MAX_CONFIG_BYTES})")
    try:
        config = json.loads(path.read_text(encoding="utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"{path} is not valid JSON: {err}") from None
    if not isinstance(config, dict):
        raise ValueError(f"{path} must hold a JSON object, got {type(config).__name__}")
    allowed = sorted(algorithms)
    if config.get("algo") not in allowed:
        raise ValueError(f"{path}: 'algo' must be one of {allowed}, got {config.get('algo')!r}")
    if not isinstance(config.get("crop_kwargs", {}), dict):
        raise ValueError(f"{path}: 'crop_kwargs' must be a JSON object, got {config['crop_kwargs']!r}")
    return config


def check_model_archive(path: Path) -> None:
    """Refuse (``FileNotFoundError``, ``ValueError``) a file that is not an SB3 model archive (module docstring)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found")
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path} is not a zip archive, so not an SB3 model")
    try:
        with zipfile.ZipFile(path) as archive:
            members = archive.infolist()
    except (zipfile.BadZipFile, OSError) as err:
        raise ValueError(f"{path} is a damaged zip archive: {err}") from None
    names = {m.filename for m in members}
    missing = [m for m in REQUIRED_MEMBERS if m not in names]
    if missing:
        raise ValueError(f"{path} lacks the SB3 member(s) {missing}: not a model saved by SB3")
    outside = [n for n in names if n.startswith(("/", "\\")) or ".." in Path(n).parts]
    if outside:
        raise ValueError(f"{path} has members outside the archive: {outside[:3]}")
    total = sum(m.file_size for m in members)
    if total > MAX_MODEL_BYTES:
        raise ValueError(f"{path} claims {total} bytes uncompressed, more than the {MAX_MODEL_BYTES} allowed")


def verify_model_dir(run_dir: str | Path, model_file: str, algorithms: Iterable[str]) -> tuple[dict[str, Any], Path]:
    """Check a model folder (module docstring); return its config and the model file's path.

    :param run_dir: a folder written by ``scripts/train.py``.
    :param model_file: the model's name in it (``model.zip``, ``best_model.zip``).
    :param algorithms: the algorithm names ``config.json`` may give.
    :raises FileNotFoundError: when the folder, its config or its model is missing.
    :raises ValueError: when one of them is not what ``scripts/train.py`` writes, or the shipped
        model does not match its recorded hash.
    """
    folder = Path(run_dir)
    if not folder.is_dir():
        raise FileNotFoundError(f"model folder {str(folder)!r} not found (a run folder of scripts/train.py)")
    config = _read_config(folder / "config.json", algorithms)
    model = folder / model_file
    check_model_archive(model)
    recorded = {SHIPPED_MODEL_DIR: SHIPPED_MODEL_SHA256, SHIPPED_VIEWS_DIR: SHIPPED_VIEWS_SHA256}.get(folder.resolve())
    if recorded is None and folder.resolve().parent == MODELS_DIR:
        recorded = read_sums().get(folder.name)
    if recorded is not None and model_file == "model.zip":
        digest = file_sha256(model)
        if digest != recorded:
            raise ValueError(
                f"the shipped model {model} has SHA-256 {digest}, not the {recorded} recorded in "
                "agents/rl/models/SHA256SUMS: it was changed after release; reinstall the package"
            )
    return config, model


#: Where the classes a model file names by module lived before 0.2 (``agents.sb3.TinyCNN`` in a
#: model's ``policy_kwargs``), and where they live now. SB3 unpickles them by module name.
MOVED_MODULES: dict[str, str] = {"agents.sb3": "agents.rl.sb3", "agents.views_agent": "agents.rl.views_agent"}


@contextmanager
def moved_modules() -> Iterator[None]:
    """While a model loads, let the module names of :data:`MOVED_MODULES` find their new modules,
    so that a model trained before the move (the shipped ones among them) loads unchanged and keeps
    its SHA-256; the names are removed again afterwards."""
    added = []
    for old, new in MOVED_MODULES.items():
        if old not in sys.modules:
            sys.modules[old] = importlib.import_module(new)
            added.append(old)
    try:
        yield
    finally:
        for old in added:
            sys.modules.pop(old, None)


#: SHA-256 of the shipped ``model.zip``, as ``models/SHA256SUMS`` records it.
SHIPPED_MODEL_SHA256 = read_sums().get(SHIPPED_MODEL_DIR.name, "")
#: SHA-256 of the shipped view model's ``model.zip``.
SHIPPED_VIEWS_SHA256 = read_sums().get(SHIPPED_VIEWS_DIR.name, "")
#: The algorithms a shipped run folder may name (those of :data:`agents.rl.sb3.ALGORITHMS`; kept
#: here as names so that this module stays torch-free).
_KNOWN_ALGORITHMS = ("ppo", "dqn", "maskable-ppo")


def main(argv: list[str] | None = None) -> int:
    """``python -m agents.rl.modelfiles RUN_DIR NAME``: ship a run folder's model (:func:`ship_model`)."""
    import argparse

    parser = argparse.ArgumentParser(description="Ship a trained run folder's model with the package.")
    parser.add_argument("run_dir", help="a run folder of scripts/train.py")
    parser.add_argument("name", help="the shipped folder's name (ppo-explore-v0, ppo-views)")
    args = parser.parse_args(argv)
    try:
        out = ship_model(args.run_dir, args.name)
    except (FileNotFoundError, ValueError) as err:
        parser.error(str(err))
    print(f"shipped {out} (SHA-256 {read_sums()[args.name]}, recorded in {MODELS_DIR / 'SHA256SUMS'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
