"""Stateful fuzzing of the envs: one hypothesis RuleBasedStateMachine per family of ids, and the vector env.

The machines interleave resets (with and without seeds, with valid and invalid options), valid
and invalid actions, rendering, pickling and deep copies. After a refused call nothing has changed
(belief, pose, counters, random state); after every accepted one the soak's invariants hold
(:mod:`envs.invariants`), every episode's rewards add up, and a copy steps exactly as the original.
Budgets: tests/fuzzing.py (EXACTMAP_FUZZ for a long run).
"""

from __future__ import annotations

import atexit
import copy
import functools
import math
import pickle
import shutil
import tempfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, precondition, rule

import envs  # noqa: F401
from envs import GridMap
from envs.generators import rooms_map
from envs.invariants import EpisodeLedger, batch_violations, info_violations, running_sum_violations, slot_violations
from envs.loaders import save_image_map
from tests.fuzzing import fuzz_settings

#: Families of ids: the same kind of action space and sensor behave alike.
FAMILIES = {
    "lidar": ["exactmap/Explore-v0", "exactmap/ExploreHall-v0", "exactmap/ExploreMaze-v0"],
    "camera": ["exactmap/ExploreKinect-v0", "exactmap/PaperScenario-v0"],
    "continuous": ["exactmap/ExploreContinuous-v0"],
    "folder": ["exactmap/ExploreFolder-v0"],
}
SEED = st.one_of(st.none(), st.integers(0, 2**32 - 1))
#: The first reset is seeded: an unseeded one would draw from the OS, and a failing example would not replay.
FIRST_SEED = st.integers(0, 2**32 - 1)
REFUSED = (ValueError, TypeError, gym.error.Error)


@functools.cache
def map_folder() -> str:
    """A folder of three generated rooms maps (5 cm pixels), removed when the tests end."""
    path = Path(tempfile.mkdtemp(prefix="fuzz-maps-"))
    atexit.register(shutil.rmtree, path, True)
    rng = np.random.default_rng(7)
    for k in range(3):
        save_image_map(rooms_map(rng, shape=(96, 128), resolution_m=0.05), path / f"m{k}.png")
    return str(path)


def make(env_id: str, **kw):
    if env_id == "exactmap/ExploreFolder-v0":
        kw["map_dir"] = map_folder()
    return kw


def snapshot(state, generators) -> list:
    """Everything a refused call must leave alone."""
    arrays = [
        state.grids.prob,
        state.pose,
        state.steps,
        state.collisions,
        state.path_length_m,
        state.entropy_bits,
        state.metrics,
        state.rng,
        state.observed,
    ]
    return [a.copy() for a in arrays] + [g.bit_generator.state if g is not None else None for g in generators]


def same(a: list, b: list) -> bool:
    """Equal item by item, NaN equal to NaN."""

    def eq(x, y) -> bool:
        if isinstance(x, np.ndarray):
            return np.array_equal(x, y, equal_nan=True)
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            return True
        return x == y

    return all(eq(x, y) for x, y in zip(a, b, strict=True))


def bad_actions(env) -> list:
    if isinstance(env.action_space, gym.spaces.Discrete):
        return [3, -1, 1.5, True, "0", np.array([0, 1]), None]
    return [np.array([2.0, 0.0]), np.array([math.nan, 0.0]), np.zeros(3), 0.5, np.array([0.0, -1.5]), None]


def bad_reset_options(env) -> list:
    x0, x1, _, _ = env.unwrapped.episodes.extent_m
    wrong = GridMap(np.zeros((5, 5), dtype=bool), env.unwrapped.resolution_m)
    options = [
        {"bogus": 1},
        "start_pose",
        {"map": wrong},
        {"map": "rooms"},
        {"start_pose": (math.nan, 1.0, 0.0)},
        {"start_pose": (x1 + 5.0, 1.0, 0.0)},
        {"start_pose": (1.0,)},
    ]
    if env.unwrapped.folder is None:
        options.append({"map_index": 0})
    else:
        options += [{"map_index": 99}, {"map_index": "0"}]
    return options


def action_strategy(env):
    if isinstance(env.action_space, gym.spaces.Discrete):
        return st.integers(0, env.action_space.n - 1)
    return st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)).map(lambda a: np.array(a, dtype=np.float32))


def env_machine(family: str) -> type[RuleBasedStateMachine]:
    ids = FAMILIES[family]

    class EnvMachine(RuleBasedStateMachine):
        @initialize(env_id=st.sampled_from(ids), seed=FIRST_SEED, render=st.booleans())
        def start(self, env_id, seed, render):
            self.env = gym.make(env_id, **make(env_id, render_mode="rgb_array" if render else None)).unwrapped
            self.cfg = self.env.config
            self.ledger = EpisodeLedger(self.cfg.reward_scale, self.cfg.collision_penalty)
            self._reset(seed, None)

        def _reset(self, seed, options):
            self.obs, self.info = self.env.reset(seed=seed, options=options)
            self.ledger.start(self.info["entropy_bits"])

        def _snap(self):
            return snapshot(self.env.state, [self.env.np_random])

        @rule(seed=SEED, start_here=st.booleans(), index=st.integers(0, 2))
        def reset(self, seed, start_here, index):
            options = {}
            if start_here:  # may not fit on the next map: then it is refused and changes nothing
                options["start_pose"] = self.env.pose
            if self.env.folder is not None:
                options["map_index"] = index
            before = self._snap()
            try:
                self._reset(seed, options)
            except ValueError as err:
                assert "start pose" in str(err)
                assert same(before, self._snap())

        @rule(data=st.data())
        def refused_reset(self, data):
            options = data.draw(st.sampled_from(bad_reset_options(self.env)))
            before = self._snap()
            with pytest.raises(REFUSED):
                self.env.reset(seed=data.draw(SEED), options=options)
            assert same(before, self._snap())

        @rule(seed=st.sampled_from([-1, 1.5, "0"]))
        def refused_seed(self, seed):
            before = self._snap()
            with pytest.raises(REFUSED):
                self.env.reset(seed=seed)
            assert same(before, self._snap())

        @rule(data=st.data())
        def step(self, data):
            action = data.draw(action_strategy(self.env))
            self.obs, reward, terminated, truncated, self.info = self.env.step(action)
            assert isinstance(reward, float) and math.isfinite(reward)
            self.ledger.add(reward, self.info)
            if terminated or truncated:
                assert self.ledger.finish(self.info) == []
                self._reset(None, None)

        @rule(data=st.data())
        def refused_step(self, data):
            action = data.draw(st.sampled_from(bad_actions(self.env)))
            before = self._snap()
            with pytest.raises(REFUSED):
                self.env.step(action)
            assert same(before, self._snap())

        @precondition(lambda self: self.env.render_mode == "rgb_array")
        @rule()
        def render(self):
            before = self._snap()
            frame = self.env.render()
            assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
            assert same(before, self._snap())

        @rule(how=st.sampled_from(["pickle", "deepcopy"]), data=st.data())
        def copy_steps_as_the_original(self, how, data):
            twin = pickle.loads(pickle.dumps(self.env)) if how == "pickle" else copy.deepcopy(self.env)
            action = data.draw(action_strategy(self.env))
            a = self.env.step(action)
            b = twin.step(action)
            for key in ("map", "pose"):
                assert np.array_equal(a[0][key], b[0][key])
            assert a[1:4] == b[1:4] and same(list(a[4].values()), list(b[4].values()))  # NaN log-loss equals NaN
            self.env.close()
            self.env = twin  # carry on with the copy: it must be a whole env
            self.obs, reward, terminated, truncated, self.info = b
            self.ledger.add(reward, self.info)
            if terminated or truncated:
                assert self.ledger.finish(self.info) == []
                self._reset(None, None)

        @invariant()
        def invariants_of_the_soak(self):
            if not hasattr(self, "env"):
                return
            st_ = self.env.state
            problems = slot_violations(st_, 0, self.cfg.robot_radius_m) + info_violations(self.info)
            problems += running_sum_violations(st_, 0, self.cfg.free_threshold)
            assert problems == []
            assert np.array_equal(self.obs["map"][0].ravel(), st_.obs_map[0])

        def teardown(self):
            if hasattr(self, "env"):
                self.env.close()

    EnvMachine.__name__ = EnvMachine.__qualname__ = f"EnvMachine_{family}"
    EnvMachine.TestCase.settings = fuzz_settings(max_examples=6, stateful_step_count=25)
    return EnvMachine


TestLidarEnvFuzz = env_machine("lidar").TestCase
TestCameraEnvFuzz = env_machine("camera").TestCase
TestContinuousEnvFuzz = env_machine("continuous").TestCase
TestFolderEnvFuzz = env_machine("folder").TestCase


class VectorEnvMachine(RuleBasedStateMachine):
    """The native vector env of one id per run: partial resets, steps, refused calls, copies."""

    @initialize(
        env_id=st.sampled_from([i for ids in FAMILIES.values() for i in ids]), n=st.integers(1, 4), seed=FIRST_SEED
    )
    def start(self, env_id, n, seed):
        self.venv = gym.make_vec(env_id, num_envs=n, **make(env_id, render_mode="rgb_array"))
        self.n = n
        cfg = self.venv.config
        self.cfg = cfg
        self.ledgers = [EpisodeLedger(cfg.reward_scale, cfg.collision_penalty) for _ in range(n)]
        _, info = self.venv.reset(seed=seed)
        for i in range(n):
            self.ledgers[i].start(float(info["entropy_bits"][i]))

    def _snap(self):
        return snapshot(self.venv.state, self.venv.sim.generators)

    def _actions(self, data):
        space = self.venv.single_action_space
        if isinstance(space, gym.spaces.Discrete):
            return np.array(data.draw(st.lists(st.integers(0, 2), min_size=self.n, max_size=self.n)))
        pair = st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0))
        return np.array(data.draw(st.lists(pair, min_size=self.n, max_size=self.n)), dtype=np.float32)

    @rule(data=st.data(), seed=SEED)
    def reset_some(self, data, seed):
        mask = np.array(data.draw(st.lists(st.booleans(), min_size=self.n, max_size=self.n)))
        if not mask.any():
            mask[0] = True
        _, info = self.venv.reset(seed=seed, options={"reset_mask": mask})
        for i in np.flatnonzero(mask):
            self.ledgers[i].start(float(info["entropy_bits"][i]))

    @rule(data=st.data())
    def step(self, data):
        _, rewards, terminated, truncated, info = self.venv.step(self._actions(data))
        ended = terminated | truncated
        for i in range(self.n):
            source = info["final_info"] if ended[i] else info
            slot = {
                k: (v[i].item() if isinstance(v[i], np.generic) else v[i])
                for k, v in source.items()
                if not k.startswith("_")
            }
            self.ledgers[i].add(float(rewards[i]), slot)
            assert info_violations(slot) == []
            if ended[i]:
                assert self.ledgers[i].finish(slot) == []
                self.ledgers[i].start(float(info["entropy_bits"][i]))

    @rule(kind=st.sampled_from(["shape", "range", "nan", "mask_none", "mask_shape", "seed_list"]))
    def refused_call(self, kind):
        before = self._snap()
        space = self.venv.single_action_space
        discrete = isinstance(space, gym.spaces.Discrete)
        with pytest.raises(REFUSED):
            if kind == "shape":
                self.venv.step(np.zeros(self.n + 1, dtype=np.int64) if discrete else np.zeros((self.n, 3)))
            elif kind == "range":
                self.venv.step(np.full(self.n, 3) if discrete else np.full((self.n, 2), 1.5))
            elif kind == "nan":
                self.venv.step(np.full(self.n, 0.5) if discrete else np.full((self.n, 2), math.nan))
            elif kind == "mask_none":
                self.venv.reset(options={"reset_mask": np.zeros(self.n, dtype=bool)})
            elif kind == "mask_shape":
                self.venv.reset(options={"reset_mask": np.ones(self.n + 1, dtype=bool)})
            else:
                self.venv.reset(seed=[0] * (self.n + 1))
        assert same(before, self._snap())

    @rule()
    def render(self):
        before = self._snap()
        assert self.venv.render().dtype == np.uint8
        assert same(before, self._snap())

    @rule(how=st.sampled_from(["pickle", "deepcopy"]), data=st.data())
    def copy_steps_as_the_original(self, how, data):
        twin = pickle.loads(pickle.dumps(self.venv)) if how == "pickle" else copy.deepcopy(self.venv)
        actions = self._actions(data)
        a, b = self.venv.step(actions.copy()), twin.step(actions.copy())
        for key in ("map", "pose"):
            assert np.array_equal(a[0][key], b[0][key])
        for x, y in zip(a[1:4], b[1:4]):
            assert np.array_equal(x, y)
        # The copy carries on; its episodes' ledgers are the original's.
        self.venv.close()
        self.venv = twin
        _, rewards, terminated, truncated, info = b
        ended = terminated | truncated
        for i in range(self.n):
            source = info["final_info"] if ended[i] else info
            self.ledgers[i].add(float(rewards[i]), {k: source[k][i] for k in ("entropy_removed_bits",)})
            if ended[i]:
                self.ledgers[i].finish({k: source[k][i] for k in ("collisions", "entropy_bits")})
                self.ledgers[i].start(float(info["entropy_bits"][i]))

    @invariant()
    def invariants_of_the_soak(self):
        if not hasattr(self, "venv"):
            return
        st_ = self.venv.state
        assert batch_violations(st_, self.cfg.robot_radius_m) == []
        for i in range(self.n):
            assert running_sum_violations(st_, i, self.cfg.free_threshold) == []

    def teardown(self):
        if hasattr(self, "venv"):
            self.venv.close()


VectorEnvMachine.TestCase.settings = fuzz_settings(max_examples=8, stateful_step_count=25)
TestVectorEnvFuzz = VectorEnvMachine.TestCase


@pytest.mark.parametrize(("index", "error"), [(99, ValueError), (-1, ValueError), ("0", TypeError), (True, TypeError)])
def test_a_bad_map_index_is_refused_and_names_the_option(index, error):
    env = gym.make("exactmap/ExploreFolder-v0", map_dir=map_folder())
    env.reset(seed=0)
    with pytest.raises(error, match="map_index"):
        env.reset(options={"map_index": index})
