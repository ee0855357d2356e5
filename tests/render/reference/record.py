#!/usr/bin/env python3
"""Records Gymnasium 0.29.1's own rgb_array frames for tests/render (see README.md here).

Usage: PYTHONPATH=GYMNASIUM_SOURCE[:PYBOX2D] python3 record.py [--only CASE...] [OUT_DIR]

Writes OUT_DIR/cases.csv (default: this script's folder), every case's row, and the PNG of each
case (of the cases named with --only: PYBOX2D is needed for the LunarLander ones alone).
"""
import argparse
import csv
import math
import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pygame  # noqa: E402

assert gym.__version__ == "0.29.1", gym.__version__

# Classic control: the state set through env.unwrapped.state after reset(seed=0).
STATES = [
    ("cartpole_centre", "CartPole-v1", [0.0, 0.0, 0.0, 0.0]),
    ("cartpole_right", "CartPole-v1", [1.0, 0.5, 0.2, 0.0]),
    ("cartpole_left", "CartPole-v1", [-1.8, 0.0, -0.15, 0.0]),
    ("acrobot_rest", "Acrobot-v1", [0.0, 0.0, 0.0, 0.0]),
    ("acrobot_bent", "Acrobot-v1", [1.0, -0.5, 0.0, 0.0]),
    ("acrobot_high", "Acrobot-v1", [2.5, 1.2, 0.0, 0.0]),
    ("mountaincar_valley", "MountainCar-v0", [-0.5, 0.0]),
    ("mountaincar_left", "MountainCar-v0", [-1.1, 0.02]),
    ("mountaincar_goal", "MountainCar-v0", [0.48, 0.01]),
    ("mountaincarcontinuous_valley", "MountainCarContinuous-v0", [-0.55, 0.0]),
    ("mountaincarcontinuous_right", "MountainCarContinuous-v0", [0.3, -0.01]),
    # Pendulum's state (theta, theta_dot); its torque arrow is drawn only after a step (last_u).
    ("pendulum_up", "Pendulum-v1", [0.0, 0.0]),
    ("pendulum_down", "Pendulum-v1", [3.14159, 0.0]),
    ("pendulum_side", "Pendulum-v1", [1.2, -2.0]),
]
# LunarLander-v2: reset(seed), then the actions; rendered after the reset and after every step
# (as a video recorder does), the last frame kept. Early steps only: the lander's pose on Box2D
# 2.3 (pybox2d) and 2.4 (rle) agrees to far below a pixel until the legs touch the ground.
EPISODES = [
    ("lunar_reset", 0, []),
    ("lunar_main_engine", 1, [0] * 20 + [2] * 6),
    ("lunar_side_engines", 2, [0] * 15 + [1, 1, 1, 3, 3, 3, 2, 2, 0, 1]),
    ("lunar_falling", 3, [0] * 40),
]


def save(frame, path):
    surface = pygame.surfarray.make_surface(np.ascontiguousarray(np.transpose(frame, (1, 0, 2))))
    pygame.image.save(surface, path)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--only", nargs="*", help="the cases whose PNG to write (default: all)")
    parser.add_argument("out", nargs="?", default=os.path.dirname(os.path.abspath(__file__)))
    args = parser.parse_args()
    out, chosen = args.out, (lambda name: args.only is None or name in args.only)
    rows = []
    for name, env_id, state in STATES:
        rows.append([name, env_id, "state", " ".join(repr(v) for v in state)])
        if not chosen(name):
            continue
        env = gym.make(env_id, render_mode="rgb_array")
        env.reset(seed=0)
        env.unwrapped.state = np.array(state, dtype=np.float64)
        save(env.render(), os.path.join(out, name + ".png"))
        env.close()
    for name, seed, actions in EPISODES:
        rows.append([name, "LunarLander-v2", "seed_actions", f"{seed} " + " ".join(map(str, actions))])
        if not chosen(name):
            continue
        env = gym.make("LunarLander-v2", render_mode="rgb_array")
        env.reset(seed=seed)
        frame = env.render()
        for a in actions:
            env.step(a)
            frame = env.render()
        save(frame, os.path.join(out, name + ".png"))
        env.close()
    with open(os.path.join(out, "cases.csv"), "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["case", "env", "kind", "values"])
        w.writerows(rows)


if __name__ == "__main__":
    main()
