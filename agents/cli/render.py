r"""``vfl render``: run a policy in an env and write the rendered frames as a GIF / MP4 (or show them).

Examples::

    vfl render --policy observer --out formation.gif --n-followers 3 --seconds 20  # formation env
    vfl render --policy random --maneuver weave --out one.gif --steps 200 --size 480x360
    vfl render --n-followers 2 --set noise_std=2 --set dropout=0.2     # no --out: a pygame window
    vfl render --maneuver mymod:zigzag --agent follower_1 --n-followers 2 --out mine.gif
    vfl render --policy observer --n-followers 3 --seconds 20 --stride 4 --size 560x420 \
        --out docs/media/formation.gif                                  # the README GIF

With one follower the Gymnasium env ``vfl_env/FollowTheLeader-v1`` runs; with more, the formation
env (``FormationVectorEnv``, one copy: step for step the PettingZoo ``formation_v1`` parallel env),
where the policy gets every follower's observation stacked ``(N, D)`` and answers ``(N, 2)``
actions; both as one row of the batched rollout, ``agents.common.rollout``.  Episodes that end are
reset (the seed's generator goes on), until the step budget is spent; each reset is marked on the
frames for about a second by a banner ("episode 2: reset after lost sight") and listed under
``resets`` in the ``--json`` summary.
Bounds (each refused before the run, each lifted by an environment variable): at most 1,000,000
steps (``VFL_RENDER_MAX_STEPS``) and at most 1024 MiB of kept frames, frames x width x height x 3
bytes (``VFL_RENDER_MAX_MB``; at 640x480 that is 1024 * 2**20 / (640 * 480 * 3) = 1165 frames, about
two minutes of simulated time at the default stride of 0.1 s); ``--size`` at most 4096 a side
(``VFL_RENDER_MAX_SIDE``).
Env keywords that the policy spec needs (``agents.benchmark.harness.policy_env_keywords``, e.g.
``leader_velocity="known"``) are set unless ``--set`` overrides them.  Every step is recorded into
the trails; one frame in ``--stride`` is kept (a ``.png`` keeps only the last).  Without ``--out``
a pygame window needs a display: on a headless machine give ``--out``.

(Over ~400 lines: one command: its arguments, their bounds (checked before any work) and the frames'
writing.)
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import sys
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


def _env_limit(name: str, default: int) -> int:
    """A bound of this command: ``default``, or the environment variable ``name`` (an integer >= 1)."""
    from agents.common.limits import env_limit

    try:
        return env_limit(name, default, integer=True)
    except ValueError as exc:
        _fail(str(exc))


def _check_length(args, steps: int, stride: int, dt: float, still: bool) -> None:
    """Refuse a run longer than ``VFL_RENDER_MAX_STEPS`` steps, or one whose kept frames would take
    more than ``VFL_RENDER_MAX_MB`` MiB of memory, before it starts."""
    given = (f"--steps {args.steps}" if args.steps is not None else f"--seconds {args.seconds:g}"
             if args.seconds is not None else "the default 20 s")
    max_steps = _env_limit("VFL_RENDER_MAX_STEPS", 1_000_000)
    if steps > max_steps:
        _fail(f"{given} is {steps} steps of dt = {dt:g} s; vfl render runs at most {max_steps} steps "
              "(the environment variable VFL_RENDER_MAX_STEPS lifts the limit)")
    if args.out is None or still:
        return
    frames = steps // stride + 2
    w, h = args.size
    mib = frames * w * h * 3 / 2**20
    max_mib = _env_limit("VFL_RENDER_MAX_MB", 1024)
    if mib > max_mib:
        _fail(f"{given} keeps {frames} frames of {w}x{h} in memory ({mib:.0f} MiB, one in --stride {stride} "
              f"steps); at most {max_mib} MiB (the environment variable VFL_RENDER_MAX_MB lifts the limit): "
              "give a larger --stride, a smaller --size or a shorter run")


def _max_side() -> int:
    """The largest frame side ``--size`` accepts: 4096 pixels, or ``VFL_RENDER_MAX_SIDE``."""
    import os

    value = os.environ.get("VFL_RENDER_MAX_SIDE", "4096")
    try:
        return int(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"VFL_RENDER_MAX_SIDE must be an integer, got {value!r}") from exc


def _positive(kind):
    def parse(text: str):
        value = kind(text)
        if not value > 0:
            raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
        if value == float("inf"):
            raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
        return value

    return parse


def add_parser(subparsers) -> argparse.ArgumentParser:
    from agents.cli.options import SET_HELP, policy_help

    p = subparsers.add_parser(
        "render", help="render a policy's run to a GIF/MP4/PNG, or show it in a window",
        description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="\n\n".join(__doc__.split("\n\n")[1:]),
    )
    p.add_argument("--policy", default="random", metavar="SPEC",
                   help=f"the follower's policy: {policy_help()} (default: random)")
    p.add_argument("--maneuver", default="paper", metavar="SPEC",
                   help=f"leader maneuver: a built-in name ({', '.join(_maneuver_names())}), module:function "
                        "or path/to/file.py:function for your own t -> (v, w) (default: paper)")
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
    p.add_argument("--agent", default="0", metavar="AGENT",
                   help="follower whose camera image is shown: an agent name (follower_0, follower_1, ... "
                        "as the PettingZoo env names them) or an index (default: 0)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help=f"an env config keyword, e.g. --set noise_std=2 ({SET_HELP})")
    p.add_argument("--out", type=Path, default=None,
                   help="output file: .gif, .mp4 (needs imageio-ffmpeg) or .png (the last frame only); "
                        "omitted: show a pygame window (needs a display)")
    p.add_argument("--json", type=Path, default=None, metavar="PATH", help="write a summary as JSON")
    p.add_argument("--no-progress", "--no-progress-bar", dest="no_progress",
                   action="store_true", help="no progress bar")
    p.set_defaults(func=run)
    return p


def _maneuver_names() -> list[str]:
    from vfl_env.sim.maneuvers import MANEUVERS

    return sorted(MANEUVERS)


def _fail(message: str):
    raise SystemExit(f"vfl render: error: {message}")


def _check_output(out: Path | None) -> str | None:
    """An error message for an output file that cannot be written, else None."""
    if out is None:
        return None
    from agents.common.paths import check_output_file

    try:
        check_output_file("--out", out)
    except ValueError as exc:
        return str(exc)
    suffix = out.suffix.lower()
    if suffix not in FORMATS:
        return f"--out must end in one of {', '.join(FORMATS)}, got {str(out)!r}"
    if suffix in (".png", ".mp4") and importlib.util.find_spec("imageio") is None:
        from agents.cli.extras import install_hint

        return f'writing {suffix} needs imageio, not installed: {install_hint("render")} (or write a .gif)'
    if suffix == ".mp4" and importlib.util.find_spec("imageio_ffmpeg") is None:
        return 'writing .mp4 needs imageio-ffmpeg: pip install imageio-ffmpeg (or write a .gif)'
    return None


def headless_reason(environ=None, platform: str | None = None) -> str | None:
    """Why a pygame window cannot be shown here (None: it can): SDL's dummy/offscreen video driver,
    or Linux without ``DISPLAY`` and ``WAYLAND_DISPLAY``."""
    environ = os.environ if environ is None else environ
    platform = sys.platform if platform is None else platform
    driver = environ.get("SDL_VIDEODRIVER", "").lower()
    if driver in ("dummy", "offscreen"):
        return f"SDL_VIDEODRIVER={driver} shows nothing"
    if platform.startswith("linux") and driver not in ("kmsdrm", "fbcon", "directfb") and not (
            environ.get("DISPLAY") or environ.get("WAYLAND_DISPLAY")):
        return "no display (neither DISPLAY nor WAYLAND_DISPLAY is set)"
    return None


def parse_agent(text: str, n_followers: int) -> int:
    """The follower index of ``--agent`` given as ``follower_i`` or ``i``; a bad one is a ValueError
    naming what is allowed."""
    names = [f"follower_{i}" for i in range(n_followers)]
    word = str(text).strip()
    if word in names:
        return names.index(word)
    if word.lstrip("+").isdigit() and int(word) < n_followers:
        return int(word)
    allowed = f"{names[0]} or 0" if n_followers == 1 else (
        f"one of {names[0]} .. {names[-1]} or an index 0..{n_followers - 1}")
    many = f"{n_followers} followers" if n_followers > 1 else "one follower"
    raise ValueError(f"--agent must be {allowed} (with {many}), got {text!r}")


class _Skipping:
    """The policy as the render runs it: actions as float32, and not asked at all in an env's reset
    step (NEXT_STEP autoreset: the step after an episode ends only resets it, its action ignored), so
    that a policy's own random stream or state sees exactly one call per step that moves."""

    def __init__(self, policy: Any):
        self.policy, self.skip, self.resetting = policy, False, False

    def predict(self, observation, state=None, episode_start=None, deterministic: bool = True):
        if self.skip:
            self.skip = False
            return np.zeros((len(observation), 2), dtype=np.float32), state
        action, state = self.policy.predict(observation, state=state, episode_start=episode_start,
                                            deterministic=deterministic)
        return np.asarray(action, dtype=np.float32), state


class _Runner:
    """One env row (the Gymnasium env's vector form, or a FormationVectorEnv copy for N > 1) driven by
    the policy as one fixed-step rollout (:func:`agents.common.rollout.rollout`, NEXT_STEP autoresets:
    an episode that ends restarts, the seed's stream going on).  :meth:`run` calls ``started(env)``
    once after the first reset and ``moved(step, k, reset)`` after each of the ``steps`` steps that
    move (k = 1, 2, ...; an env's reset step is not one), ``reset`` True when the episode ended in it
    and another begins (:attr:`episodes` counts them; :attr:`end_reason` then says why it ended:
    ``lost_sight``, ``collision``, ``parent_lost`` or ``time_limit``)."""

    def __init__(self, args, render_mode: str, settings: dict[str, Any], maneuver: Any, agent: int):
        from agents.benchmark.harness import policy_env_keywords
        from vfl_env.sim.config import make_config

        # env keywords the spec needs (e.g. leader_velocity="known"), unless the user --set them
        config = {**policy_env_keywords(args.policy), "maneuver": maneuver, **settings,
                  "render_mode": render_mode}
        self.multi = args.n_followers > 1
        if self.multi:
            config.update(n_followers=args.n_followers, formation=args.formation)
        self.world_config = make_config(**config)  # a bad --set says so here, before any work
        self.config = {**config, "render_env_index": 0, **({"render_agent": agent} if self.multi else {})}
        self.spec, self.seed = args.policy, args.seed
        self.dt = float(self.world_config.dt)
        self.episodes = 1
        self.end_reason = ""
        self.errors: list[float] = []
        self.moved_steps = 0

    def _ended(self, info: dict, followers: np.ndarray) -> None:
        from agents.benchmark.harness import end_reason_name

        for i in followers:
            if not self.end_reason or self.end_reason == "time_limit":
                self.end_reason = end_reason_name(info["end_reason"].reshape(-1)[i]) or "time_limit"

    def run(self, steps: int, started, moved) -> None:
        """The rollout (see the class docstring); a ValueError of the env or the policy passes through."""
        from agents.common.rollout import Group, rollout
        from agents.policies import registry as policies

        wrapped: list[_Skipping] = []
        live = np.ones(self.world_config.n_followers, dtype=bool)  # the followers of this episode still live

        def build(env):
            wrapped.append(_Skipping(policies.make_policy(self.spec, env)))
            return wrapped[0]

        def callback(step) -> bool:
            if step.k == 0:
                started(step.env)
                return False
            if wrapped[0].resetting:  # the env's reset step: nothing moved, every follower live again
                wrapped[0].resetting = False
                live[:] = True
                return False
            self.moved_steps += 1
            after = (step.info["agent_mask"][0] if self.multi
                     else ~(step.terminated | step.truncated).reshape(-1))  # live after this step
            self.errors += [float(e) for e in step.info["formation_error"].reshape(-1)[live]]
            self._ended(step.info, np.flatnonzero(live & ~after))
            live[:] = after
            reset = not live.any() and self.moved_steps < steps
            if reset:  # NEXT_STEP: the next env step resets this row; the policy is not asked
                self.episodes += 1
                wrapped[0].skip = wrapped[0].resetting = True
            moved(step, self.moved_steps, reset)
            if reset:
                self.end_reason = ""
            return self.moved_steps >= steps

        rollout(build, [Group(self.config, [self.seed])], steps=2 * steps, record=(), callback=callback)


def _check_config_keys(settings: dict[str, Any]) -> None:
    """Refuse a ``--set`` key that is not an env config keyword (or has a flag of its own)."""
    from vfl_env.sim.config import CONFIG_KEYWORDS

    flags = {"n_followers": "--n-followers", "formation": "--formation", "render_mode": "--out"}
    known = sorted(set(CONFIG_KEYWORDS) - set(flags) - {"maneuver"})
    for key in settings:
        if key in flags:
            _fail(f"give {key} as {flags[key]}, not --set {key}=...")
        if key not in known:
            _fail(f"--set {key}=...: {key!r} is not an env config keyword; known: {', '.join(known)}")


def _prepare(args) -> tuple[dict[str, Any], str, Any, int]:
    """Every check that needs no env: outputs, display, ``--set``, ``--maneuver``, ``--agent``;
    one-line errors.  Returns the settings, the maneuver's label and maneuver, the agent's index."""
    problem = _check_output(args.out)
    if problem is None and args.json is not None:
        from agents.common.paths import check_distinct, check_output_file

        try:
            check_output_file("--json", args.json)
            check_distinct({"--out": args.out, "--json": args.json})
        except ValueError as exc:
            problem = str(exc)
    if problem:
        _fail(problem)
    if not 0 <= args.seed < 2**63:
        _fail(f"--seed must be an integer in [0, 2**63 - 1] (the rollout's tables hold seeds as 64-bit "
              f"signed integers; the envs themselves take any seed), got {args.seed}")
    if args.out is None:
        reason = headless_reason()
        if reason:
            _fail(f"cannot show a window: {reason}; give --out FILE.gif, FILE.mp4 or FILE.png to write "
                  "the frames to a file instead")
    from agents.benchmark.harness import resolve_maneuver
    from agents.cli.options import parse_settings

    try:
        settings = parse_settings(args.set, flag="--set")
        if "maneuver" in settings:
            _fail("give the leader's maneuver as --maneuver SPEC, not --set maneuver=...")
        _check_config_keys(settings)
        if args.n_followers == 1 and args.formation != "chain":
            _fail(f"--formation {args.formation} needs --n-followers > 1 (one follower has no formation)")
        name, maneuver = resolve_maneuver(args.maneuver)
        agent = parse_agent(args.agent, args.n_followers)
    except ValueError as exc:
        _fail(str(exc))
    if not isinstance(maneuver, str):  # a custom maneuver is labelled by its function's name
        name = getattr(maneuver, "__name__", None) or name
    return settings, name, maneuver, agent


def run(args: argparse.Namespace) -> int:
    """(Over ~60 lines: the command's steps in order (check, build, roll out, draw, write), each a
    call.)"""
    settings, maneuver_name, maneuver, agent = _prepare(args)
    from tqdm.auto import tqdm

    from vfl_env.render import configure

    mode = "rgb_array" if args.out is not None else "human"
    try:
        runner = _Runner(args, mode, settings, maneuver, agent)
    except (ValueError, TypeError) as exc:
        _fail(str(exc))
    dt = runner.dt
    steps = args.steps if args.steps is not None else max(1, round((args.seconds or 20.0) / dt))
    stride = args.stride or max(1, round(0.1 / dt))
    fps = args.fps or 1.0 / (dt * stride)
    still = args.out is not None and args.out.suffix.lower() == ".png"
    _check_length(args, steps, stride, dt, still)
    if not still and args.out is not None and not 0.01 <= fps <= 1000:
        source = "--fps" if args.fps else f"1 / (dt * --stride) with dt = {dt:g} s, --stride {stride}"
        _fail(f"playback must be 0.01 to 1000 frames per second (a GIF frame lasts 10 ms to 655 s), got "
              f"{fps:g} ({source})")
    n = args.n_followers
    followers = f"{n} followers, {args.formation}" if n > 1 else "1 follower"
    from agents.policies.specs import parse_spec

    caption = f"policy: {parse_spec(args.policy).name}   leader: {maneuver_name}   {followers}"
    frames: list[np.ndarray] = []
    resets: list[dict[str, Any]] = []
    banner_frames = max(1, round(fps))  # the reset banner stays about one second of playback
    view: dict[str, Any] = {"banner_left": 0}

    def capture(env) -> None:
        renderer = view["renderer"]
        renderer.banner = resets[-1]["banner"] if view["banner_left"] > 0 else None
        view["banner_left"] -= 1
        frame = env.render()
        if frame is not None:
            frames.append(frame)

    def started(env) -> None:
        view["renderer"] = configure(env, *args.size, fps=fps if mode == "human" else None, caption=caption)
        if not still:
            capture(env)

    bar = tqdm(total=steps, desc="vfl render", unit="step", disable=args.no_progress)

    def moved(step, k: int, reset: bool) -> None:
        bar.update(1)
        if k == steps or (k % stride == 0 and not still):
            capture(step.env)
        else:
            view["renderer"].record(step.env.world)
        if reset:
            after = runner.end_reason
            resets.append({"step": k, "t": round(k * dt, 6), "episode": runner.episodes, "after": after,
                           "frame": None if still else len(frames),
                           "banner": f"episode {runner.episodes}: episode {runner.episodes - 1} ended "
                                     f"({after.replace('_', ' ')}) at t = {k * dt:.1f} s"})
            view["banner_left"] = banner_frames

    try:
        runner.run(steps, started, moved)
    except ValueError as exc:  # the policy broke the protocol, or a maneuver went non-finite
        if "renderer" not in view:  # before the first step: building the env or the policy
            _fail(str(exc))
        _fail(f"at step {runner.moved_steps + 1}: {exc}")
    finally:
        bar.close()
    _report(args, runner, frames, resets, {"steps": steps, "stride": stride, "fps": fps, "still": still},
            maneuver_name, agent)
    return 0


def _report(args, runner: _Runner, frames: list[np.ndarray], resets: list[dict[str, Any]],
            run: dict[str, Any], maneuver_name: str, agent: int) -> None:
    """Write ``--out`` (the frames) and ``--json`` (the summary); say what was written."""
    from agents.common.text import plural

    steps, still = run["steps"], run["still"]
    if args.out is not None:
        _write(args.out, frames, run["fps"])
        size = f"{args.out.stat().st_size / 1024:.0f} KiB"
        what = (f"1 frame: the last, after {plural(steps, 'step')}" if still
                else f"{plural(len(frames), 'frame')} of {plural(steps, 'step')}")
        episodes = f", {plural(runner.episodes, 'episode')}" if runner.episodes > 1 else ""
        print(f"wrote {args.out} ({what}{episodes}, {size})")
    if args.json is not None:
        summary = {"out": None if args.out is None else str(args.out), "frames": len(frames),
                   "steps": steps, "stride": None if still else run["stride"],
                   "fps": None if still else run["fps"],
                   "size": list(args.size), "episodes": runner.episodes,
                   "resets": [{k: v for k, v in r.items() if k != "banner"} for r in resets],
                   "policy": args.policy, "maneuver": maneuver_name,
                   "n_followers": args.n_followers, "agent": f"follower_{agent}",
                   "seed": args.seed,
                   "mean_formation_error": float(np.nanmean(runner.errors)) if runner.errors else None}
        from agents.common.paths import write_json

        write_json(args.json, summary, indent=2)


def _write(out: Path, frames: list[np.ndarray], fps: float) -> None:
    """Write the frames to ``out`` atomically (a temp file with the same suffix, then renamed)."""
    from agents.common.paths import atomic_path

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
