"""CartPole-v1 written in Python, as Gymnasium 0.29.1's cartpole.py computes it (its equations, numpy's
PCG64 generator seeded through SeedSequence), with neither gymnasium nor rle imported: the object
the python environment plugin hosts in tests/python/test_rle.py. fail_at=N raises in the Nth step;
action_space="box" and observation_space="discrete" give spaces the plugin refuses; render_mode="rgb_array" draws a 60 x 40 frame
(the cart as a bar of its own colour)."""
import math
import types

import numpy as np


class Discrete:
    def __init__(self, n):
        self.n, self.start = n, 0


class Box:
    def __init__(self, low, high):
        self.low, self.high = np.asarray(low, dtype=np.float32), np.asarray(high, dtype=np.float32)
        self.shape = self.low.shape


class CartPole:
    gravity, masscart, masspole, length, force_mag, tau = 9.8, 1.0, 0.1, 0.5, 10.0, 0.02
    theta_threshold_radians, x_threshold = 12 * 2 * math.pi / 360, 2.4
    spec = types.SimpleNamespace(id="CartPole-v1", max_episode_steps=500, reward_threshold=475.0)
    metadata = {"render_modes": ["rgb_array"]}

    def __init__(self, fail_at=0, action_space="discrete", observation_space="box", render_mode=None):
        self.render_mode = render_mode
        self.total_mass = self.masspole + self.masscart
        self.polemass_length = self.masspole * self.length
        big = np.finfo(np.float32).max
        high = np.array([self.x_threshold * 2, big, self.theta_threshold_radians * 2, big], dtype=np.float32)
        self.observation_space = Box(-high, high) if observation_space == "box" else Discrete(4)
        self.action_space = Discrete(2) if action_space == "discrete" else Box([-1.0], [1.0])
        self.fail_at, self.steps = fail_at, 0
        self.np_random = np.random.Generator(np.random.PCG64(np.random.SeedSequence()))
        self.state = None

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            self.np_random = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))
        self.state = self.np_random.uniform(low=-0.05, high=0.05, size=(4,))
        return np.array(self.state, dtype=np.float32), {}

    def step(self, action):
        self.steps += 1
        if self.steps == self.fail_at:
            raise ValueError(f"failing at step {self.steps}, as asked")
        x, x_dot, theta, theta_dot = self.state
        force = self.force_mag if action == 1 else -self.force_mag
        costheta, sintheta = math.cos(theta), math.sin(theta)
        temp = (force + self.polemass_length * theta_dot**2 * sintheta) / self.total_mass
        thetaacc = (self.gravity * sintheta - costheta * temp) / (
            self.length * (4.0 / 3.0 - self.masspole * costheta**2 / self.total_mass))
        xacc = temp - self.polemass_length * thetaacc * costheta / self.total_mass
        x = x + self.tau * x_dot
        x_dot = x_dot + self.tau * xacc
        theta = theta + self.tau * theta_dot
        theta_dot = theta_dot + self.tau * thetaacc
        self.state = (x, x_dot, theta, theta_dot)
        terminated = bool(x < -self.x_threshold or x > self.x_threshold
                          or theta < -self.theta_threshold_radians or theta > self.theta_threshold_radians)
        return np.array(self.state, dtype=np.float32), 1.0, terminated, False, {}

    def render(self):
        frame = np.full((40, 60, 3), 255, dtype=np.uint8)
        cart = int(30 + 10 * self.state[0])
        frame[20:30, cart - 4:cart + 4] = (30, 90, 200)
        frame[5, :] = (0, 0, 0)
        return frame
