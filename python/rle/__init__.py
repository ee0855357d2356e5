"""rle from Python: every environment plugin with Gymnasium 0.29.1's API, one or N at a time, and
run directories read back as the engine writes them.

    import rle
    env = rle.make("cartpole")                 # Gymnasium's CartPole-v1, seed for seed
    obs, info = env.reset(seed=1)
    envs = rle.make_vec("cartpole", 64)        # SyncVectorEnv's semantics, stepped in one call
    run = rle.run("configs/dqn_cartpole.toml", set={"experiment.total_timesteps": 5000})  # engine run
    run = rle.Run("runs/dqn_cartpole/seed_1")  # summary, episodes, updates, evals, Q-values

With gymnasium importable the environments are gymnasium.Env (and gymnasium.vector.VectorEnv)
objects with gymnasium.spaces, registered as "rle/<id>" (gymnasium.make("rle/CartPole-v1"));
without it, the spaces are look-alikes with the same attributes (rle._spaces).
"""
import json
import math
import os
import secrets
import tomllib

import numpy as np

from . import _paths, _rle
from ._rle import Error, RunFailure

try:
    import gymnasium
    from gymnasium import spaces
    from gymnasium.vector.utils import batch_space
except ImportError:
    gymnasium = None
    from . import _spaces as spaces

__all__ = ["Env", "VecEnv", "Run", "make", "make_vec", "run", "resume", "environments", "Error", "RunFailure",
           "spaces"]
__version__ = _rle.version


def _search(plugin_path):
    if isinstance(plugin_path, (str, os.PathLike)):
        plugin_path = [plugin_path]
    return [os.fspath(p) for p in plugin_path]


def environments(plugin_path=()):
    """The names of the environment plugins found (plugin_path, then RLE_PLUGIN_PATH, then rle's own)."""
    return _rle.environment_names(_search(plugin_path), _paths.PLUGIN_DIR)


def _seed_of(seed, where):
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= seed < 2**64:
        raise Error(f"{where}: seed must be an integer in [0, 2^64), not {seed!r}")
    return int(seed)


def _spaces_of(spec):
    observation = spaces.Box(spec["observation_low"], spec["observation_high"], dtype=np.float32)
    return observation, spaces.Discrete(spec["n_actions"])


class Env(gymnasium.Env if gymnasium else object):
    """One environment of the plugin `name`, its [env] keys as keyword arguments (max_episode_steps
    included: the engine's time limit, returned as `truncated`)."""

    metadata = {"render_modes": ["rgb_array"]}  # what gymnasium.make checks; each instance says if it renders

    def __init__(self, name, render_mode=None, plugin_path=(), _time_limit=True, **keys):
        self._native = _rle.Env(name, keys, _search(plugin_path), _paths.PLUGIN_DIR, _time_limit)
        self.rle_spec = self._native.spec()
        self.observation_space, self.action_space = _spaces_of(self.rle_spec)
        self.metadata = {"render_modes": ["rgb_array"] if self.rle_spec["renders"] else []}
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise Error(f"rle.make('{name}'): render_mode {render_mode!r} is not one of {self.metadata['render_modes']}")
        self.render_mode = render_mode
        self._seeded = False

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            seed = _seed_of(seed, f"rle.make('{self.rle_spec['name']}').reset()")
        if gymnasium:
            super().reset(seed=seed)  # env.np_random, as Gymnasium seeds it
        if seed is None and not self._seeded:
            seed = secrets.randbits(64)  # as Gymnasium: an unseeded first reset draws its seed from the OS
        self._seeded = True
        return self._native.reset(seed), {}

    def step(self, action):
        observation, reward, terminated, truncated = self._native.step(action)
        return observation, reward, terminated, truncated, {}

    def render(self, width=None, height=None):
        """An RGB array (height, width, 3) of the current state, at the native size by default."""
        if self.render_mode != "rgb_array":
            if gymnasium:
                gymnasium.logger.warn("render() needs render_mode='rgb_array' (rle.make(name, render_mode='rgb_array'))")
            return None
        return self._native.render(width, height)

    def close(self):
        pass

    def __repr__(self):
        return f"<rle.Env {self.rle_spec['id']} ({self.rle_spec['name']})>"


class VecEnv(gymnasium.vector.VectorEnv if gymnasium else object):
    """`num_envs` environments of the plugin `name`, stepped in one call with Gymnasium 0.29.1's
    SyncVectorEnv semantics: a seed s resets environment i with s + i; an episode that ends is reset
    at once, its last observation and info in info["final_observation"] and info["final_info"]."""

    def __init__(self, name, num_envs, plugin_path=(), _time_limit=True, **keys):
        self._native = _rle.VecEnv(name, num_envs, keys, _search(plugin_path), _paths.PLUGIN_DIR, _time_limit)
        self.rle_spec = self._native.spec()
        observation, action = _spaces_of(self.rle_spec)
        if gymnasium:
            super().__init__(num_envs, observation, action)
        else:
            self.num_envs = num_envs
            self.single_observation_space, self.single_action_space = observation, action
            self.observation_space = spaces.Box(
                np.broadcast_to(observation.low, (num_envs, *observation.shape)),
                np.broadcast_to(observation.high, (num_envs, *observation.shape)), dtype=np.float32)
            self.action_space = spaces.MultiDiscrete(np.full(num_envs, action.n))
        self.metadata = {"render_modes": ["rgb_array"] if self.rle_spec["renders"] else []}
        self._nothing = np.full(num_envs, None, dtype=object)
        self._seeded = np.zeros(num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        where = f"rle.make_vec('{self.rle_spec['name']}').reset()"
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            seeds = [_seed_of(seed, where) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise Error(f"{where}: {len(seeds)} seeds for {self.num_envs} environments")
        seeds = [secrets.randbits(64) if s is None and not self._seeded[i] else s for i, s in enumerate(seeds)]
        seeds = [None if s is None else _seed_of(s, where) for s in seeds]
        self._seeded |= np.array([s is not None for s in seeds])
        return self._native.reset(seeds), {}

    def step(self, actions):
        observations, rewards, terminated, truncated, ended, last = self._native.step(np.asarray(actions))
        if not len(ended):
            return observations, rewards, terminated, truncated, {}
        final_observation, final_info = self._nothing.copy(), self._nothing.copy()
        ended_mask = np.zeros(self.num_envs, dtype=bool)
        ended_mask[ended] = True
        for row, i in enumerate(ended):
            final_observation[i] = last[row]
            final_info[i] = {}
        info = {"final_observation": final_observation, "_final_observation": ended_mask,
                "final_info": final_info, "_final_info": ended_mask.copy()}
        return observations, rewards, terminated, truncated, info

    def render(self, index=0):
        """Environment `index`'s current state as an RGB array at its native size."""
        return self._native.render(index)

    def close(self, **kwargs):
        pass

    def __repr__(self):
        return f"<rle.VecEnv {self.num_envs} x {self.rle_spec['id']} ({self.rle_spec['name']})>"


def make(name, **keys):
    """rle.Env(name, **keys): render_mode, plugin_path and the plugin's [env] keys."""
    return Env(name, **keys)


def make_vec(name, num_envs, **keys):
    """rle.VecEnv(name, num_envs, **keys)."""
    return VecEnv(name, num_envs, **keys)


def _records(kind, doc):
    return property(lambda run: _rle.read_records(run._files[kind], kind), doc=doc)


class Run:
    """A run directory (engine run's OUT/NAME/seed_SEED), each file read when asked for, through
    the engine's definitions of its columns. Records are NumPy structured arrays (pandas.DataFrame
    takes them as they are)."""

    def __init__(self, path, plugin_path=()):
        self.path = os.fspath(path)
        self._files = _rle.run_paths(self.path)
        self._plugin_path = _search(plugin_path) + [_paths.PLUGIN_DIR]
        self._models = {}
        if not os.path.isfile(self._files["config"]):
            raise Error(f"{self.path}: not a run directory (no config.toml)")

    @property
    def finished(self):
        return os.path.isfile(self._files["summary"])

    @property
    def summary(self):
        return json.loads(_rle.read_summary(self._files["summary"]))

    @property
    def config(self):
        with open(self._files["config"], "rb") as f:
            return tomllib.load(f)

    episodes = _records("episodes", "episodes.csv: one row per training episode")
    updates = _records("updates", "updates.csv: one row per gradient step")
    evals = _records("evals", "evals.csv: one row per greedy evaluation during training")
    eval = _records("eval", "eval.csv: the final model's greedy episodes at the end of training")

    def model_eval(self, model):
        """engine eval --model MODEL's episodes (eval_MODEL.csv)."""
        return _rle.read_records(_rle.eval_paths(self.path, model)[0], "eval")

    def trace(self, model):
        """engine eval --model MODEL's steps (eval_MODEL_trace.csv)."""
        return _rle.read_records(_rle.eval_paths(self.path, model)[1], "trace")

    def model_path(self, model="final"):
        return os.fspath(_rle.model_path(self.path, model))

    def q_values(self, observations, model="final"):
        """Q(s, .) of model_MODEL.pt for each row of `observations` (N, obs), as greedy play computes
        them: one observation at a time, the network in eval mode."""
        stamp = os.stat(self.model_path(model)).st_mtime_ns  # a model rewritten since is loaded again
        if self._models.get(model, (None,))[0] != stamp:
            self._models[model] = (stamp, _rle.Model(self.path, model, self._plugin_path))
        return self._models[model][1].q_values(np.asarray(observations, dtype=np.float32))

    def __repr__(self):
        return f"<rle.Run {self.path}>"


def _toml(value):
    """A Python value as TOML text, for --set."""
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return {math.inf: "inf", -math.inf: "-inf"}.get(float(value), "nan" if math.isnan(value) else repr(float(value)))
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    raise TypeError(f"a value of type {type(value).__name__} is not a config value")


def _sets(set):
    if isinstance(set, dict):
        return [f"{key}={_toml(value)}" for key, value in set.items()]
    return list(set)


def run(config, set=(), seed=None, out="runs", overwrite=False, plugin_path=()):
    """Trains one run of `config` in this process, as `engine run CONFIG` does (the same files, byte
    for byte), and returns its rle.Run. `set`: {"table.key": value} or ["table.key=value"], as
    --set; `seed`, `out`, `overwrite`: --seed, --out, --overwrite. Ctrl-C (SIGINT) writes the
    checkpoint and raises KeyboardInterrupt; rle.resume(run_dir) continues the run exactly."""
    search = _search(plugin_path) + [_paths.PLUGIN_DIR]
    if seed is not None:
        seed = _seed_of(seed, f"rle.run('{os.fspath(config)}')")
    run_dir = _rle.train(os.fspath(config), _sets(set), seed, os.fspath(out), overwrite, search)
    return Run(run_dir, plugin_path)


def resume(run_dir, plugin_path=()):
    """Continues the interrupted run in `run_dir` exactly (engine run --resume RUN_DIR); its rle.Run."""
    _rle.resume(os.fspath(run_dir), _search(plugin_path) + [_paths.PLUGIN_DIR])
    return Run(run_dir, plugin_path)


def _register_with_gymnasium():
    """rle/<id> for every environment plugin that builds with its defaults, with the environment's own
    time limit as Gymnasium's TimeLimit wrapper."""
    for name in environments():
        try:
            spec = Env(name).rle_spec
        except (Error, RunFailure):
            continue  # rle.make(name) says why
        env_id = f"rle/{spec['id']}"
        if env_id not in gymnasium.registry:
            gymnasium.register(env_id, entry_point=Env, kwargs={"name": name, "_time_limit": False},
                               max_episode_steps=spec["default_max_episode_steps"],
                               reward_threshold=spec["reward_threshold"])


if gymnasium:
    _register_with_gymnasium()
