"""A native Gymnasium vector env of ``granflow/Chute-v1``: N scenes stepped in one numba call.

``gym.make_vec("granflow/Chute-v1", num_envs=N, vectorization_mode="vector_entry_point",
**env_kwargs)`` returns a :class:`ChuteVectorEnv`. It holds N :class:`~granflow_env.chute.ChuteEnv`
(each with its own scene: with ``randomize`` every sub-env draws its own inlet, friction and
obstacle offsets at each reset, so the scenes of one batch differ) and advances all their
continuum solvers together per control step with :class:`solvers.continuum.batch.SolverBatch`
(one call into numba, threads over scenes), and reads every scene's observation fields and
diagnostics (the rewards' and ``info["diagnostics"]``) in a second one
(:meth:`~solvers.continuum.batch.SolverBatch.readings`). With a built-in reward (a name of
:data:`~granflow_env.rewards.CHUTE_REWARDS`) and no ``report_timing``, the step's
observations (:meth:`~granflow_env.observations.ObservationAdapter.batch`), rewards (the
reward on a :class:`~granflow_env.rewards.StepOutcomes`), truncation and infos are then
computed for all sub-envs at once in array code, the same functions a single env applies to
its batch of one; per sub-env only its step count and resets remain (a sub-env keeps the
step's readings as the batch's arrays and builds its Observation only when its own code
reads it; a reset keeps its solver when the scene has the same layout,
:meth:`~solvers.base.Solver.rescene`). A callable reward, ``report_timing``, a failed
step or a non-finite observation take the sub-env's own ``_end_step`` instead; the DEM's
sub-envs are stepped one after the other (a loop over the sub-envs, no batching). Either way
sub-env i's trajectory is bit for bit that of ``gym.make(id, **env_kwargs)`` reset with
``seed + i``.

Conventions (those of Gymnasium's ``SyncVectorEnv``): single and batched spaces,
``metadata["autoreset_mode"]`` (``AutoresetMode.NEXT_STEP``, the default: the step after an
episode ends resets that sub-env and returns its first observation with reward 0;
``autoreset_mode="same_step"`` resets within the ending step, the last observation and info in
``info["final_obs"]`` and ``info["final_info"]``), ``info`` with ``_key`` masks,
``reset(seed=s)`` seeding sub-env i with s + i, ``options={"reset_mask": mask}`` resetting a
subset. ``max_episode_steps`` (default: the registration's) truncates like ``TimeLimit``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from functools import partial
from typing import TYPE_CHECKING, Any, cast

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, create_empty_array

from solvers import estimate_cost
from solvers.continuum.batch import DIAGNOSTIC_NAMES, SolverBatch
from solvers.scene import MAX_OBS_CELLS

from .chute import ChuteEnv
from .rewards import StepOutcomes

if TYPE_CHECKING:
    from solvers import Observation, Solver
    from solvers.continuum.solver import ContinuumSolver

__all__ = ["ChuteVectorEnv", "batched_infos", "merged_infos", "rows_infos"]

MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP,
         AutoresetMode.NEXT_STEP.value: AutoresetMode.NEXT_STEP,
         AutoresetMode.SAME_STEP.value: AutoresetMode.SAME_STEP}
"""Names of the supported autoreset modes."""
V_PA = DIAGNOSTIC_NAMES.index("V_pa")
"""Column of the mean particle speed V_pa (m/s) in the diagnostics table."""




def checked_vector_arguments(num_envs, autoreset_mode: AutoresetMode | str) -> AutoresetMode:
    """The autoreset mode a native vector env was asked for (an AutoresetMode or its
    value), after checking it and ``num_envs`` (an integer >= 1); ValueError otherwise."""
    if not (isinstance(num_envs, int | np.integer) and num_envs >= 1):
        raise ValueError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    mode = MODES.get(autoreset_mode) if isinstance(autoreset_mode, str) else autoreset_mode
    if mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
        raise ValueError(f"autoreset_mode must be AutoresetMode.NEXT_STEP or SAME_STEP (or "
                         f"'next_step', 'same_step'), got {autoreset_mode!r}")
    return mode

def sub_env_seeds(seed: int | Sequence[int | None] | None, num_envs: int) -> list[int | None]:
    """Each sub-env's reset seed: seed + i for an int (Gymnasium's convention), the given
    list for a sequence of ``num_envs`` seeds, None for all when ``seed`` is None."""
    if seed is None or isinstance(seed, int | np.integer):
        return [None if seed is None else int(seed) + i for i in range(num_envs)]
    seeds = list(seed)
    if len(seeds) != num_envs:
        raise ValueError(f"seed must be None, an int or {num_envs} seeds, got {seed!r}")
    return seeds

def batched_infos(entries: Sequence[tuple[int, Mapping[str, Any]]], num_envs: int) -> dict[str, Any]:
    """The vector info of sub-env infos: what Gymnasium's ``VectorEnv._add_info`` builds when
    given every ``(sub-env index, info)`` of ``entries`` in turn (arrays of ``num_envs`` typed
    by a key's first value, nested dicts batched alike, ``final_obs`` an object array, a
    ``_key`` mask per key, a later entry of a sub-env overwriting an earlier one), built in
    one pass per key instead of one call per sub-env."""
    grouped: dict[str, list[tuple[int, Any]]] = {}
    for i, info in entries:
        for key, value in info.items():
            grouped.setdefault(key, []).append((i, value))
    infos: dict[str, Any] = {}
    for key, pairs in grouped.items():
        first = pairs[0][1]
        if key != "final_obs" and isinstance(first, dict):
            infos[key] = batched_infos(pairs, num_envs)
        else:
            if key == "final_obs" or not (type(first) in (int, float, bool)
                                          or isinstance(first, np.number | np.ndarray)):
                array = np.full(num_envs, fill_value=None, dtype=object)
            elif isinstance(first, np.ndarray):
                array = np.zeros((num_envs, *first.shape), dtype=first.dtype)
            else:
                array = np.zeros(num_envs, dtype=type(first))
            for i, value in pairs:
                array[i] = value
            infos[key] = array
        mask = np.zeros(num_envs, dtype=np.bool_)
        mask[[i for i, _ in pairs]] = True
        infos[f"_{key}"] = mask
    return infos


def rows_infos(rows: np.ndarray, columns: Mapping[str, Any], num_envs: int) -> dict[str, Any]:
    """The vector info (:func:`batched_infos`' form) of the sub-envs ``rows``, whose infos
    hold the same keys, from their values key by key: ``columns[key]`` is the values over
    ``rows``, or for a nested dict of floats (names, values (len(rows), len(names)), held:
    which of them each row's dict holds)."""
    infos: dict[str, Any] = {}
    if len(rows) == 0:
        return infos
    mask = np.zeros(num_envs, dtype=np.bool_)
    mask[rows] = True
    for key, column in columns.items():
        if isinstance(column, tuple):
            names, values, held = column
            full = np.zeros((len(names), num_envs))
            full[:, rows] = np.where(held, values, 0.0).T
            full_held = np.zeros((len(names), num_envs), dtype=np.bool_)
            full_held[:, rows] = held.T
            nested: dict[str, Any] = {}
            for j in np.flatnonzero(full_held.any(axis=1)).tolist():
                nested[names[j]], nested[f"_{names[j]}"] = full[j], full_held[j]
            infos[key] = nested
        else:
            infos[key] = np.zeros(num_envs, dtype=column.dtype)
            infos[key][rows] = column
        infos[f"_{key}"] = mask.copy()
    return infos


def merged_infos(infos: dict[str, Any], other: Mapping[str, Any]) -> dict[str, Any]:
    """``infos`` with the vector info ``other`` of other sub-envs (disjoint masks) added
    into it, as :func:`batched_infos` of both sets of entries would hold them."""
    for key in [key for key in other if f"_{key}" in other]:
        value, mask = other[key], other[f"_{key}"]
        if key not in infos:
            infos[key], infos[f"_{key}"] = value, mask
            continue
        if isinstance(value, Mapping):
            merged_infos(infos[key], value)
        else:
            infos[key][mask] = value[mask]
        infos[f"_{key}"] = infos[f"_{key}"] | mask
    return infos


def step_readings(solver: Solver, fields: np.ndarray, table: np.ndarray, k: int, t: float,
                   inlet: bool) -> tuple[Observation, dict[str, float]]:
    """Sub-env k's solver observation and diagnostics from a batch step's readings (the
    fields (N, 3, ny, nx), m and m/s, and the diagnostics table, :meth:`SolverBatch.readings`)
    at time ``t`` (s) with the inlet ``inlet``."""
    values = table[k].tolist()
    return (cast("ContinuumSolver", solver)._observation(fields[k], values[V_PA], t, inlet),
            dict(zip(DIAGNOSTIC_NAMES, values, strict=True)))


class ChuteVectorEnv(VectorEnv):
    """N ChuteEnv stepped together (see the module docstring); keywords: ChuteEnv's."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs: int, *, autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 max_episode_steps: int | None = None, **env_kwargs: Any):
        mode = checked_vector_arguments(num_envs, autoreset_mode)
        if max_episode_steps is not None and not (isinstance(max_episode_steps, int)
                                                  and max_episode_steps >= 1):
            raise ValueError(f"max_episode_steps must be an integer >= 1 or None, got "
                             f"{max_episode_steps!r}")
        if env_kwargs.get("render_mode") is not None:
            raise ValueError("ChuteVectorEnv renders nothing: render_mode must be None")
        first = ChuteEnv(**env_kwargs)
        self._check_memory(first, int(num_envs))
        self.envs = [first] + [ChuteEnv(**env_kwargs) for _ in range(int(num_envs) - 1)]
        self.num_envs = int(num_envs)
        self.autoreset_mode = mode
        self.metadata = {**self.metadata, "autoreset_mode": mode}
        self.max_episode_steps = max_episode_steps
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._obs: dict[str, np.ndarray] = cast(
            dict, create_empty_array(self.single_observation_space, self.num_envs))
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._batch = None
        if first.solver_kind == "continuum":
            self._batch = SolverBatch([cast("ContinuumSolver", env.solver) for env in self.envs])
        self._batched_end = (self._batch is not None and first.builtin_reward
                             and not first.report_timing)
        """Whether steps end in array code (:meth:`_finish_batched`)."""
        self._table = np.zeros((self.num_envs, len(DIAGNOSTIC_NAMES)))
        """Every sub-env's latest diagnostics (the batched rewards' previous ones)."""
        self._inlet_h0 = np.zeros(self.num_envs)
        self._mass_flow = np.zeros(self.num_envs)
        """Every episode scene's inlet thickness h0 (m) and mass flow while on (kg/s)."""
        self._closed = False

    @staticmethod
    def _check_memory(env: ChuteEnv, num_envs: int) -> None:
        """N times the scene's compute cells within the largest grid any path holds."""
        cells = estimate_cost(env.solver_kind, env.base_scene, env.config).cells
        if cells is not None and num_envs * cells > MAX_OBS_CELLS:
            raise ValueError(f"num_envs = {num_envs} scenes of {cells:.4g} cells each hold "
                             f"{num_envs * cells:.4g} cells, more than {MAX_OBS_CELLS:.0e}; "
                             f"num_envs must be at most {int(MAX_OBS_CELLS // cells)}")

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError("ChuteVectorEnv is closed (close() released its solvers): make a new one")

    def _put(self, i: int, observation: dict[str, np.ndarray]) -> None:
        for key, value in observation.items():
            self._obs[key][i] = value

    def _observations(self) -> dict[str, np.ndarray]:
        return {key: value.copy() for key, value in self._obs.items()}

    def _reset_one(self, i: int, seed: int | None = None, options: dict | None = None):
        env = self.envs[i]
        observation, info = env.reset(seed=seed, options=options)
        env._check_episode_limit(self.max_episode_steps)
        if self._batch is not None:
            self._batch.bind(i, cast("ContinuumSolver", env.solver))
            diagnostics = env._diagnostics
            self._table[i] = [diagnostics[name] for name in DIAGNOSTIC_NAMES]
            self._inlet_h0[i] = env.scene.inlet.h0
            self._mass_flow[i] = env.scene.mass_flow_rate()
        self._put(i, observation)
        return info

    def reset(self, *, seed: int | Sequence[int | None] | None = None,
              options: dict[str, Any] | None = None):
        """Reset the sub-envs (those of ``options["reset_mask"]``); sub-env i gets seed + i."""
        self._check_open()
        seeds = sub_env_seeds(seed, self.num_envs)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is not None:
            mask = np.asarray(mask)
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape "
                                 f"({self.num_envs},), got {mask!r}")
        entries = []
        for i in range(self.num_envs):
            if mask is None or mask[i]:
                entries.append((i, self._reset_one(i, seeds[i], options or None)))
                self._autoreset[i] = False
        return self._observations(), batched_infos(entries, self.num_envs)

    def step(self, actions):
        """One control step of every sub-env (a reset for those whose episode ended, in
        next-step mode). The continuum solvers advance in one batched call and, with a
        built-in reward and no ``report_timing``, every sub-env's observation, reward and info
        come from batched array code (:meth:`_finish_batched`); otherwise (a callable reward,
        ``report_timing``, the DEM) and for a failed step each sub-env's own ``_end_step``
        makes them."""
        self._check_open()
        actions = np.asarray(actions)
        n = self.num_envs
        if actions.shape != (n,):
            raise ValueError(f"actions must have shape ({n},), one 0/1 per sub-env, "
                             f"got {actions!r}")
        stepping = ~(self._autoreset & (self.autoreset_mode == AutoresetMode.NEXT_STEP))
        self._check_actions(actions, stepping)
        entries: list[tuple[int, Mapping[str, Any]]] = [
            (int(i), self._reset_one(int(i))) for i in np.flatnonzero(~stepping)]
        durations = np.zeros(n)
        inlets = np.zeros(n, dtype=bool)
        moving = np.flatnonzero(stepping)
        if len(moving):
            chosen = actions[moving].astype(bool).tolist()
            durations[moving], inlets[moving] = zip(*(
                self.envs[i]._count_step(on) for i, on in zip(moving.tolist(), chosen, strict=True)),
                strict=True)
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        batched_info: dict[str, Any] = {}
        ends: dict[int, tuple] = {}
        if self._batch is None:
            ends = {int(i): (self._single_step(self.envs[i], durations[i], bool(inlets[i])), None)
                    for i in np.flatnonzero(stepping)}
        elif stepping.any():  # else every sub-env reset: nothing to advance or read
            t_before = self._batch.t
            errors = self._batch.advance(durations, inlets, stepping)
            fields, table = self._batch.readings()
            t_after = self._batch.t
            rows = np.flatnonzero(stepping & np.array([error is None for error in errors])
                                  & self._batched_end)
            rows, finished, batched_info = self._finish_batched(
                rows, fields, table, t_before, t_after, inlets, rewards, truncated)
            entries += finished
            ends = {i: self._batched_result(errors[i], self.envs[i], fields, table, i)
                    for i in sorted(set(np.flatnonzero(stepping).tolist()) - set(rows.tolist()))}
        for i, (advance, diagnose) in ends.items():
            observation, rewards[i], terminated[i], truncated[i], info = self.envs[i]._end_step(
                advance, diagnose)
            truncated[i] |= self._over_limit(self.envs[i])
            entries += self._settle(i, observation, bool(terminated[i] or truncated[i]), info)
        self._autoreset = terminated | truncated
        return (self._observations(), rewards, terminated, truncated,
                merged_infos(batched_infos(entries, n), batched_info))

    def _check_actions(self, actions: np.ndarray, stepping: np.ndarray) -> None:
        """ValueError (the sub-env's own) unless every stepping sub-env's action is 0 or 1."""
        chosen = actions[stepping]
        if chosen.dtype.kind in "iu" and not ((chosen < 0) | (chosen > 1)).any():
            return
        for i in np.flatnonzero(stepping):
            self.envs[i]._check_action(actions[i])

    def _over_limit(self, env: ChuteEnv) -> bool:
        """Whether ``max_episode_steps`` truncates ``env``'s episode now (TimeLimit's rule)."""
        return self.max_episode_steps is not None and env._steps >= self.max_episode_steps

    def _settle(self, i: int, observation: dict[str, np.ndarray], done: bool,
                info: dict[str, Any]) -> list[tuple[int, Mapping[str, Any]]]:
        """Sub-env i's step entries: its info, observation put in the batch, or (same-step
        mode, episode over) its final ones and a reset."""
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done:
            return [(i, {"final_obs": observation, "final_info": info}), (i, self._reset_one(i))]
        self._put(i, observation)
        return [(i, info)]

    def _finish_batched(self, rows: np.ndarray, fields: np.ndarray,
                        table: np.ndarray, t_before: np.ndarray, t_after: np.ndarray,
                        inlets: np.ndarray, rewards: np.ndarray, truncated: np.ndarray,
                        ) -> tuple[np.ndarray, list[tuple[int, Mapping[str, Any]]], dict[str, Any]]:
        """The steps of the sub-envs ``rows`` from the batch's readings (the observation
        fields (N, 3, ny, nx) and the diagnostics table, :meth:`SolverBatch.readings`; the
        times before and after the step, s, and the inlet states it ran with) in array code: the
        observation adapter's :meth:`~ObservationAdapter.batch`, the reward on a
        :class:`~granflow_env.rewards.StepOutcomes`, the infos as arrays; rewards and
        truncation go into ``rewards`` and ``truncated``. Returns (the rows done here: those
        whose observation is finite, the others are left to their ``_end_step``; the entries
        of those whose episode ended in same-step mode; the vector info of the others)."""
        if len(rows) == 0:
            return rows, [], {}
        adapter = self.envs[0]._adapter
        batch, clipped, bad = adapter.batch(fields[rows, 0], fields[rows, 1], fields[rows, 2],
                                            table[rows, V_PA])
        if bad.any():
            keep = ~bad
            rows, clipped = rows[keep], clipped[keep]
            batch = {key: value[keep] for key, value in batch.items()}
        now, before = table[rows], self._table[rows]
        t = t_after[rows]
        outcomes = StepOutcomes(diagnostics=dict(zip(DIAGNOSTIC_NAMES, now.T, strict=True)),
                                previous_diagnostics=dict(zip(DIAGNOSTIC_NAMES, before.T, strict=True)),
                                duration=t - t_before[rows],
                                inlet_h0=self._inlet_h0[rows], mass_flow_rate=self._mass_flow[rows])
        rewards[rows] = self.envs[0]._reward(outcomes)
        self._table[rows] = now
        times, inlet, ends = t.tolist(), inlets[rows].tolist(), []
        for r, k in enumerate(rows.tolist()):
            env = self.envs[k]
            env._keep_readings(partial(step_readings, env.solver, fields, table, k, times[r],
                                       inlet[r]))
            ends.append(env._step_ends() or self._over_limit(env))
        ended = np.array(ends, dtype=bool)
        truncated[rows] = ended
        done = rows
        entries: list[tuple[int, Mapping[str, Any]]] = []
        if self.autoreset_mode == AutoresetMode.SAME_STEP and ended.any():
            for r in np.flatnonzero(ended).tolist():
                env = self.envs[rows[r]]
                observation = {key: value[r] for key, value in batch.items()}
                entries += self._settle(int(rows[r]), observation, True,
                                        env._info(env._obs, env._diagnostics, int(clipped[r])))
            rows, clipped, t, now = rows[~ended], clipped[~ended], t[~ended], now[~ended]
            batch = {key: value[~ended] for key, value in batch.items()}
        for key, value in batch.items():
            self._obs[key][rows] = value
        columns = {"t": t, "inlet": inlets[rows],
                   "diagnostics": (DIAGNOSTIC_NAMES, now, np.isfinite(now)),
                   "clipped_cells": clipped}
        return done, entries, rows_infos(rows, columns, self.num_envs)

    @staticmethod
    def _batched_result(error, env: ChuteEnv, fields: np.ndarray, table: np.ndarray, k: int):
        """(advance, diagnose) of sub-env k's ``_end_step`` from the batch's step (its error,
        or its row of the observation fields and diagnostics, :meth:`SolverBatch.readings`)."""
        solver = env.solver
        observation, named = step_readings(solver, fields, table, k, solver.t, solver.inlet_on)

        def advance():
            if error is not None:
                raise error
            return observation
        return advance, lambda: named

    @staticmethod
    def _single_step(env: ChuteEnv, duration: float, inlet: bool):
        return lambda: env.solver.step(duration, inlet=inlet)

    def close_extras(self, **kwargs: Any) -> None:
        """Close the sub-envs and release the batch; stepping afterwards raises."""
        for env in getattr(self, "envs", []):
            env.close()
        self._batch = None
        self._closed = True
