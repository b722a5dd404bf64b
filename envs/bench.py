"""Steps and frames per second of ``forceplan/BaxterForceSequence-v3`` (``python -m forceplan.envs.bench``).

Prints the rate with random actions (one check per step) and with random
masked actions (the stable choices of every force, one batched check per
episode), resets included, and the time of an ``rgb_array`` frame (one renderer reused).
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from forceplan.envs import ENV_ID


def steps_per_second(masked: bool, seconds: float = 5.0, seed: int = 0, **kwargs) -> float:
    """Environment steps per second in this process over ``seconds`` of wall time."""
    env = gym.make(ENV_ID, **kwargs).unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    n, t0 = 0, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        if masked:
            ok = np.flatnonzero(env.action_masks())
            a = int(rng.choice(ok)) if len(ok) else 0
        else:
            a = int(rng.integers(env.action_space.n))
        _, _, done, _, _ = env.step(a)
        n += 1
        if done:
            env.reset()
    return n / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--seconds", type=float, default=5.0)
    a = p.parse_args()
    # warm the per-process caches outside the timing: IK and slots (make), the slot
    # pairs' tables and family polytopes (the first mask; loaded from disk when cached)
    warm = gym.make(ENV_ID).unwrapped
    warm.reset(seed=0)
    warm.action_masks()
    print(f"random actions:        {steps_per_second(False, a.seconds):8.0f} steps/s")
    print(f"masked random actions: {steps_per_second(True, a.seconds):8.0f} steps/s")
    first, rest = render_seconds()
    print(f"rgb_array frames:      {first:8.3f} s the first, {rest:.3f} s each after (median)")


def render_seconds(frames: int = 10, seed: int = 0) -> tuple[float, float]:
    """Seconds of the first ``rgb_array`` frame and the median of the next ``frames``."""
    env = gym.make(ENV_ID, render_mode="rgb_array").unwrapped
    env.reset(seed=seed)
    t = time.perf_counter()
    env.render()
    first = time.perf_counter() - t
    ts = []
    for _ in range(frames):
        t = time.perf_counter()
        env.render()
        ts.append(time.perf_counter() - t)
        _, _, done, _, _ = env.step(0)
        if done:
            env.reset()
    env.close()
    return first, float(np.median(ts))


if __name__ == "__main__":
    main()
