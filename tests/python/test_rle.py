"""The Python module's contract, through Debian's python3: Gymnasium's API, exactness against
Gymnasium's own episodes (data/gymnasium) and the engine's frames, SyncVectorEnv's semantics against
a loop of single environments, errors, and run directories read back against what the engine
wrote. Run by CTest (tests/CMakeLists.txt), with or without gymnasium importable."""
import csv
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
import unittest
from pathlib import Path

import numpy as np

import rle

sys.path.insert(0, str(Path(__file__).resolve().parent))  # cartpole_port

ENGINE = os.environ["RLE_TEST_ENGINE"]
DATA = Path(os.environ["RLE_TEST_REFERENCE_DIR"])
CONFIGS = Path(os.environ["RLE_TEST_CONFIG_DIR"])

try:
    import gymnasium
except ImportError:
    gymnasium = None


def seeded_episodes(file):
    """{seed: [episode 0 rows, episode 1 rows]} of a <env>_seeded.csv file."""
    out = {}
    with open(DATA / file) as f:
        for row in csv.DictReader(f):
            episodes = out.setdefault(int(row["seed"]), [[], []])
            episodes[int(row["episode"])].append(row)
    return out


def observation_of(row):
    return np.array([float(v) for k, v in row.items() if k.startswith("obs_")], dtype=np.float32)


class Environments(unittest.TestCase):
    def test_every_plugin_is_found(self):
        self.assertEqual(rle.environments(), ["acrobot", "cartpole", "lunar_lander", "mountain_car",
                                              "mountain_car_continuous", "pendulum", "python"])

    def test_api_types(self):
        env = rle.make("cartpole")
        self.assertEqual(env.observation_space.shape, (4,))
        self.assertEqual(env.observation_space.dtype, np.float32)
        self.assertEqual(int(env.action_space.n), 2)
        obs, info = env.reset(seed=3)
        self.assertEqual((obs.dtype, obs.shape, info), (np.float32, (4,), {}))
        self.assertIn(obs, env.observation_space)
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        self.assertEqual((type(reward), type(terminated), type(truncated), info), (float, bool, bool, {}))
        self.assertEqual(obs.dtype, np.float32)
        for action in (1, np.int64(0), np.array(1, dtype=np.int32)):
            env.step(action)
        env.close()

    def replay(self, name, file, t0_ulps=0):
        env = rle.make(name)
        for seed, episodes in seeded_episodes(file).items():
            for e, rows in enumerate(episodes):
                obs, _ = env.reset(seed=seed if e == 0 else None)
                expected = observation_of(rows[0])
                ulps = np.abs(obs.view(np.int32) - expected.view(np.int32))
                self.assertLessEqual(int(ulps.max()), t0_ulps, f"seed {seed} episode {e} reset")
                for row in rows[1:]:
                    obs, reward, terminated, truncated, _ = env.step(int(row["action"]))
                    where = f"seed {seed} episode {e} t {row['t']}"
                    np.testing.assert_array_equal(obs, observation_of(row), where)
                    self.assertEqual(reward, float(row["reward"]), where)
                    self.assertEqual((terminated, truncated), (row["terminated"] == "1", row["truncated"] == "1"), where)

    def test_gymnasium_episodes_bit_for_bit(self):
        self.replay("cartpole", "cartpole_seeded.csv")
        self.replay("acrobot", "acrobot_seeded.csv", t0_ulps=1)  # data/gymnasium/README.md: t=0 within a ULP

    def test_time_limit_is_truncated(self):
        env = rle.make("acrobot", max_episode_steps=10)
        env.reset(seed=0)
        flags = [env.step(1)[2:4] for _ in range(10)]
        self.assertEqual(flags, [(False, False)] * 9 + [(False, True)])
        self.assertEqual(rle.make("acrobot").rle_spec["max_episode_steps"], 500)

    def test_unseeded_reset_continues_the_stream(self):
        a, b = rle.make("cartpole"), rle.make("cartpole")
        a.reset(seed=7)
        b.reset(seed=7)
        np.testing.assert_array_equal(a.reset()[0], b.reset()[0])
        first = [rle.make("cartpole").reset()[0] for _ in range(2)]  # a fresh environment draws its seed
        self.assertFalse(np.array_equal(*first))

    def test_render_is_the_engines_frame(self):
        import matplotlib.image
        env = rle.make("cartpole", render_mode="rgb_array")
        env.reset(seed=5)
        frame = env.render()
        self.assertEqual((frame.shape, frame.dtype), ((400, 600, 3), np.uint8))
        with tempfile.TemporaryDirectory() as tmp:
            png = Path(tmp) / "frame.png"
            subprocess.run([ENGINE, "render", str(CONFIGS / "dqn_cartpole.toml"), "--seed", "5", "--out", str(png)],
                           check=True, capture_output=True)
            engine_frame = np.round(matplotlib.image.imread(png)[:, :, :3] * 255).astype(np.uint8)
        np.testing.assert_array_equal(frame, engine_frame)
        self.assertEqual(env.render(300, 200).shape, (200, 300, 3))
        self.assertIsNone(rle.make("cartpole").render())  # no render_mode: nothing, as in Gymnasium

    def test_bad_input_is_one_line(self):
        cases = [
            (lambda: rle.make("cartpol"), rle.Error, "did you mean 'cartpole'"),
            (lambda: rle.make("cartpole", lenght=1.0), rle.Error, "unknown key env.lenght"),
            (lambda: rle.make("acrobot", max_episode_steps=-1), rle.Error, "env.max_episode_steps = -1 is out of range"),
            (lambda: rle.make("acrobot", max_episode_steps="x"), rle.Error, "must be an integer"),
            (lambda: rle.make("acrobot", max_episode_steps={}), TypeError, "not a config value"),
            (lambda: rle.make("cartpole", render_mode="human"), rle.Error, "render_mode 'human'"),
            (lambda: rle.make("cartpole", plugin_path="/nonexistent"), rle.Error, "'/nonexistent' does not exist"),
            (lambda: rle.make("cartpole").step(0), rle.Error, "step() before reset()"),
            (lambda: rle.make("cartpole").reset(seed=-1), rle.Error, "seed must be an integer"),
        ]
        env = rle.make("cartpole")
        env.reset(seed=0)
        cases += [(lambda: env.step(2), rle.Error, "action 2 is not in Discrete(2)"),
                  (lambda: env.step(1.0), TypeError, "integer action, not float"),
                  (lambda: env.step(np.float32(0)), TypeError, "integer action, not float32")]
        for make_it, error, message in cases:
            with self.assertRaises(error) as raised:
                make_it()
            self.assertIn(message, str(raised.exception))
            self.assertNotIn("\n", str(raised.exception))
        self.assertTrue(issubclass(rle.Error, ValueError) and issubclass(rle.RunFailure, RuntimeError))


class VectorEnvironments(unittest.TestCase):
    def test_sync_vector_semantics_step_by_step(self):
        n, seed = 5, 11
        envs = rle.make_vec("cartpole", n, max_episode_steps=40)
        singles = [rle.make("cartpole", max_episode_steps=40) for _ in range(n)]
        obs, info = envs.reset(seed=seed)
        self.assertEqual((obs.shape, obs.dtype, info), ((n, 4), np.float32, {}))
        np.testing.assert_array_equal(obs, [e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
        rng = np.random.default_rng(0)
        ended = 0
        for t in range(300):
            actions = rng.integers(2, size=n)
            obs, rewards, terminated, truncated, info = envs.step(actions)
            self.assertEqual((rewards.dtype, terminated.dtype, truncated.dtype), (np.float64, np.bool_, np.bool_))
            for i, env in enumerate(singles):
                o, r, term, trunc, _ = env.step(int(actions[i]))
                self.assertEqual((rewards[i], terminated[i], truncated[i]), (r, term, trunc), f"t {t} env {i}")
                if term or trunc:
                    ended += 1
                    np.testing.assert_array_equal(info["final_observation"][i], o)
                    self.assertTrue(info["_final_observation"][i] and info["_final_info"][i])
                    self.assertEqual(info["final_info"][i], {})
                    o, _ = env.reset()
                elif info:
                    self.assertIsNone(info["final_observation"][i])
                    self.assertFalse(info["_final_observation"][i])
                np.testing.assert_array_equal(obs[i], o, f"t {t} env {i}")
            self.assertEqual(list(info), [] if not (terminated | truncated).any() else
                             ["final_observation", "_final_observation", "final_info", "_final_info"])
        self.assertGreater(ended, 20)
        self.assertTrue(truncated.dtype == np.bool_)

    def test_spaces_and_seeds(self):
        envs = rle.make_vec("acrobot", 3)
        self.assertEqual(envs.num_envs, 3)
        self.assertEqual(envs.single_observation_space.shape, (6,))
        self.assertEqual(envs.observation_space.shape, (3, 6))
        self.assertEqual(int(envs.single_action_space.n), 3)
        self.assertIn(envs.action_space.sample(), envs.action_space)
        a, _ = envs.reset(seed=[4, 5, 6])
        b, _ = envs.reset(seed=4)
        np.testing.assert_array_equal(a, b)

    def test_bad_actions_step_nothing(self):
        envs = rle.make_vec("cartpole", 3)
        first, _ = envs.reset(seed=0)
        for actions, error, message in [(np.zeros(3), TypeError, "integer array of shape (3,)"),
                                        (np.zeros(2, dtype=np.int64), TypeError, "integer array of shape (3,)"),
                                        ([0, 1, 2], rle.Error, "action 2 of environment 2 is not in Discrete(2)")]:
            with self.assertRaises(error) as raised:
                envs.step(actions)
            self.assertIn(message, str(raised.exception))
        again = rle.make_vec("cartpole", 3)
        again.reset(seed=0)
        np.testing.assert_array_equal(envs.step([0, 1, 1])[0], again.step([0, 1, 1])[0])
        with self.assertRaises(rle.Error):
            rle.make_vec("cartpole", 0)


class RunDirectories(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.tmp = tempfile.TemporaryDirectory()
        sets = ["experiment.total_timesteps=1500", "agent.learning_starts=200", "experiment.eval_freq=500",
                "experiment.eval_freq_episodes=2", "experiment.eval_episodes=3"]
        command = [ENGINE, "run", str(CONFIGS / "dqn_cartpole.toml"), "--out", cls.tmp.name, "--seed", "3"]
        for s in sets:
            command += ["--set", s]
        subprocess.run(command, check=True, capture_output=True)
        cls.dir = next(Path(cls.tmp.name).glob("*/seed_3"))
        subprocess.run([ENGINE, "eval", str(cls.dir), "--model", "final", "--episodes", "2"], check=True,
                       capture_output=True)
        cls.record = rle.Run(cls.dir)

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def test_every_file_reads_back(self):
        run, summary = self.record, self.record.summary
        self.assertTrue(run.finished)
        self.assertEqual((summary["seed"], summary["env"], summary["total_timesteps"]), (3, "CartPole-v1", 1500))
        episodes = run.episodes
        self.assertEqual(episodes.dtype.names, ("episode", "step", "return", "length", "terminated", "truncated"))
        self.assertEqual(len(episodes), summary["episodes"])
        self.assertEqual(int(episodes["length"].sum()), int(episodes["step"][-1]))
        self.assertAlmostEqual(float(episodes["return"].mean()), summary["returns"]["mean"])
        updates = run.updates
        self.assertEqual(updates.dtype.names, ("update", "step", "loss", "q_mean", "epsilon"))
        self.assertEqual(len(updates), summary["updates"])
        self.assertEqual(len(run.evals), summary["evaluations"]["count"])
        self.assertEqual(len(run.eval), 3)
        self.assertAlmostEqual(float(run.eval["return"].mean()), summary["eval"]["mean_return"])
        self.assertEqual(run.config["experiment"]["total_timesteps"], 1500)
        self.assertEqual(len(run.trace("final")), int(run.model_eval("final")["length"].sum()))

    def test_q_values_replay_the_engines_greedy_play(self):
        # engine eval's episodes, played again from Python: the first reset with the evaluation's
        # seed, greedy actions from run.q_values; returns and each step's max Q bit for bit.
        run = self.record
        trace, episodes = run.trace("final"), run.model_eval("final")
        env = rle.make("cartpole", max_episode_steps=500)
        row = 0
        for e, expected in enumerate(episodes):
            obs, _ = env.reset(seed=run.summary["eval"]["seed"] if e == 0 else None)
            total, done = 0.0, False
            while not done:
                q = run.q_values(obs[None, :])[0]
                self.assertEqual(np.float32(q.max()), trace["max_q"][row])
                obs, reward, terminated, truncated, _ = env.step(int(np.argmax(q)))
                total, done, row = total + reward, terminated or truncated, row + 1
            self.assertEqual(total, expected["return"])

    def test_bad_run_directories(self):
        with self.assertRaises(rle.Error):
            rle.Run(self.tmp.name)
        with self.assertRaises(rle.Error) as raised:
            self.record.model_eval("nonexistent")
        self.assertIn("eval_nonexistent.csv", str(raised.exception))
        with self.assertRaises(ValueError):
            self.record.q_values(np.zeros((2, 3)))


HERE = Path(__file__).resolve().parent
PORT = ["--set", "env.plugin=python", "--set", "env.entry_point=cartpole_port:CartPole", "--set", f"env.python_path={HERE}"]


def engine(*args, check=True):
    return subprocess.run([ENGINE, *map(str, args)], capture_output=True, text=True, check=check)


class PythonPlugin(unittest.TestCase):
    """The python environment plugin hosting tests/python/cartpole_port.py, in the engine (which
    starts an interpreter) and in this process (whose interpreter it uses)."""

    def test_trains_byte_for_byte_as_the_native_plugin(self):
        with tempfile.TemporaryDirectory() as tmp:
            steps = ["--set", "experiment.total_timesteps=5000", "--set", "agent.learning_starts=1000"]
            engine("run", CONFIGS / "dqn_cartpole.toml", "--out", f"{tmp}/python", *steps, *PORT)
            engine("run", CONFIGS / "dqn_cartpole.toml", "--out", f"{tmp}/native", *steps)
            python, native = (next(Path(tmp, kind).glob("*/seed_*")) for kind in ("python", "native"))
            self.assertEqual(rle.Run(python).summary["plugins"]["env"]["name"], "python")
            for f in ("episodes.csv", "updates.csv", "eval.csv", "model_final.pt"):
                self.assertEqual((python / f).read_bytes(), (native / f).read_bytes(), f)

    def test_resumes_exactly(self):
        with tempfile.TemporaryDirectory() as tmp:
            long = ["--set", "experiment.total_timesteps=30000", "--set", "experiment.checkpoint_interval=2000", *PORT]
            engine("run", CONFIGS / "dqn_cartpole.toml", "--out", f"{tmp}/whole", *long)
            process = subprocess.Popen([ENGINE, "run", CONFIGS / "dqn_cartpole.toml", "--out", f"{tmp}/stopped", *long],
                                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            checkpoint = Path(tmp, "stopped", "dqn_cartpole", "seed_1693526400", "checkpoint.rle")
            while not checkpoint.exists() and process.poll() is None:
                time.sleep(0.01)
            process.send_signal(signal.SIGINT)
            self.assertEqual(process.wait(), 130, "the run finished before the signal")
            engine("run", "--resume", checkpoint.parent)
            whole = Path(tmp, "whole", "dqn_cartpole", "seed_1693526400")
            for f in ("episodes.csv", "updates.csv", "eval.csv"):
                self.assertEqual((checkpoint.parent / f).read_bytes(), (whole / f).read_bytes(), f)

    def test_failures_are_one_line(self):
        cases = [
            (["--set", "env.kwargs={fail_at = 300}"], 1,
             "error: step 300: environment plugin 'python' step() failed: cartpole_port:CartPole step() raised "
             "ValueError: failing at step 300, as asked"),
            (['--set', 'env.kwargs={"action_space": "box"}'], 2,
             "error: environment plugin 'python' failed to build: cartpole_port:CartPole: its action space is a Box, "
             "not a Discrete"),
            (['--set', 'env.kwargs={"observation_space": "discrete"}'], 2,
             "error: environment plugin 'python' failed to build: cartpole_port:CartPole: its observation space is a "
             "Discrete, not a Box"),
            (["--set", "env.entry_point=no_such_module:CartPole"], 2,
             "error: environment plugin 'python' failed to build: no_such_module:CartPole raised "
             "ModuleNotFoundError: No module named 'no_such_module'"),
            (["--set", "env.kwargs=[1"], 2, "error: --set env.kwargs=[1: env.kwargs is not a JSON object"),
            (["--set", "env.entry_point="], 2, 'set env.entry_point ("module:name") or env.id'),
        ]
        with tempfile.TemporaryDirectory() as tmp:
            for extra, code, line in cases:
                out = engine("run", CONFIGS / "dqn_cartpole.toml", "--out", tmp, *PORT, *extra, check=False)
                self.assertEqual(out.returncode, code, out.stderr)
                self.assertEqual(len(out.stderr.splitlines()), 1, out.stderr)
                self.assertIn(line, out.stderr)

    def test_frames_are_the_objects(self):
        import matplotlib.image
        from cartpole_port import CartPole
        port = CartPole(render_mode="rgb_array")
        port.reset(seed=5)
        with tempfile.TemporaryDirectory() as tmp:
            engine("render", CONFIGS / "dqn_cartpole.toml", "--seed", 5, "--out", f"{tmp}/frame.png", *PORT,
                   "--set", "env.render=true")
            frame = np.round(matplotlib.image.imread(f"{tmp}/frame.png")[:, :, :3] * 255).astype(np.uint8)
        np.testing.assert_array_equal(frame, port.render())
        env = rle.make("python", entry_point="cartpole_port:CartPole", python_path=str(HERE), render=True,
                       render_mode="rgb_array")
        env.reset(seed=5)
        np.testing.assert_array_equal(env.render(), port.render())

    def test_engine_check_passes(self):
        out = engine("check", "python", *PORT[2:])
        self.assertIn("environment plugin 'python': ", out.stdout)
        self.assertIn(" 0 failed", out.stdout)

    def test_in_this_process(self):
        ours = rle.make("python", entry_point="cartpole_port:CartPole", python_path=str(HERE))
        native = rle.make("cartpole")
        self.assertEqual((ours.rle_spec["id"], ours.rle_spec["max_episode_steps"]), ("CartPole-v1", 500))
        np.testing.assert_array_equal(ours.reset(seed=9)[0], native.reset(seed=9)[0])
        rng = np.random.default_rng(3)
        for _ in range(2000):
            a = int(rng.integers(2))
            mine, theirs = ours.step(a), native.step(a)
            np.testing.assert_array_equal(mine[0], theirs[0])
            self.assertEqual(mine[1:4], theirs[1:4])
            if mine[2] or mine[3]:
                ours.reset()
                native.reset()
        failing = rle.make("python", entry_point="cartpole_port:CartPole", python_path=str(HERE), kwargs='{"fail_at": 2}')
        failing.reset(seed=0)
        failing.step(0)
        with self.assertRaises(rle.RunFailure) as raised:
            failing.step(0)
        self.assertIn("cartpole_port:CartPole step() raised ValueError: failing at step 2", str(raised.exception))


class Training(unittest.TestCase):
    sets = {"experiment.total_timesteps": 5000, "agent.learning_starts": 1000}

    def test_run_writes_what_engine_run_writes(self):
        with tempfile.TemporaryDirectory() as tmp:
            ours = rle.run(CONFIGS / "dqn_cartpole.toml", set=self.sets, seed=4, out=f"{tmp}/python")
            engine("run", CONFIGS / "dqn_cartpole.toml", "--seed", 4, "--out", f"{tmp}/cli",
                   *[a for k, v in self.sets.items() for a in ("--set", f"{k}={v}")])
            theirs = Path(tmp, "cli", "dqn_cartpole", "seed_4")
            self.assertEqual(Path(ours.path), Path(tmp, "python", "dqn_cartpole", "seed_4"))
            for f in ("config.toml", "episodes.csv", "updates.csv", "eval.csv", "model_final.pt", "model_best.pt"):
                self.assertEqual(Path(ours.path, f).read_bytes(), (theirs / f).read_bytes(), f)
            with self.assertRaises(rle.Error) as raised:
                rle.run(CONFIGS / "dqn_cartpole.toml", set=self.sets, seed=4, out=f"{tmp}/python")
            self.assertIn("already exists", str(raised.exception))
            with self.assertRaises(rle.Error) as raised:
                rle.run(CONFIGS / "dqn_cartpole.toml", set={"agent.gama": 0.9}, out=tmp)
            self.assertIn("unknown key agent.gama (did you mean 'gamma'?)", str(raised.exception))

    def test_run_with_a_python_environment(self):
        # rle.run releases the GIL; the python plugin takes it for each call into this interpreter.
        with tempfile.TemporaryDirectory() as tmp:
            sets = {**self.sets, "env.plugin": "python", "env.entry_point": "cartpole_port:CartPole",
                    "env.python_path": str(HERE)}
            ours = rle.run(CONFIGS / "dqn_cartpole.toml", set=sets, out=f"{tmp}/python")
            native = rle.run(CONFIGS / "dqn_cartpole.toml", set=self.sets, out=f"{tmp}/native")
            for f in ("episodes.csv", "updates.csv", "eval.csv", "model_final.pt"):
                self.assertEqual(Path(ours.path, f).read_bytes(), Path(native.path, f).read_bytes(), f)

    def test_ctrl_c_checkpoints_and_resume_continues_exactly(self):
        sets = {"experiment.total_timesteps": 40000, "experiment.checkpoint_interval": 2000}
        with tempfile.TemporaryDirectory() as tmp:
            whole = rle.run(CONFIGS / "dqn_cartpole.toml", set=sets, out=f"{tmp}/whole")
            run_dir = Path(tmp, "stopped", "dqn_cartpole", whole.path.rsplit("/", 1)[1])

            def interrupt():
                while not (run_dir / "checkpoint.rle").exists():
                    time.sleep(0.005)
                os.kill(os.getpid(), signal.SIGINT)

            threading.Thread(target=interrupt, daemon=True).start()
            with self.assertRaises(KeyboardInterrupt):
                rle.run(CONFIGS / "dqn_cartpole.toml", set=sets, out=f"{tmp}/stopped")
            self.assertIs(signal.getsignal(signal.SIGINT), signal.default_int_handler)  # Python's again
            self.assertFalse(rle.Run(run_dir).finished)
            resumed = rle.resume(run_dir)
            for f in ("episodes.csv", "updates.csv", "eval.csv", "model_final.pt"):
                self.assertEqual(Path(resumed.path, f).read_bytes(), Path(whole.path, f).read_bytes(), f)


@unittest.skipIf(gymnasium is not None, "gymnasium is installed: its own spaces are used")
class LookAlikeSpaces(unittest.TestCase):
    def test_spaces(self):
        env = rle.make("acrobot")
        box, discrete = env.observation_space, env.action_space
        self.assertIs(type(box), rle.spaces.Box)
        for _ in range(100):
            self.assertIn(box.sample(), box)
            self.assertIn(discrete.sample(), discrete)
        self.assertNotIn(np.full(6, 100, dtype=np.float32), box)
        self.assertNotIn(3, discrete)
        self.assertNotIn(1.0, discrete)


@unittest.skipIf(gymnasium is None, "gymnasium is not installed")
class WithGymnasium(unittest.TestCase):
    def test_registered_and_checked(self):
        from gymnasium.utils.env_checker import check_env
        for env_id in ("rle/CartPole-v1", "rle/Acrobot-v1", "rle/LunarLander-v2"):
            self.assertIn(env_id, gymnasium.registry)
        check_env(rle.make("cartpole", render_mode="rgb_array"))
        check_env(gymnasium.make("rle/Acrobot-v1").unwrapped)

    def test_same_episodes_as_gymnasium(self):
        for name, env_id in (("cartpole", "CartPole-v1"), ("acrobot", "Acrobot-v1")):
            ours, theirs = gymnasium.make(f"rle/{env_id}"), gymnasium.make(env_id)
            rng = np.random.default_rng(1)
            for seed in range(3):
                # Acrobot's reset observation: Gymnasium takes numpy's float32 cos and sin of the
                # float32 state, rle float64 ones rounded (data/gymnasium/README.md): within a ULP.
                first = [env.reset(seed=seed)[0] for env in (ours, theirs)]
                self.assertLessEqual(int(np.abs(first[0].view(np.int32) - first[1].view(np.int32)).max()), 1)
                done = False
                while not done:
                    a = int(rng.integers(ours.action_space.n))
                    mine, gyms = ours.step(a), theirs.step(a)
                    np.testing.assert_array_equal(mine[0], gyms[0])
                    self.assertEqual(mine[1:4], gyms[1:4])
                    done = mine[2] or mine[3]

    def test_make_vec_against_sync_vector_env(self):
        n = 6
        ours = rle.make_vec("cartpole", n)
        theirs = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make("CartPole-v1")] * n)
        np.testing.assert_array_equal(ours.reset(seed=2)[0], theirs.reset(seed=2)[0])
        rng = np.random.default_rng(2)
        for _ in range(1000):
            actions = rng.integers(2, size=n)
            a, b = ours.step(actions), theirs.step(actions)
            for x, y in zip(a[:4], b[:4]):
                np.testing.assert_array_equal(x, y)
            self.assertEqual(list(a[4]), list(b[4]))
            if a[4]:
                np.testing.assert_array_equal(a[4]["_final_observation"], b[4]["_final_observation"])
                for x, y in zip(a[4]["final_observation"], b[4]["final_observation"]):
                    self.assertTrue((x is None and y is None) or np.array_equal(x, y))


if __name__ == "__main__":
    unittest.main()
