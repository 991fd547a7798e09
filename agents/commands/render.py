r"""``vfl render``: run a policy in an env and write the rendered frames as a GIF / MP4 (or show them).

Examples::

    vfl render --out formation.gif --n-followers 3 --seconds 20        # PettingZoo formation env
    vfl render --policy random --maneuver weave --out one.gif --steps 200 --size 480x360
    vfl render --n-followers 2 --set noise_std=2 --set dropout=0.2     # no --out: a pygame window
    vfl render --policy observer --n-followers 3 --seconds 20 --stride 4 --size 560x420 \
        --out docs/media/formation.gif                                  # the README GIF

With one follower the Gymnasium env ``vfl_env/FollowTheLeader-v1`` runs; with more, the PettingZoo
``formation_v1`` parallel env, where the policy gets every follower's observation stacked
``(N, D)`` and answers ``(N, 2)`` actions.  Episodes that end are reset (the seed's generator goes
on), until the step budget is spent.  Env keywords that the policy spec needs
(``agents.policies.ENV_REQUIREMENTS``, e.g. ``leader_velocity="known"``) are set unless ``--set``
overrides them.  Every step is recorded into the trails; one frame in
``--stride`` is kept.
"""

from __future__ import annotations

import argparse
import ast
import importlib.util
import json
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["add_parser", "run"]

FORMATS = (".gif", ".mp4", ".png")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--size must look like 640x480, got {text!r}") from exc
    if w < 160 or h < 160:
        raise argparse.ArgumentTypeError(f"--size must be at least 160x160 pixels, got {text!r}")
    limit = _max_side()
    if w > limit or h > limit:
        raise argparse.ArgumentTypeError(
            f"--size must be at most {limit}x{limit} pixels (each frame is held in memory), got {text!r}; "
            "the environment variable VFL_RENDER_MAX_SIDE lifts the limit")
    return w, h


def _max_side() -> int:
    """The largest frame side ``--size`` accepts: 4096 pixels, or ``VFL_RENDER_MAX_SIDE``."""
    import os

    value = os.environ.get("VFL_RENDER_MAX_SIDE", "4096")
    try:
        return int(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"VFL_RENDER_MAX_SIDE must be an integer, got {value!r}") from exc


def _setting(text: str) -> tuple[str, Any]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set takes KEY=VALUE (a config keyword), got {text!r}")
    try:
        return key, ast.literal_eval(value)
    except (ValueError, SyntaxError):
        return key, value


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
        return value

    return parse


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "render", help="render a policy's run to a GIF/MP4, or show it in a window",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="\n\n".join(__doc__.split("\n\n")[1:]),
    )
    p.add_argument("--policy", default="random", metavar="SPEC",
                   help="policy spec for agents.policies.make_policy (default: random)")
    p.add_argument("--maneuver", default="paper", help="leader maneuver name (default: paper)")
    p.add_argument("--n-followers", type=_positive(int), default=1, metavar="N",
                   help="1: the Gymnasium env; more: the PettingZoo formation env (default: 1)")
    p.add_argument("--formation", default="chain", help="chain or wedge, for N > 1 (default: chain)")
    p.add_argument("--seed", type=int, default=0, help="reset seed (default: 0)")
    length = p.add_mutually_exclusive_group()
    length.add_argument("--steps", type=_positive(int), help="number of env steps")
    length.add_argument("--seconds", type=_positive(float),
                        help="simulated seconds (default: 20; steps = seconds / dt)")
    p.add_argument("--stride", type=_positive(int), default=None,
                   help="keep one frame in STRIDE steps (default: about 10 frames per simulated second)")
    p.add_argument("--fps", type=_positive(float), default=None,
                   help="playback frames per second (default: real time, 1 / (dt * stride))")
    p.add_argument("--size", type=_size, default=(640, 480), metavar="WxH",
                   help="frame size in pixels (default: 640x480)")
    p.add_argument("--agent", type=int, default=0, help="follower whose camera image is shown (default: 0)")
    p.add_argument("--set", type=_setting, action="append", default=[], metavar="KEY=VALUE",
                   help="an env config keyword, e.g. --set noise_std=2 (repeatable)")
    p.add_argument("--out", type=Path, default=None,
                   help="output file: .gif, .mp4 (needs imageio-ffmpeg) or .png (last frame); "
                        "omitted: show a pygame window")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="write a summary as JSON")
    p.add_argument("--no-progress", "--no-progress-bar", dest="no_progress",
                   action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _check_output(out: Path | None) -> str | None:
    """An error message for an output file that cannot be written, else None."""
    if out is None:
        return None
    from agents.paths import check_output_file

    try:
        check_output_file("--out", out)
    except ValueError as exc:
        return str(exc)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        return f"--out must end in one of {', '.join(FORMATS)}, got {str(out)!r}"
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        return 'writing .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg (or write a .gif)'
    return None


class _Runner:
    """Steps one env kind with a policy; ``step()`` returns whether an episode ended."""

    def __init__(self, args, render_mode: str):
        import gymnasium as gym

        import vfl_env
        from agents import policies

        # env keywords the spec needs (e.g. leader_velocity="known"), unless the user --set them
        needs = getattr(policies, "ENV_REQUIREMENTS", {}).get(args.policy, {})
        config = {**needs, "maneuver": args.maneuver, **dict(args.set), "render_mode": render_mode}
        self.multi = args.n_followers > 1
        if self.multi:
            self.env = vfl_env.formation_v1.parallel_env(
                n_followers=args.n_followers, formation=args.formation, **config)
            if not 0 <= args.agent < args.n_followers:
                raise ValueError(f"--agent must be in 0..{args.n_followers - 1}, got {args.agent}")
            self.env.render_agent = args.agent
        else:
            if args.agent != 0:
                raise ValueError(f"--agent must be 0 with one follower, got {args.agent}")
            self.env = gym.make("vfl_env/FollowTheLeader-v1", **config)
        self.world = self.env.unwrapped.world
        self.policy = policies.make_policy(args.policy, self.env)
        self.seed = args.seed
        self.episodes = 0
        self.errors: list[float] = []
        self.reset()

    def reset(self) -> None:
        seed = self.seed if self.episodes == 0 else None
        self.episodes += 1
        obs, _ = self.env.reset(seed=seed)
        self.state = None
        if self.multi:
            self.obs = np.stack([obs[a] for a in self.env.possible_agents])
            self.start = np.ones(len(self.obs), dtype=bool)
        else:
            self.obs, self.start = obs, np.ones(1, dtype=bool)

    def step(self) -> bool:
        action, self.state = self.policy.predict(self.obs, state=self.state, episode_start=self.start,
                                                 deterministic=True)
        self.start = np.zeros_like(self.start)
        action = np.asarray(action, dtype=np.float32)
        if self.multi:
            names = self.env.possible_agents
            acts = {a: action[names.index(a)] for a in self.env.agents}
            obs, _, _, _, infos = self.env.step(acts)
            for a, o in obs.items():
                self.obs[names.index(a)] = o
            self.errors += [float(i["formation_error"]) for i in infos.values()]
            return not self.env.agents
        self.obs, _, terminated, truncated, info = self.env.step(action)
        self.errors.append(float(info["formation_error"]))
        return bool(terminated or truncated)


def run(args: argparse.Namespace) -> int:
    problem = _check_output(args.out)
    if problem is None and args.json is not None:
        from agents.paths import check_output_file

        try:
            check_output_file("--json", args.json)
        except ValueError as exc:
            problem = str(exc)
    if problem:
        print(f"vfl render: error: {problem}")
        return 2
    from tqdm.auto import tqdm

    from vfl_env.render import configure

    mode = "rgb_array" if args.out is not None else "human"
    try:
        runner = _Runner(args, mode)
    except (ValueError, TypeError) as exc:
        print(f"vfl render: error: {exc}")
        return 2
    dt = runner.env.unwrapped.config.dt
    steps = args.steps if args.steps is not None else max(1, round((args.seconds or 20.0) / dt))
    stride = args.stride or max(1, round(0.1 / dt))
    fps = args.fps or 1.0 / (dt * stride)
    n = args.n_followers
    followers = f"{n} followers, {args.formation}" if n > 1 else "1 follower"
    caption = f"policy: {args.policy}   leader: {args.maneuver}   {followers}"
    renderer = configure(runner.env, *args.size, fps=fps if mode == "human" else None, caption=caption)
    frames: list[np.ndarray] = []

    def capture() -> None:
        frame = runner.env.render()
        if frame is not None:
            frames.append(frame)

    capture()
    for k in tqdm(range(1, steps + 1), desc="vfl render", unit="step", disable=args.no_progress):
        ended = runner.step()
        if k % stride == 0 or k == steps:
            capture()
        else:
            renderer.record(runner.world)
        if ended and k < steps:
            runner.reset()
    runner.env.close()
    if args.out is not None:
        _write(args.out, frames, fps)
        print(f"wrote {args.out} ({len(frames)} frames, {args.out.stat().st_size / 1024:.0f} KiB)")
    if args.json is not None:
        summary = {"out": None if args.out is None else str(args.out), "frames": len(frames),
                   "steps": steps, "stride": stride, "fps": fps, "size": list(args.size),
                   "episodes": runner.episodes, "policy": args.policy, "maneuver": args.maneuver,
                   "n_followers": args.n_followers, "seed": args.seed,
                   "mean_formation_error": float(np.nanmean(runner.errors)) if runner.errors else None}
        from agents.paths import write_text

        write_text(args.json, json.dumps(summary, indent=2) + "\n")
    return 0


def _write(out: Path, frames: list[np.ndarray], fps: float) -> None:
    """Write the frames to ``out`` atomically (a temp file with the same suffix, then renamed)."""
    from agents.paths import atomic_path

    with atomic_path(out) as tmp:
        _write_to(tmp, out.suffix.lower(), frames, fps)


def _write_to(out: Path, suffix: str, frames: list[np.ndarray], fps: float) -> None:
    if suffix == ".gif":
        _write_gif(out, frames, fps)
        return
    import imageio.v3 as iio

    if suffix == ".png":
        iio.imwrite(out, frames[-1])
    else:
        iio.imwrite(out, np.stack(frames), extension=".mp4", fps=fps, codec="libx264", macro_block_size=1)


def _write_gif(out: Path, frames: list[np.ndarray], fps: float, colors: int = 256) -> None:
    """One palette for all frames (from a sample of them), no dithering: smaller and steadier."""
    from PIL import Image

    sample = frames[:: max(1, len(frames) // 8)][:8]
    palette = Image.fromarray(np.concatenate(sample, axis=0)).quantize(
        colors=colors, method=Image.Quantize.MEDIANCUT)
    images = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:],
                   duration=int(round(1000.0 / fps)), loop=0, optimize=False)
