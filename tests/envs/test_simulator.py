"""envs.core.Simulator: both envs are shells over it; its per-slot views agree between them, the
kernel's arguments are filled by name, and the single env keeps gymnasium's np_random contract."""

from __future__ import annotations

import copy
import inspect
import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils import seeding

import envs
from envs import ActiveMappingEnv, ActiveMappingVectorEnv, EnvConfig
from envs.core import (
    SLOT_ATTRS,
    BeliefArrays,
    EpisodeState,
    ScratchArrays,
    Simulator,
    SlotArrays,
    SlotView,
    StepOutputs,
    decode_actions,
    run_step,
)
from ism import OccupancyGrid
from ism.batch import scan_slot
from ism.scratch import SCRATCH_ORDER

N = 3


def same_value(a, b) -> bool:
    """Equal as per-slot values: arrays, maps and regions by content, NaN equal to NaN."""
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same_value(a[k], b[k]) for k in a)
    if isinstance(a, np.ndarray):
        return np.array_equal(a, b, equal_nan=True)
    if isinstance(a, OccupancyGrid):
        return np.array_equal(a.prob, b.prob) and (a.p_min, a.p_max) == (b.p_min, b.p_max)
    if isinstance(a, envs.GridMap):
        return a.name == b.name and np.array_equal(a.occupied, b.occupied)
    if isinstance(a, envs.ReachableRegion):
        return np.array_equal(a.region, b.region) and np.array_equal(a.free, b.free)
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_every_per_slot_value_of_a_batch_slot_equals_the_single_envs_across_autoresets():
    settings = {"max_steps": 9, "render_mode": "rgb_array"}
    venv = ActiveMappingVectorEnv(N, **settings)
    singles = [ActiveMappingEnv(**settings) for _ in range(N)]
    venv.reset(seed=21)
    for i, env in enumerate(singles):
        env.reset(seed=21 + i)
    rng = np.random.default_rng(0)
    for t in range(25):  # past two autoresets of every slot
        actions = rng.integers(0, 3, size=N)
        _, _, terminated, truncated, _ = venv.step(actions)
        for i, env in enumerate(singles):
            env.step(int(actions[i]))
            if terminated[i] or truncated[i]:
                env.reset()
        for name in SLOT_ATTRS:
            values = venv.get_attr(name)
            for i, env in enumerate(singles):
                assert same_value(values[i], getattr(env, name)), (t, name, i)


def test_a_view_reads_its_own_slot_and_refuses_before_the_first_episode():
    sim = Simulator(EnvConfig(), 2)
    view = SlotView(sim, 1)
    assert view.grid is None
    with pytest.raises(RuntimeError, match="reset"):
        view.pose  # noqa: B018
    sim.reset_slots([1], [None, 4], {})
    single = ActiveMappingEnv()
    single.reset(seed=4)
    assert view.pose == single.pose and view.steps == 0 and view.info == single.info
    assert np.shares_memory(view.observed, sim.state.observed) and np.shares_memory(view.grid.prob, sim.grids.prob)
    with pytest.raises(RuntimeError, match="reset"):
        SlotView(sim, 0).pose  # noqa: B018  (slot 0 was not reset)
    with pytest.raises(ValueError, match=r"slot must lie in \[0, 1\]"):
        SlotView(sim, 2)


def test_the_simulator_checks_its_arguments_naming_them():
    with pytest.raises(TypeError, match="config must be an envs.EnvConfig"):
        Simulator({"max_steps": 5}, 1)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="n must be a positive integer"):
        Simulator(EnvConfig(), 0)
    with pytest.raises(TypeError, match="n must be a positive integer"):
        Simulator(EnvConfig(), 1.0)  # type: ignore[arg-type]
    sim = Simulator(EnvConfig(), 2)
    for slots, seeds, match in (([], [None, None], "slots"), ([2], [None, None], "slots"), ([0, 0], [1, 2], "slots")):
        with pytest.raises(ValueError, match=match):
            sim.reset_slots(slots, seeds, {})
    with pytest.raises(ValueError, match="seeds must hold one seed"):
        sim.reset_slots([0], [1], {})
    sim.reset_slots([0, 1], [1, 2], {})
    before = sim.state.copy()
    for distance, turn, mode, match in (
        (np.zeros(1), np.zeros(2), None, "distance_m"),
        (np.zeros(2), np.zeros(2, dtype=np.float32), None, "turn_rad"),
        (np.zeros(2), np.zeros(2), np.ones(2), "mode"),
        ([0.0, 0.0], np.zeros(2), None, "distance_m"),
    ):
        with pytest.raises(TypeError, match=f"{match} must be a"):
            run_step(sim, distance, turn, mode)  # type: ignore[arg-type]
    assert np.array_equal(sim.state.pose, before.pose) and np.array_equal(sim.state.steps, before.steps)


def test_a_simulator_steps_alone_as_the_vector_env_steps_it():
    sim = Simulator(EnvConfig(max_steps=50), 2)
    sim.reset_slots(np.arange(2), [8, 9], {})
    venv = ActiveMappingVectorEnv(2, max_steps=50)
    venv.reset(seed=8)
    rng = np.random.default_rng(1)
    for _ in range(6):
        actions = rng.integers(0, 3, size=2)
        run_step(sim, *decode_actions(sim.config, actions, 2))
        obs, *_ = venv.step(actions)
        for key, value in sim.observations().items():
            assert np.array_equal(value, obs[key]), key
    assert sim.infos()["steps"].tolist() == [6, 6]
    assert not np.shares_memory(sim.observations()["map"], sim.state.obs_map)


def test_the_kernel_arguments_are_filled_by_name():
    env = ActiveMappingEnv()
    env.reset(seed=0)
    sim = env.sim
    state, beliefs, scratch, out = sim.work.kernel_args(sim.state, sim.config.ism)
    for name, array in SlotArrays(*state)._asdict().items():
        assert array is getattr(sim.state, name), name
    for name, array in ScratchArrays(*scratch)._asdict().items():
        assert array is getattr(sim.work, name), name
    for name, array in StepOutputs(*out)._asdict().items():
        assert array is getattr(sim.work, name), name
    named = BeliefArrays(*beliefs)
    assert np.shares_memory(named.prob, sim.grids.prob) and named.p_min is sim.grids.p_min
    # The scratch keeps the names of scan_slot's arguments, in its order (GridBatch.scratch's).
    params = list(inspect.signature(scan_slot.py_func).parameters)
    assert params[-len(BeliefArrays._fields) + 3 :] == list(BeliefArrays._fields[3:])
    assert BeliefArrays._fields[4:] == SCRATCH_ORDER
    assert set(SlotArrays._fields) <= {f for f in EpisodeState.__dataclass_fields__}


def test_the_single_env_keeps_gymnasiums_np_random():
    assert "np_random" not in vars(ActiveMappingEnv) and "np_random_seed" not in vars(ActiveMappingEnv)
    assert ActiveMappingEnv.np_random is gym.Env.np_random  # gymnasium's own property
    env = ActiveMappingEnv()
    env.reset(seed=12)
    assert isinstance(env.np_random, np.random.Generator) and env.np_random_seed == 12
    assert env.np_random is env.sim.generators[0]
    # reset(seed) reseeds as gymnasium does: the episode's draws come from seeding.np_random(seed)
    expected, _ = seeding.np_random(12)
    other = ActiveMappingEnv()
    other.np_random = expected
    other.reset()
    assert np.array_equal(other.grid.prob, env.grid.prob) and other.pose == env.pose
    assert other.np_random_seed == -1 and other.np_random is expected  # set directly: seed unknown
    env.step(0)
    state = env.np_random.bit_generator.state
    env.reset(seed=12)
    assert env.np_random_seed == 12 and env.np_random.bit_generator.state != state
    again = ActiveMappingEnv()
    again.reset(seed=12)
    assert env.np_random.bit_generator.state == again.np_random.bit_generator.state


def test_np_random_before_any_reset_is_made_once_and_used_by_the_first_reset():
    env = ActiveMappingEnv()
    gen = env.np_random
    seed = env.np_random_seed
    assert isinstance(gen, np.random.Generator) and isinstance(seed, int) and seed >= 0
    twin = ActiveMappingEnv()
    twin.reset(seed=seed)
    env.reset()
    assert env.np_random is gen and env.np_random_seed == seed
    assert env.pose == twin.pose and np.array_equal(env.grid.prob, twin.grid.prob)


def test_a_refused_reset_keeps_the_generator_object_and_its_state():
    env = ActiveMappingEnv()
    env.reset(seed=3)
    env.step(0)
    gen = env.np_random
    state = gen.bit_generator.state
    for seed, options in ((5, {"start_pose": (0.05, 0.05, 0.0)}), ("5", None), (None, {"map_index": 0})):
        with pytest.raises((ValueError, gym.error.Error)):
            env.reset(seed=seed, options=options)
        assert env.np_random is gen and gen.bit_generator.state == state and env.np_random_seed == 3


def test_a_slot_of_the_batch_holds_the_stream_of_the_single_env_it_stands_for():
    venv = ActiveMappingVectorEnv(2)
    single = ActiveMappingEnv()
    venv.reset(seed=30)
    single.reset(seed=31)
    for _ in range(5):
        venv.step(np.array([0, 1]))
        single.step(1)
    assert venv.sim.generator(1).bit_generator.state == single.np_random.bit_generator.state
    assert venv.sim.seeds == [30, 31] and single.np_random_seed == 31


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_copies_have_their_own_belief_views(how):
    env = ActiveMappingEnv()
    env.reset(seed=2)
    twin = pickle.loads(pickle.dumps(env)) if how == "pickle" else copy.deepcopy(env)
    assert np.shares_memory(twin.grid.prob, twin.state.grids.prob)
    assert not np.shares_memory(twin.grid.prob, env.grid.prob)
    assert twin.np_random is twin.sim.generators[0] and twin.np_random_seed == 2
    twin.step(0)
    assert twin.steps == 1 and env.steps == 0


def test_the_vector_env_gives_copies_of_per_slot_arrays_and_shares_the_settings():
    venv = ActiveMappingVectorEnv(2)
    venv.reset(seed=0)
    observed = venv.get_attr("observed")
    assert observed[0].shape == venv.map_shape and not np.shares_memory(observed[0], venv.state.observed)
    assert venv.get_attr("folder") == (None, None) and venv.get_attr("config")[0] is venv.sim.config
    with pytest.raises(ValueError, match="cannot be set"):
        venv.set_attr("sim", None)
