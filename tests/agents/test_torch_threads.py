"""Torch's threads by training phase: few while the envs step beside numba's threads, all while SB3 trains."""

from __future__ import annotations

import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList

import envs  # noqa: F401
from agents.rl.sb3 import make_model, make_training_vec_env
from agents.rl.torch_threads import TorchThreadsByPhase, default_torch_threads, phase_threads, vec_kind


class _Spy(BaseCallback):
    """Torch's thread count at every env step."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[int] = []

    def _on_step(self) -> bool:
        self.seen.append(torch.get_num_threads())
        return True


def test_rollouts_and_updates_run_on_their_own_thread_counts(monkeypatch) -> None:
    saved = torch.get_num_threads()
    updates: list[int] = []
    train = PPO.train
    monkeypatch.setattr(PPO, "train", lambda self: (updates.append(torch.get_num_threads()), train(self))[1])
    venv = make_training_vec_env("exactmap/Explore-v0", 2, 0, {"max_steps": 30})
    try:
        model = make_model("ppo", venv, 0, n_steps=16, batch_size=32, n_epochs=1, torch_threads=None)
        spy = _Spy()
        torch.set_num_threads(2)
        model.learn(64, callback=CallbackList([TorchThreadsByPhase(rollout=1, update=2), spy]))
    finally:
        venv.close()
        torch.set_num_threads(saved)
    assert len(spy.seen) == 32 and set(spy.seen) == {1}
    assert updates == [2, 2]


def test_make_model_sets_the_threads_by_phase_by_itself_and_restores_them(monkeypatch) -> None:
    """A recipe built by hand (no callback) trains on train.py's threads: few while the batch steps."""
    saved = torch.get_num_threads()
    updates: list[int] = []
    train = PPO.train
    monkeypatch.setattr(PPO, "train", lambda self: (updates.append(torch.get_num_threads()), train(self))[1])
    venv = make_training_vec_env("exactmap/Explore-v0", 2, 0, {"max_steps": 30})  # the native batch
    try:
        assert vec_kind(venv) == "native" and phase_threads(venv) == (default_torch_threads("native"), 2)
        torch.set_num_threads(2)
        model = make_model("ppo", venv, 0, n_steps=16, batch_size=32, n_epochs=1)
        spy = _Spy()
        model.learn(64, callback=spy)  # the user's callback runs beside the phases
        assert torch.get_num_threads() == 2  # as it was found
        fixed = make_model("ppo", venv, 0, n_steps=16, batch_size=32, n_epochs=1, torch_threads=1)
        fixed.learn(32)
        assert updates[-1] == 1
    finally:
        venv.close()
        torch.set_num_threads(saved)
    assert set(spy.seen) == {default_torch_threads("native")} and updates[:2] == [2, 2]
