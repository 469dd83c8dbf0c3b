"""An SB3 ``VecEnv`` whose envs live in Ray actors: SB3's training on env workers of many machines.

SB3 has no multi-machine path; its maintainers point to a custom ``VecEnv`` (SB3 issue #1345).
:class:`RayVecEnv` is that ``VecEnv``: ``n_actors`` Ray actors (one CPU each, spread over the
nodes), each holding ``envs_per_actor`` envs as one native batch (``gymnasium.make_vec``, cropped
by :class:`envs.EgocentricCropVector`) behind :class:`agents.SB3VecEnvAdapter`, the same stack as
the local ``vec="native"`` path of :func:`agents.make_training_vec_env`. A step sends each actor its
slice of the actions at once, so the actors step concurrently, and gathers their results in actor
order. Env ``i`` (actor ``i // envs_per_actor``) is seeded with ``seed + i``, as in the local
batch, so the rollouts equal the local ones (observations, rewards, dones, infos).

**The direct link.** A Ray actor call costs about 1 ms of Ray's own work (measured here: 2.4 ms for
a step of two actors that do nothing, Ray's documentation says "~1 ms per task launch"), as long
as a batch of 4 envs takes to step. So Ray places and starts the actors, and each actor then opens a
TCP connection of its own to the learning process (:meth:`_EnvActor.listen`, :meth:`_EnvActor.serve`)
that carries every command after that: 0.4 ms for the same two-actor round trip. The connection is
made from the learning process to the actor's node address and opened with a random 32-byte token
that only Ray's authenticated calls carried; the messages are cloudpickled. Ray's compiled graphs
(its own low-latency path) were measured too: their actors spin at 100 % CPU while they wait, which
starves the learner on a machine whose cores it shares. Where the learning process cannot reach
an actor's node within :data:`CONNECT_TIMEOUT_S` (a Ray Client driver outside the cluster, a
firewall), that actor's commands go through Ray actor calls instead: the same results, slower.

What travels: the env id and settings once per actor; per step, the actions down and each env's
observation, reward, done and info up (docs: training.md, On Ray actors).
"""

from __future__ import annotations

import hmac
import pickle
import secrets
import socket
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from agents.common.raycluster import connect_ray, disconnect_ray, import_ray
from agents.common.threads import limit_threads
from agents.rl.crop import CROP_KWARGS
from agents.rl.vec_env import SB3VecEnvAdapter, _copy_obs
from ism._checks import check_positive_int

__all__ = ["CONNECT_TIMEOUT_S", "SPIN_S", "RayVecEnv"]

#: Seconds to reach an actor's direct link (and for the actor to be reached) before its commands
#: go through Ray actor calls instead.
CONNECT_TIMEOUT_S = 10.0

#: Seconds an actor polls its link after each reply before it blocks on it. The learner's policy
#: step between two env steps takes about a millisecond here; an actor that blocked through it
#: woke 0.3 ms late and stepped 20-40 % slower (caches and an idle CPU gone cold), while one that
#: polled took the next command at once (PPO 10-27 % faster in fresh processes here). Native
#: numba's OpenMP workers spin after each step the same way. Ray's workers run at nice 15, so a
#: polling actor yields its CPU to the learner.
SPIN_S = 0.002

_TOKEN_BYTES = 32


def _link(sock: socket.socket) -> Connection:
    """A blocking, unbuffered message connection over a connected TCP socket."""
    sock.settimeout(None)
    # Without it a step's reply (header and body written apart) can wait for a delayed ACK.
    sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    return Connection(sock.detach())


def _send(conn: Connection, message: Any) -> None:
    """``message`` pickled, by cloudpickle (as Ray pickles) when plain pickle cannot: a lambda or a
    local class travels too, while a step's arrays and dicts take plain pickle's faster path."""
    try:
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, AttributeError, TypeError):
        import ray.cloudpickle

        data = ray.cloudpickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    conn.send_bytes(data)


def _receive(conn: Connection) -> Any:
    return pickle.loads(conn.recv_bytes())


class _EnvActor:
    """The body of one actor: a cropped native batch behind the SB3 adapter."""

    def __init__(self, env_id: str, num_envs: int, env_kwargs: dict[str, Any], crop_kwargs: dict[str, Any]) -> None:
        import envs  # noqa: F401  (registers the ids in the actor's process)
        from envs import EgocentricCropVector

        limit_threads(1)  # one CPU per actor: numba steps the batch on it, torch is not used here
        batch = gym.make_vec(env_id, num_envs=num_envs, **env_kwargs)
        self.venv = SB3VecEnvAdapter(EgocentricCropVector(batch, **crop_kwargs))
        self._server: socket.socket | None = None

    def handle(self, command: str, *args: Any) -> Any:
        """Run one command of the learning process: ``spaces``, ``reset``, ``step`` or ``call``."""
        if command not in ("spaces", "reset", "step", "call"):
            raise ValueError(f"command must be one of spaces, reset, step, call, got {command!r}")
        return getattr(self, command)(*args)

    def spaces(self) -> tuple[gym.Space, gym.Space, dict[str, Any]]:
        return self.venv.observation_space, self.venv.action_space, self.venv.metadata

    def reset(self, seeds: list[int | None], options: list[dict[str, Any]]) -> tuple[Any, list[dict[str, Any]]]:
        self.venv._seeds = list(seeds)  # what VecEnv.seed() stores, one per env: used once by reset()
        self.venv.set_options(options)
        obs = self.venv.reset()
        return obs, self.venv.reset_infos

    def step(self, actions: np.ndarray) -> tuple[Any, np.ndarray, np.ndarray, list[dict], list[dict]]:
        obs, rewards, dones, infos = self.venv.step(actions)
        return obs, rewards, dones, infos, self.venv.reset_infos

    def call(self, method: str, args: tuple[Any, ...], kwargs: dict[str, Any]) -> Any:
        return getattr(self.venv, method)(*args, **kwargs)

    # ------------------------------------------------------------- the direct link
    def listen(self, timeout_s: float) -> tuple[str, int]:
        """Open a port on this node's address for :meth:`serve`, which waits ``timeout_s`` for the
        learning process there; return ``(host, port)``."""
        import ray

        self._server = socket.create_server((ray.util.get_node_ip_address(), 0))
        self._server.settimeout(timeout_s)
        return self._server.getsockname()[:2]

    def serve(self, token: bytes, spin_s: float = 0.0) -> bool:
        """Take the learning process's connection and run its commands until it closes the link.

        After each reply it polls the link for ``spin_s`` seconds before it blocks (:data:`SPIN_S`).
        Returns False at once when nobody connected in time (:meth:`listen`) or the first
        message was not ``token`` (the actor then takes Ray calls), True when the link closes.
        """

        server, self._server = self._server, None
        if server is None:
            raise RuntimeError("call listen() before serve()")
        try:
            with server:
                sock, _ = server.accept()
        except TimeoutError:
            return False
        with _link(sock) as conn:
            try:
                if not hmac.compare_digest(conn.recv_bytes(_TOKEN_BYTES + 1), token):
                    return False
            except (EOFError, OSError):  # closed, or longer than a token
                return False
            limit_threads(1)  # numba's thread count is per thread: this one may be new
            while True:
                if spin_s > 0:
                    deadline = time.perf_counter() + spin_s
                    while not conn.poll(0) and time.perf_counter() < deadline:
                        pass
                try:
                    command, args = _receive(conn)
                except (EOFError, OSError):
                    return True
                try:
                    reply = (True, self.handle(command, *args))
                except Exception as err:  # noqa: BLE001  (raised in the learning process, as a Ray call would)
                    reply = (False, err)
                try:
                    _send(conn, reply)  # pickled whole before a byte is written
                except Exception as failure:  # noqa: BLE001  (a reply that does not pickle: said, not lost)
                    _send(conn, (False, RuntimeError(f"the reply to {command!r} cannot be pickled: {failure!r}")))


class _DirectLink:
    """Commands to one actor over its direct link (module docstring)."""

    def __init__(self, conn: Connection, index: int) -> None:
        self.conn, self.index = conn, index

    def send(self, command: str, *args: Any) -> None:
        try:
            _send(self.conn, (command, args))
        except OSError as err:
            raise RuntimeError(f"RayVecEnv's actor {self.index} is gone: {err}") from err

    def receive(self) -> Any:
        try:
            ok, value = _receive(self.conn)
        except (EOFError, OSError) as err:
            raise RuntimeError(f"RayVecEnv's actor {self.index} is gone: {err!r}") from err
        if not ok:
            raise value
        return value

    def close(self) -> None:
        self.conn.close()


class _RayLink:
    """Commands to one actor as Ray actor calls (where its direct link cannot be reached)."""

    def __init__(self, ray: Any, actor: Any) -> None:
        self.ray, self.actor, self.ref = ray, actor, None

    def send(self, command: str, *args: Any) -> None:
        self.ref = self.actor.handle.remote(command, *args)

    def receive(self) -> Any:
        ref, self.ref = self.ref, None
        return self.ray.get(ref)

    def close(self) -> None:
        self.ref = None


def _gather(links: Sequence[_DirectLink | _RayLink]) -> list[Any]:
    """Every link's reply, in order; the first error is raised once all replies are read (a direct
    link left with an unread reply would hand it to the next command)."""
    replies, error = [], None
    for link in links:
        try:
            replies.append(link.receive())
        except Exception as err:  # noqa: BLE001  (re-raised below, after the other replies)
            error = error or err
            replies.append(None)
    if error is not None:
        raise error
    return replies


def _concat(parts: list[Any]) -> Any:
    """The actors' batched observations as one writable batch (arrays, or dicts / tuples of them)."""
    if len(parts) == 1:
        return _copy_obs(parts[0])  # writable (Ray and unpickled bytes give read-only arrays)
    if isinstance(parts[0], dict):
        return {key: np.concatenate([p[key] for p in parts]) for key in parts[0]}
    if isinstance(parts[0], tuple):
        return tuple(np.concatenate([p[k] for p in parts]) for k in range(len(parts[0])))
    return np.concatenate(parts)


class RayVecEnv(VecEnv):
    """``n_actors * envs_per_actor`` cropped envs in Ray actors, as one SB3 ``VecEnv`` (module docstring).

    It uses this process's Ray connection, or makes one (``address``: see
    :func:`agents.common.raycluster.connect_ray`) and closes it in :meth:`close`.

    :param env_id: a registered ``exactmap/`` id.
    :param n_actors: Ray actors, one CPU each, >= 1.
    :param envs_per_actor: envs in each actor's batch, >= 1.
    :param seed: env ``i`` is reset with ``seed + i`` at the first reset.
    :param env_kwargs: settings for ``gymnasium.make_vec``; map files must be at the same path on every node.
    :param crop_kwargs: the crop (:data:`agents.rl.crop.CROP_KWARGS` by default).
    :param address: None: a local Ray instance of ``n_actors`` CPUs; ``"auto"`` / ``"ray://..."``: a cluster.
    :param direct: give each actor a direct link (module docstring); False: Ray actor calls only.
    :param spin_s: seconds an actor polls its direct link after each reply before it blocks (:data:`SPIN_S`).
    """

    def __init__(
        self,
        env_id: str,
        n_actors: int,
        envs_per_actor: int,
        seed: int | None = 0,
        env_kwargs: dict[str, Any] | None = None,
        crop_kwargs: dict[str, Any] | None = None,
        address: str | None = None,
        direct: bool = True,
        spin_s: float = SPIN_S,
    ) -> None:
        check_positive_int(n_actors, "n_actors")
        check_positive_int(envs_per_actor, "envs_per_actor")
        if not isinstance(spin_s, (int, float)) or isinstance(spin_s, bool) or not 0 <= spin_s < 1:
            raise ValueError(f"spin_s must be a number of seconds in [0, 1), got {spin_s!r}")
        gym.spec(env_id)  # an unknown id fails here, not inside an actor
        self._ray = import_ray("RayVecEnv (--backend ray)")
        self._owns_ray = connect_ray(address, n_actors, "RayVecEnv (--backend ray)")
        self.envs_per_actor = envs_per_actor
        self.spin_s = float(spin_s)
        crop = dict(CROP_KWARGS if crop_kwargs is None else crop_kwargs)
        actor_class = self._ray.remote(num_cpus=1)(_EnvActor).options(scheduling_strategy="SPREAD")
        self.actors = [
            actor_class.remote(env_id, envs_per_actor, dict(env_kwargs or {}), crop) for _ in range(n_actors)
        ]
        self._links: list[_DirectLink | _RayLink] = [_RayLink(self._ray, actor) for actor in self.actors]
        self._stepping = False
        try:
            if direct:
                self._open_direct_links()
            self._links[0].send("spaces")
            obs_space, action_space, metadata = _gather(self._links[:1])[0]
        except Exception:
            self.close()
            raise
        super().__init__(n_actors * envs_per_actor, obs_space, action_space)  # asks the actors for render_mode
        self.metadata = metadata
        if seed is not None:
            self.seed(seed)

    @property
    def direct_links(self) -> int:
        """How many actors take their commands over a direct link (the others: Ray actor calls)."""
        return sum(isinstance(link, _DirectLink) for link in self._links)

    def _open_direct_links(self) -> None:
        """Reach each actor's port; an actor that cannot be reached keeps Ray calls (module docstring)."""
        addresses = self._ray.get([actor.listen.remote(CONNECT_TIMEOUT_S) for actor in self.actors])
        token = secrets.token_bytes(_TOKEN_BYTES)
        served = [actor.serve.remote(token, self.spin_s) for actor in self.actors]
        unreachable: set[str] = set()  # a node that dropped one connection is not tried again
        for k, (host, port) in enumerate(addresses):
            conn = None
            try:
                if host in unreachable:
                    raise TimeoutError(host)
                try:
                    sock = socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S)
                except TimeoutError:
                    unreachable.add(host)
                    raise
                conn = _link(sock)
                conn.send_bytes(token)
                _send(conn, ("spaces", ()))  # the link is up once the actor answers on it
                if not conn.poll(CONNECT_TIMEOUT_S):
                    raise TimeoutError(f"actor {k} did not answer on its link")
                _receive(conn)
            except (OSError, EOFError):
                if conn is not None:
                    conn.close()
                self._ray.get(served[k])  # its serve() has returned (timed out, or the link closed): Ray calls reach it
                continue
            self._links[k] = _DirectLink(conn, k)

    # ---------------------------------------------------------------- reset and step
    def _slices(self) -> list[slice]:
        b = self.envs_per_actor
        return [slice(k * b, (k + 1) * b) for k in range(len(self.actors))]

    def reset(self) -> VecEnvObs:
        """Reset every env with the stored seeds and options (used once, as SB3's ``VecEnv``)."""
        if self._stepping:  # a pending step_async is cancelled, as VecEnv.reset documents: its replies are read
            self._stepping = False
            _gather(self._links)
        for link, part in zip(self._links, self._slices()):
            link.send("reset", self._seeds[part], self._options[part])
        results = _gather(self._links)
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return _concat([obs for obs, _ in results])

    def step_async(self, actions: np.ndarray) -> None:
        """Send each actor its slice of the actions; the actors step at once."""
        actions = np.asarray(actions)
        if len(actions) != self.num_envs:
            raise ValueError(f"actions must hold one action per env ({self.num_envs}), got shape {actions.shape}")
        if self._stepping:
            raise RuntimeError("step_async(actions) was called twice without step_wait()")
        for link, part in zip(self._links, self._slices()):
            link.send("step", actions[part])
        self._stepping = True

    def step_wait(self) -> VecEnvStepReturn:
        """Gather the actors' steps: ``(obs, rewards float32, dones bool, infos)`` in env order."""
        if not self._stepping:
            raise RuntimeError("call step_async(actions) before step_wait()")
        self._stepping = False
        obs, rewards, dones, infos, reset_infos = zip(*_gather(self._links))
        self.reset_infos = [info for part in reset_infos for info in part]
        step_infos: list[dict] = [info for part in infos for info in part]
        for info in step_infos:
            if "terminal_observation" in info:  # writable, as SB3 expects (received arrays are read-only)
                info["terminal_observation"] = _copy_obs(info["terminal_observation"])
        return _concat(list(obs)), np.concatenate(rewards), np.concatenate(dones), step_infos

    def close(self) -> None:
        """Stop the actors (and the Ray connection this env made)."""
        for link in getattr(self, "_links", []):
            link.close()
        self._links = []
        if getattr(self, "actors", None):
            for actor in self.actors:
                self._ray.kill(actor)
            self.actors = []
        if getattr(self, "_owns_ray", False):
            disconnect_ray()
            self._owns_ray = False

    # ------------------------------------------------------------- per-env calls
    def _by_actor(self, indices: VecEnvIndices) -> list[tuple[int, list[int]]]:
        """``(actor, its local indices)`` for the chosen envs, in the order given."""
        chosen = [int(i) for i in self._get_indices(indices)]
        bad = [i for i in chosen if not 0 <= i < self.num_envs]
        if bad:
            raise ValueError(f"indices must lie in [0, {self.num_envs}), got {bad}")
        groups: list[tuple[int, list[int]]] = []
        for i in chosen:
            k, local = divmod(i, self.envs_per_actor)
            if groups and groups[-1][0] == k:
                groups[-1][1].append(local)
            else:
                groups.append((k, [local]))
        return groups

    def _call(self, method: str, indices: VecEnvIndices, *args: Any, **kwargs: Any) -> list[Any]:
        """``method`` of each chosen actor's adapter on its chosen envs, one actor after another
        (an actor may come twice, for indices given out of order): each actor's result."""
        if self._stepping:
            raise RuntimeError(f"{method}() between step_async() and step_wait()")
        values = []
        for k, local in self._by_actor(indices):
            self._links[k].send("call", method, args, {**kwargs, "indices": local})
            values.append(_gather(self._links[k : k + 1])[0])
        return values

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """``attr_name`` of each chosen env (see :meth:`agents.SB3VecEnvAdapter.get_attr`)."""
        return [value for part in self._call("get_attr", indices, attr_name) for value in part]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` in each chosen env (each actor's batch: all of its envs at once)."""
        self._call("set_attr", indices, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call ``method_name`` in each chosen env; the results in env order."""
        parts = self._call("env_method", indices, method_name, *method_args, **method_kwargs)
        return [value for part in parts for value in part]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """False for every env, as for any batched env (:meth:`agents.SB3VecEnvAdapter.env_is_wrapped`)."""
        return [value for part in self._call("env_is_wrapped", indices, wrapper_class) for value in part]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """Each actor's frames, in env order."""
        for link in self._links:
            link.send("call", "get_images", (), {})
        return [frame for frames in _gather(self._links) for frame in frames]
