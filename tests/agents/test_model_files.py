"""Model folders are checked before SB3 unpickles anything; the shipped model matches its recorded hash."""

from __future__ import annotations

import json
import shutil
import zipfile

import gymnasium as gym
import pytest

import agents.rl.modelfiles as mf
import envs  # noqa: F401
from agents.rl.modelfiles import SHIPPED_MODEL_DIR, SHIPPED_MODEL_SHA256, file_sha256, verify_model_dir
from agents.rl.sb3 import ALGORITHMS, SB3Agent


@pytest.fixture
def copy_of_shipped(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(SHIPPED_MODEL_DIR, run)
    return run


def test_the_shipped_model_matches_the_hash_recorded_in_the_package():
    assert file_sha256(SHIPPED_MODEL_DIR / "model.zip") == SHIPPED_MODEL_SHA256
    config, path = verify_model_dir(SHIPPED_MODEL_DIR, "model.zip", ALGORITHMS)
    assert config["algo"] == "ppo" and path == SHIPPED_MODEL_DIR / "model.zip"


def test_a_changed_shipped_model_is_refused(copy_of_shipped, monkeypatch):
    monkeypatch.setattr(mf, "SHIPPED_MODEL_DIR", copy_of_shipped.resolve())
    verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)  # the same bytes pass
    with zipfile.ZipFile(copy_of_shipped / "model.zip", "a") as archive:
        archive.writestr("extra.txt", "tampered")
    with pytest.raises(ValueError, match="SHA-256 .* recorded in agents/rl/models/SHA256SUMS"):
        SB3Agent.load(copy_of_shipped, gym.make("exactmap/Explore-v0"))


def test_a_folder_missing_what_train_writes_is_refused(tmp_path, copy_of_shipped):
    env = gym.make("exactmap/Explore-v0")
    with pytest.raises(FileNotFoundError, match="model folder"):
        SB3Agent.load(tmp_path / "nowhere", env)
    (copy_of_shipped / "config.json").unlink()
    with pytest.raises(FileNotFoundError, match="config.json not found"):
        SB3Agent.load(copy_of_shipped, env)


@pytest.mark.parametrize(
    "config, match",
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "must hold a JSON object"),
        (json.dumps({"algo": "a2c"}), "'algo' must be one of"),
        (json.dumps({"algo": "ppo", "crop_kwargs": [48]}), "'crop_kwargs' must be a JSON object"),
    ],
)
def test_a_malformed_config_is_refused(copy_of_shipped, config, match):
    (copy_of_shipped / "config.json").write_text(config)
    with pytest.raises(ValueError, match=match):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)


def test_a_model_file_that_is_not_an_sb3_archive_is_refused(copy_of_shipped, monkeypatch):
    model = copy_of_shipped / "model.zip"
    model.write_bytes(b"\x80\x04 a raw pickle, not a zip")
    with pytest.raises(ValueError, match="not a zip archive"):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)
    with zipfile.ZipFile(model, "w") as archive:
        archive.writestr("policy.pth", b"")
    with pytest.raises(ValueError, match=r"lacks the SB3 member\(s\) \['data'\]"):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)
    with zipfile.ZipFile(model, "w") as archive:
        for name in ("data", "policy.pth", "../escape.pth"):
            archive.writestr(name, b"{}")
    with pytest.raises(ValueError, match="outside the archive"):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)
    shutil.copy(SHIPPED_MODEL_DIR / "model.zip", model)
    monkeypatch.setattr(mf, "MAX_MODEL_BYTES", 1000)
    with pytest.raises(ValueError, match="uncompressed, more than the 1000 allowed"):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)
    with pytest.raises(FileNotFoundError, match="best_model.zip not found"):
        verify_model_dir(copy_of_shipped, "best_model.zip", ALGORITHMS)


def test_an_oversized_config_is_refused_unread(copy_of_shipped, monkeypatch):
    monkeypatch.setattr(mf, "MAX_CONFIG_BYTES", 100)
    with pytest.raises(ValueError, match="more than a config.json can be"):
        verify_model_dir(copy_of_shipped, "model.zip", ALGORITHMS)


def test_shipping_a_run_folder_records_its_hash_and_nothing_else_is_needed(copy_of_shipped, tmp_path):
    models = tmp_path / "models"
    models.mkdir()
    (copy_of_shipped / "checkpoints").mkdir()
    (copy_of_shipped / "checkpoints" / "model_1_steps.zip").write_bytes(b"not shipped")
    out = mf.ship_model(copy_of_shipped, "my-model", models_dir=models)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["config.json", "learning_curve.csv", "learning_curve.png", "model.zip"]
    )
    digest = file_sha256(copy_of_shipped / "model.zip")
    assert (models / "SHA256SUMS").read_text() == f"{digest}  my-model/model.zip\n"
    assert mf.read_sums(models) == {"my-model": digest}
    mf.ship_model(copy_of_shipped, "second", models_dir=models)  # a second model keeps the first's line
    assert set(mf.read_sums(models)) == {"my-model", "second"}


def test_the_package_sums_file_is_what_sha256sum_checks():
    sums = mf.read_sums()
    shipped = {path.parent.name for path in mf.MODELS_DIR.glob("*/model.zip")}
    assert set(sums) == shipped >= {"ppo-explore-v0", "ppo-views", "ppo-mixed", "ppo-views-mixed"}
    assert (sums["ppo-explore-v0"], sums["ppo-views"]) == (SHIPPED_MODEL_SHA256, mf.SHIPPED_VIEWS_SHA256)
    for name, digest in sums.items():
        assert file_sha256(mf.MODELS_DIR / name / "model.zip") == digest


@pytest.mark.parametrize("name", ["", "../escape", "a b", 3])
def test_a_bad_shipped_name_is_refused_before_anything_is_written(copy_of_shipped, tmp_path, name):
    models = tmp_path / "models"
    models.mkdir()
    with pytest.raises(ValueError, match="name must be"):
        mf.ship_model(copy_of_shipped, name, models_dir=models)
    assert list(models.iterdir()) == []
