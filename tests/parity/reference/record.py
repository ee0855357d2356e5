#!/usr/bin/env python3
"""Records the parity references for MountainCar-v0, MountainCarContinuous-v0 and Pendulum-v1 by
running Gymnasium 0.29.1's own environment code (see README.md beside this file for the files,
their columns and how to run it). Writes the CSV files into the directory given (default: this
script's directory)."""
import os

# numpy (1.24 here; SVML came with 1.22) computes float64 sin, cos and power with Intel's SVML on
# AVX-512 CPUs, which differs from glibc's libm in the last bit for about 60% of inputs (numpy
# issues #23523, #23289), so Gymnasium's own Pendulum differs between machines. Record what numpy
# computes on CPUs without AVX-512: libm. This must be set before numpy is imported.
os.environ["NPY_DISABLE_CPU_FEATURES"] = "AVX512F AVX512CD AVX512_SKX AVX512_CLX AVX512_CNL AVX512_ICL"

import math
import struct
import sys
import warnings

import numpy as np

warnings.filterwarnings("ignore")  # the passive env checker's notes on float32 bounds
import gymnasium as gym

MASK64 = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
FNV_OFFSET, FNV_PRIME = 0xCBF29CE484222325, 0x100000001B3
PAPER_SEEDS = [1693526400 + k * 86400 for k in range(5)]
BIG_SEEDS = [2**32 - 1, 2**32, 2**63, 2**64 - 1]


def check_libm():
    rng = np.random.default_rng(0)
    for x in rng.uniform(-100, 100, 20000):
        f = np.float32(x / 50)
        if np.sin(x) != math.sin(x) or np.cos(x) != math.cos(x) or f**2 != math.pow(float(f), 2):
            sys.exit("numpy's float64 sin, cos or power is not libm's here: cannot record Pendulum-v1")


class Lcg:
    """The reference files' action generator: x_k = 6364136223846793005 x_(k-1) + 1442695040888963407 mod 2^64."""

    def __init__(self, seed):
        self.x = seed & MASK64

    def draw(self, n):
        self.x = (6364136223846793005 * self.x + 1442695040888963407) & MASK64
        return (self.x >> 33) % n


def policy_action(policy, obs, n, lcg):
    if policy == "lcg":
        return lcg.draw(n)
    if policy == "pump":  # push with the velocity: 0 when it is negative, n-1 otherwise
        return n - 1 if obs[-1] >= 0 else 0
    if policy.startswith("const:"):
        return int(policy[6:])
    raise ValueError(policy)


def bin_values(env, bins, mode):
    """The float32 actions bins 0..bins-1 stand for, computed as numpy 1.x computes them (float64)."""
    low, high = env.action_space.low[0], env.action_space.high[0]
    if mode == "centers":  # Gymnasium's DiscretizeAction: the midpoints of linspace's bins
        edges = np.linspace(low, high, bins + 1)
        values = 0.5 * (edges[:-1] + edges[1:])
    else:
        values = np.linspace(low, high, bins)
    return values.astype(np.float32)


class Env:
    """One Gymnasium environment with the plugin's discrete actions."""

    def __init__(self, gym_id, bins=None, mode=None):
        self.env = gym.make(gym_id)
        self.limit = self.env.spec.max_episode_steps
        self.values = None if bins is None else bin_values(self.env, bins, mode)
        self.n = self.env.action_space.n if bins is None else bins

    def gym_action(self, a):
        return int(a) if self.values is None else np.array([self.values[a]], dtype=np.float32)

    def step(self, a):
        obs, reward, terminated, truncated, _ = self.env.step(self.gym_action(a))
        return np.asarray(obs, dtype=np.float32), float(reward), bool(terminated), bool(truncated)

    def state(self):
        return [float(s) for s in self.env.unwrapped.state]

    def state_obs(self):
        u = self.env.unwrapped
        if hasattr(u, "_get_obs"):
            return np.asarray(u._get_obs(), dtype=np.float32)
        return np.array(u.state, dtype=np.float32)


def f32(x):
    return "%.9g" % float(np.float32(x))


def f64(x):
    return "%.17g" % float(x)


class Digest:
    """FNV-1a 64 over the bytes of every observation (float32), reward (float64) and flag (one byte each)."""

    def __init__(self):
        self.h = FNV_OFFSET

    def add(self, data):
        for b in data:
            self.h = ((self.h ^ b) * FNV_PRIME) & MASK64

    def obs(self, obs):
        self.add(struct.pack("<%df" % len(obs), *obs))

    def step(self, obs, reward, terminated, truncated):
        self.obs(obs)
        self.add(struct.pack("<dBB", reward, terminated, truncated))


class Writer:
    """One CSV file, written and closed when the Writer is garbage (each lives in one function)."""

    def __init__(self, directory, name, header):
        self.file = open(os.path.join(directory, name), "w", newline="\n")
        self.file.write(",".join(header) + "\n")

    def row(self, cells):
        self.file.write(",".join(str(c) for c in cells) + "\n")

    def __del__(self):
        self.file.close()


def config_cells(env_config):
    return [] if env_config is None else [env_config[0], env_config[1]]


def make(spec, env_config):
    return Env(spec["id"]) if env_config is None else Env(spec["id"], *env_config)


def record_resets(spec, out):
    env = make(spec, spec["configs"][0])
    dims = spec["obs"]
    w = Writer(out, spec["prefix"] + "_resets.csv", ["seed"] + [f"obs_{i}" for i in range(dims)] + ["state_0", "state_1"])
    for seed in list(range(100)) + PAPER_SEEDS + BIG_SEEDS:
        obs, _ = env.env.reset(seed=seed)
        w.row([seed] + [f32(o) for o in obs] + [f64(s) for s in env.state()])


def record_cases(spec, out):
    dims, cont = spec["obs"], spec["configs"][0] is not None
    extra = ["action_bins", "bin_mode"] if cont else []
    cases = Writer(out, spec["prefix"] + "_cases.csv", ["case_id", "description", "init_state_0", "init_state_1"] + extra +
                   ["policy", "lcg_seed", "max_steps", "n_steps", "final_terminated", "final_truncated", "episode_return"])
    steps = Writer(out, spec["prefix"] + "_trajectories.csv", ["case_id", "t", "action"] + (["action_value"] if cont else []) +
                   ["reward", "terminated", "truncated"] + [f"obs_{i}" for i in range(dims)] + ["state_0", "state_1"])
    for case in spec["cases"]:
        case_id, description, init, env_config, policy, lcg_seed, max_steps = case
        env = make(spec, env_config)
        env.env.reset(seed=0)
        env.env.unwrapped.state = np.array(init, dtype=np.float64)
        obs = env.state_obs()
        steps.row([case_id, 0, -1] + (["nan"] if cont else []) + [0, 0, 0] + [f32(o) for o in obs] + [f64(s) for s in init])
        lcg, total, t, terminated, truncated = Lcg(lcg_seed), 0.0, 0, False, False
        while not (terminated or truncated) and t < max_steps:
            t += 1
            a = policy_action(policy, obs, env.n, lcg)
            obs, reward, terminated, truncated = env.step(a)
            total += reward
            steps.row([case_id, t, a] + ([f32(env.values[a])] if cont else []) +
                      [f64(reward), int(terminated), int(truncated)] + [f32(o) for o in obs] + [f64(s) for s in env.state()])
        cases.row([case_id, description] + [f64(s) for s in init] + config_cells(env_config) +
                  [policy, lcg_seed, max_steps, t, int(terminated), int(truncated), f64(total)])


def episodes(env, seed, policy, lcg, max_steps):
    """Episode 0 from reset(seed=seed), episode 1 from reset(); yields (episode, t, action, obs, reward, terminated, truncated)."""
    for episode in (0, 1):
        obs, _ = env.env.reset(seed=seed) if episode == 0 else env.env.reset()
        obs = np.asarray(obs, dtype=np.float32)
        yield episode, 0, -1, obs, 0.0, False, False
        t, done = 0, False
        while not done and t < max_steps:
            t += 1
            a = policy_action(policy, obs, env.n, lcg)
            obs, reward, terminated, truncated = env.step(a)
            done = terminated or truncated
            yield episode, t, a, obs, reward, terminated, truncated


def record_seeded(spec, out):
    dims, cont = spec["obs"], spec["configs"][0] is not None
    extra = ["action_bins", "bin_mode"] if cont else []
    w = Writer(out, spec["prefix"] + "_seeded.csv", ["seed"] + extra + ["episode", "t", "action"] +
               (["action_value"] if cont else []) + ["reward", "terminated", "truncated"] + [f"obs_{i}" for i in range(dims)])
    for k, seed in enumerate(spec["seeded_seeds"]):
        env_config = spec["configs"][k % len(spec["configs"])]
        env = make(spec, env_config)
        for episode, t, a, obs, reward, terminated, truncated in episodes(env, seed, "lcg", Lcg(seed ^ GOLDEN), spec["seeded_steps"]):
            value = [("nan" if a < 0 else f32(env.values[a]))] if cont else []
            w.row([seed] + config_cells(env_config) + [episode, t, a] + value +
                  [f64(reward), int(terminated), int(truncated)] + [f32(o) for o in obs])


def record_digests(spec, out):
    dims, cont = spec["obs"], spec["configs"][0] is not None
    extra = ["action_bins", "bin_mode"] if cont else []
    w = Writer(out, spec["prefix"] + "_digests.csv", ["seed"] + extra + ["policy", "lcg_seed", "episode", "n_steps", "terminated",
               "truncated", "episode_return"] + [f"obs_{i}" for i in range(dims)] + ["fnv1a"])
    configs = spec["configs"]
    runs = [(seed, "lcg", configs[k % len(configs)]) for k, seed in enumerate(list(range(60)) + PAPER_SEEDS)]
    runs += [(seed, "pump", configs[seed % len(configs)]) for seed in range(40)]
    # Every constant action of the default discretization, three seeds each.
    n = make(spec, configs[0]).n
    runs += [(seed, f"const:{a}", configs[0]) for a in range(n) for seed in range(3)]
    for seed, policy, env_config in runs:
        env = make(spec, env_config)
        lcg_seed = seed ^ GOLDEN
        digest, total = None, 0.0
        for episode, t, a, obs, reward, terminated, truncated in episodes(env, seed, policy, Lcg(lcg_seed), env.limit):
            if t == 0:
                digest, total = Digest(), 0.0
                digest.obs(obs)
                continue
            digest.step(obs, reward, terminated, truncated)
            total += reward
            if terminated or truncated:
                w.row([seed] + config_cells(env_config) + [policy, lcg_seed, episode, t, int(terminated), int(truncated), f64(total)] +
                      [f32(o) for o in obs] + ["%016x" % digest.h])


def record_bins(spec, out):
    """Every bin of several counts in both modes: reset(seed=0), one step with it."""
    dims = spec["obs"]
    w = Writer(out, spec["prefix"] + "_bins.csv", ["bin_mode", "action_bins", "action", "action_value", "reward"] +
               [f"obs_{i}" for i in range(dims)])
    for mode in ("centers", "endpoints"):
        for bins in (2, 3, 4, 5, 7, 11, 21, 51):
            env = Env(spec["id"], bins, mode)
            for a in range(bins):
                env.env.reset(seed=0)
                obs, reward, _, _ = env.step(a)
                w.row([mode, bins, a, f32(env.values[a]), f64(reward)] + [f32(o) for o in obs])


PI = math.pi
SPECS = [
    {
        "id": "MountainCar-v0", "prefix": "mountaincar", "obs": 2, "configs": [None],
        "seeded_seeds": [0], "seeded_steps": 200,
        "cases": [
            ("mc01", "reset-like state; LCG random actions", (-0.5, 0.0), None, "lcg", 31, 60),
            ("mc02", "valley floor at rest; pump (push with the velocity) reaches the goal -> terminated", (-0.5236, 0.0), None, "pump", -1, 1000),
            ("mc03", "moving left near the left bound; push left: position clipped at -1.2 and velocity zeroed", (-1.1, -0.05), None, "const:0", -1, 40),
            ("mc04", "fast to the right near the right bound: velocity clipped at 0.07 and position at 0.6; goal reached", (0.58, 0.0695), None, "const:2", -1, 1000),
            ("mc05", "just below the goal moving right slowly; no push -> terminated at position >= 0.5", (0.4995, 0.0006), None, "const:1", -1, 1000),
        ],
    },
    {
        "id": "MountainCarContinuous-v0", "prefix": "mountaincar_continuous", "obs": 2,
        "configs": [(5, "endpoints"), (5, "centers"), (11, "endpoints"), (4, "centers"), (2, "endpoints"), (21, "centers")],
        "seeded_seeds": [0, 1693526400], "seeded_steps": 100,
        "cases": [
            ("mcc01", "valley floor at rest; pump with full force reaches the goal -> terminated (reward 100 - 0.1)", (-0.5236, 0.0), (5, "endpoints"), "pump", -1, 1000),
            ("mcc02", "moving left near the left bound; full force left: position clipped at -1.2 and velocity zeroed", (-1.1, -0.05), (5, "endpoints"), "const:0", -1, 40),
            ("mcc03", "fast to the right near the goal: velocity clipped at 0.07 and goal reached", (0.3, 0.0699), (3, "endpoints"), "const:2", -1, 1000),
            ("mcc04", "reset-like state; LCG random actions over 4 bin centres", (-0.45, 0.0), (4, "centers"), "lcg", 32, 120),
            ("mcc05", "pump with 11 bin centres (the extremes are +-10/11)", (-0.6, 0.0), (11, "centers"), "pump", -1, 1000),
        ],
    },
    {
        "id": "Pendulum-v1", "prefix": "pendulum", "obs": 3,
        "configs": [(5, "endpoints"), (5, "centers"), (11, "endpoints"), (4, "centers"), (2, "endpoints"), (21, "centers")],
        "seeded_seeds": [0, 1693526400], "seeded_steps": 100,
        "cases": [
            ("pd01", "hanging at rest; pump with full torque: swings over the top (angle_normalize wraps)", (PI, 0.0), (5, "endpoints"), "pump", -1, 120),
            ("pd02", "near upright; no torque: falls and swings through +-pi", (1e-3, 0.0), (5, "endpoints"), "const:2", -1, 120),
            ("pd03", "spinning fast; full torque along: speed clipped at 8 and the angle grows past 2 pi", (0.5, 7.9), (5, "endpoints"), "const:4", -1, 60),
            ("pd04", "large negative angle; LCG random actions over 11 bin centres", (-7.0, -3.0), (11, "centers"), "lcg", 33, 60),
        ],
    },
]


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.dirname(os.path.abspath(__file__))
    if gym.__version__ != "0.29.1":
        sys.exit(f"Gymnasium {gym.__version__} found; these references are Gymnasium 0.29.1's")
    check_libm()
    for spec in SPECS:
        record_resets(spec, out)
        record_cases(spec, out)
        record_seeded(spec, out)
        record_digests(spec, out)
        if spec["configs"][0] is not None:
            record_bins(spec, out)


if __name__ == "__main__":
    main()
