"""The docs site's env pages, one per env kind, generated from the envs themselves.

``make docs-envs`` (``python -m agents.tools.env_pages``) writes ``docs/envs/{single,vector,parallel,
formation_vector}.md``: Gymnasium-style pages (facts, action space, observation space and its entries
with units, reward, episode end, arguments, version history).  Every table is computed here from the
code: the spaces of an env built by the line the page shows, ``observation_names`` and
``observation_bounds`` over every ``sensing`` x ``leader_velocity``, one step's reward and
``info["end_reason"]`` types, :class:`vfl_env.EndReason` and ``TERMINATING``, the constructor's
signature and :class:`vfl_env.sim.WorldConfig`'s fields with their defaults and attribute docstrings.
The prose comes from the env classes' docstrings (their ``## Section`` parts, reST made Markdown by
:mod:`agents.tools.docstrings`); a kind whose docstring has no such section takes the single env's.
``tests/agents/tools/test_env_pages.py`` checks that the committed pages are what this module makes
now, so they cannot drift from the envs.

    python -m agents.tools.env_pages                # writes docs/envs/*.md
    python -m agents.tools.env_pages --check        # exit 1, naming the pages that differ

What the code cannot say (what an action entry or an observation entry means, and its unit) is in
:data:`ACTION_ENTRIES`, :data:`OBSERVATION_ENTRIES` and :data:`ARGUMENTS` below; an entry, or a
constructor argument, that the envs have and these tables lack is an error, not a gap in a page.

(Over ~400 lines: one generator: each section of an env page and the refusal of what a page does not
document.)
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.tools.docstrings import replace_tables, rst_to_markdown, sections, table_cell

__all__ = ["KINDS", "ACTION_ENTRIES", "OBSERVATION_ENTRIES", "ARGUMENTS", "EnvKind", "page", "pages",
           "write_pages", "main"]

#: the folder of the pages, relative to the repository
OUT = Path("docs/envs")
_ROOT = Path(__file__).resolve().parents[2]

#: each action entry: (name, what it commands, the config field that scales it, unit)
ACTION_ENTRIES = (
    ("a_v", "forward speed command v = a_v v_max", "v_max", "m/s"),
    ("a_w", "turn-rate command w = a_w w_max", "w_max", "rad/s"),
)

#: each observation entry the envs can have: (meaning, unit)
OBSERVATION_ENTRIES = {
    "p1": ("leader's (parent's) axle in the unwarped image plane, first coordinate",
           "image plane (m / zeta)"),
    "p2": ("leader's (parent's) axle in the unwarped image plane, second coordinate",
           "image plane (m / zeta)"),
    "phi": ("image orientation of the leader's marker pair", "rad"),
    "u_axle": ("raw panoramic image of the leader's axle marker, first coordinate", "calibrated image"),
    "v_axle": ("raw panoramic image of the leader's axle marker, second coordinate", "calibrated image"),
    "u_front": ("raw panoramic image of the leader's front marker, first coordinate", "calibrated image"),
    "v_front": ("raw panoramic image of the leader's front marker, second coordinate", "calibrated image"),
    "v_leader": ("the parent's speed (the leader's command, clipped to the bound)", "m/s"),
    "w_leader": ("the parent's turn rate (the leader's command, clipped to the bound)", "rad/s"),
    "p1_star": ("the desired slot p*, first coordinate", "image plane (m / zeta)"),
    "p2_star": ("the desired slot p*, second coordinate", "image plane (m / zeta)"),
}

#: each env kind's own constructor arguments (the rest are WorldConfig's fields)
ARGUMENTS = {
    "num_envs": "B, the number of envs (copies) in the batch, an integer >= 1",
    "n_followers": "N, the number of followers of each formation, an integer >= 1",
    "autoreset_mode": "`AutoresetMode.NEXT_STEP` (or `\"next_step\"`) or `SAME_STEP`: when an env that "
                      "ended restarts (see Episode end)",
    "max_episode_steps": "episode length in steps, as `gym.make_vec` passes it; sets `max_steps` when "
                         "that is not given (a `max_steps` that disagrees is a `ValueError`)",
    "max_cycles": "episode length in steps (PettingZoo's name; a mutable attribute); sets `max_steps`",
    "render_env_index": "None: `render()` returns every env's frame (a tuple); an index: that env's "
                        "frame only",
    "render_agent": "the follower (index or name) whose camera image the rendered frame shows",
}

_API = "../api/vfl_env.md"


@dataclass(frozen=True)
class EnvKind:
    """One env kind's page: its file stem, title, the code that builds the example env (run here),
    the API it speaks and whether it is batched / multi-agent."""

    stem: str
    title: str
    imports: str
    make: str
    api: str
    batched: bool
    multi_agent: bool


KINDS = (
    EnvKind("single", "FollowTheLeader-v1: the Gymnasium env",
            "import gymnasium as gym; import vfl_env", 'gym.make("vfl_env/FollowTheLeader-v1")',
            "Gymnasium `Env`", False, False),
    EnvKind("vector", "FollowTheLeader-v1 as a VectorEnv",
            "import gymnasium as gym; import vfl_env",
            'gym.make_vec("vfl_env/FollowTheLeader-v1", num_envs=8, vectorization_mode="vector_entry_point")',
            "Gymnasium `VectorEnv` (numpy-batched, one kernel call per step)", True, False),
    EnvKind("parallel", "formation_v1: the PettingZoo ParallelEnv",
            "from vfl_env import formation_v1", "formation_v1.parallel_env(n_followers=3)",
            "PettingZoo `ParallelEnv`; AEC via `formation_v1.env(...)`", False, True),
    EnvKind("formation_vector", "FormationVectorEnv: B formations of N followers in one batch",
            "import vfl_env", "vfl_env.FormationVectorEnv(num_envs=8, n_followers=3)",
            "Gymnasium `VectorEnv` over copies, arrays `(B, N, ...)`", True, True),
)

def _build(kind: EnvKind):
    """The example env, made by running the page's own import and make lines."""
    scope: dict = {}
    exec(kind.imports, scope)
    return eval(kind.make, scope)


def _num(x: float) -> str:
    return f"{float(x):.6g}"


def _space(space) -> str:
    """A Box as ``Box(low, high, shape, dtype)``, with ``low`` / ``high`` as one number when they are
    uniform, else ``per entry`` (the entries' table gives them)."""
    low, high = np.asarray(space.low), np.asarray(space.high)
    uniform = low.size and np.all(low == low.flat[0]) and np.all(high == high.flat[0])
    bounds = f"{_num(low.flat[0])}, {_num(high.flat[0])}" if uniform else "low, high per entry"
    return f"`Box({bounds}, {tuple(space.shape)}, {space.dtype})`"


def _kind_of(value) -> str:
    """What a step returns, as a type: ``float``, ``ndarray (8,) float64``, ``dict of bool``, ..."""
    if isinstance(value, dict):
        inner = {_kind_of(v) for v in value.values()}
        return "dict {agent: " + ", ".join(sorted(inner)) + "}"
    if isinstance(value, np.ndarray):
        return f"ndarray {tuple(value.shape)} {value.dtype}"
    return type(value).__name__


def _row(*cells) -> str:
    """A pipe-table row; a ``|`` in a cell (``|p| < r_min``) is escaped."""
    return "| " + " | ".join(table_cell(str(c)) for c in cells) + " |"


def _table(header: tuple[str, ...], rows: list[tuple], align: str | None = None) -> str:
    align = align or "|" + "---|" * len(header)
    return "\n".join([_row(*header), align, *(_row(*r) for r in rows)])


def _config_docs() -> dict[str, str]:
    """WorldConfig's attribute docstrings (the string after each field), from its source."""
    from vfl_env.sim.config import WorldConfig

    body = ast.parse(inspect.getsource(WorldConfig)).body[0].body
    docs: dict[str, str] = {}
    for node, after in zip(body, body[1:]):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant)
                and isinstance(after.value.value, str)):
            docs[node.target.id] = " ".join(inspect.cleandoc(after.value.value).split())
    return docs


def _end_reason_meanings() -> dict[int, str]:
    """The meaning column of :class:`vfl_env.EndReason`'s docstring table, by code."""
    from vfl_env.sim.end_reason import EndReason

    meanings = {}
    for line in inspect.cleandoc(EndReason.__doc__).splitlines():
        parts = line.split(None, 2)
        if len(parts) == 3 and parts[0].isdigit() and parts[1].strip("`") in EndReason.__members__:
            meanings[int(parts[0])] = parts[2]
    missing = [r.name for r in EndReason if int(r) not in meanings]
    if missing:
        raise ValueError(f"EndReason's docstring table has no row for {missing}; add one")
    return meanings


def _section(kind_doc: dict[str, str], single_doc: dict[str, str], name: str) -> str:
    """Section ``name`` of the kind's docstring, or the single env's (said so), or ''."""
    if kind_doc.get(name):
        return kind_doc[name]
    if single_doc.get(name):
        return "As the single env ([FollowTheLeader-v1](single.md)):\n\n" + single_doc[name]
    return ""


def _md(text: str, table: str | None = None) -> str:
    """A docstring part as Markdown, its reST tables replaced by ``table`` (the generated one); a part
    without a table gets ``table`` after it."""
    if table is not None and replace_tables(text, "\0") == text.strip():  # no table in it
        return "\n\n".join(x for x in (rst_to_markdown(text).strip(), table) if x)
    return rst_to_markdown(replace_tables(text, table or "")).strip()


def _observation_tables(multi_agent: bool) -> tuple[str, str]:
    """(layouts by ``sensing`` x ``leader_velocity``, the entries with meaning, unit and bounds)."""
    from vfl_env.sim.config import LEADER_VELOCITY_MODES, SENSING_MODES, make_config
    from vfl_env.sim.world import observation_bounds, observation_names

    layouts, entries, where = [], {}, {}
    for sensing in SENSING_MODES:
        for lv in LEADER_VELOCITY_MODES:
            config = make_config(sensing=sensing, leader_velocity=lv, n_followers=2 if multi_agent else 1)
            names = observation_names(config)
            low, high = observation_bounds(config)
            layouts.append((f"`{sensing}`", f"`{lv}`", f"({len(names)},)",
                            ", ".join(f"`{n}`" for n in names)))
            for name, lo, hi in zip(names, low, high):
                if name not in OBSERVATION_ENTRIES:
                    raise ValueError(f"observation entry {name!r} has no meaning and unit in "
                                     "agents/tools/env_pages.py OBSERVATION_ENTRIES; add them")
                bound = (_num(lo), _num(hi))
                if entries.setdefault(name, bound) != bound:
                    raise ValueError(f"observation entry {name!r} has bounds {entries[name]} and {bound} "
                                     "in two layouts; the entries table holds one")
                where.setdefault(name, []).append((sensing, lv))
    rows = []
    for name, (lo, hi) in entries.items():
        meaning, unit = OBSERVATION_ENTRIES[name]
        modes = where[name]
        sensings = sorted({s for s, _ in modes}, key=SENSING_MODES.index)
        lvs = {lv for _, lv in modes}
        when = ("always" if len(sensings) == len(SENSING_MODES) and len(lvs) == len(LEADER_VELOCITY_MODES)
                else " and ".join(
                    ([f"`sensing` {' / '.join(sensings)}"] if len(sensings) < len(SENSING_MODES) else [])
                    + ([f"`leader_velocity` {' / '.join(sorted(lvs))}"] if len(lvs) == 1 else [])))
        rows.append((f"`{name}`", meaning, unit, lo, hi, when))
    layout = _table(("`sensing`", "`leader_velocity`", "shape", "entries, in order"), layouts)
    table = _table(("entry", "meaning", "unit", "low", "high", "present with"), rows,
                   "|---|---|---|---:|---:|---|")
    return layout, table


def page(kind: EnvKind) -> str:
    """The Markdown page of one env kind (built and stepped once with its example line).

    (Over ~60 lines: the page's sections in the order a reader sees them; a template, not logic.)
    """
    from vfl_env import FollowTheLeaderEnv
    from vfl_env.sim.config import WorldConfig, make_config
    from vfl_env.sim.end_reason import TERMINATING, EndReason

    env = _build(kind)
    base = env.unwrapped if hasattr(env, "unwrapped") else env
    cls = type(base)
    config = base.config
    doc, single = sections(cls.__doc__), sections(FollowTheLeaderEnv.__doc__)
    if kind.multi_agent and not kind.batched:
        agent = base.possible_agents[0]
        act, obs = env.action_space(agent), env.observation_space(agent)
        single_act = single_obs = None
        env.reset(seed=0)
        actions = {a: np.zeros(2, dtype=np.float32) for a in env.agents}
    else:
        act, obs = env.action_space, env.observation_space
        single_act = getattr(env, "single_action_space", None)
        single_obs = getattr(env, "single_observation_space", None)
        env.reset(seed=0)
        actions = np.zeros(act.shape, dtype=np.float32)
    _, reward, terminated, truncated, info = env.step(actions)
    reasons = (info[base.possible_agents[0]] if kind.multi_agent and not kind.batched else info)["end_reason"]
    env.close()

    out = [f"# {kind.title}", "",
           "<!-- generated by `make docs-envs` (agents/tools/env_pages.py) from the envs: do not edit -->",
           "", _md(doc.get("", "").split("\n\n")[0]), ""]
    facts = [("Import", f"`{kind.imports}`"),
             ("Make", f"`{kind.make}`"),
             ("Class", f"[`vfl_env.{cls.__name__}`][vfl_env.{cls.__name__}]"),
             ("API", kind.api)]
    if kind.multi_agent and not kind.batched:
        facts.append(("Agents", f"`{base.possible_agents}`"))
    per_agent = " (each agent's)" if kind.multi_agent and not kind.batched else ""
    facts.append(("Action space", _space(act) + per_agent))
    if single_act is not None:
        facts.append(("Single action space", _space(single_act)))
    facts.append(("Observation space", _space(obs)))
    if single_obs is not None:
        facts.append(("Single observation space", _space(single_obs)))
    facts += [("Reward", _kind_of(reward)), ("Terminated / truncated", f"{_kind_of(terminated)} / "
                                                                   f"{_kind_of(truncated)}"),
              ("`info[\"end_reason\"]`", _kind_of(reasons) + " (`vfl_env.EndReason` codes)"),
              ("Episode length", f"{config.horizon} steps ({config.horizon * config.dt:g} s at "
                                 f"`dt` = {config.dt:g} s)"),
              ("Render modes", ", ".join(f"`{m}`" for m in cls.metadata["render_modes"])
               + f" at {cls.metadata['render_fps']} fps")]
    if "autoreset_mode" in cls.metadata:
        facts.append(("Autoreset mode", f"`{base.metadata['autoreset_mode']}` by default"))
    out += [f"The example env of this page: `{kind.make}`, with every other argument at its default.", "",
            _table(("", ""), facts), ""]

    description = "\n\n".join(p for p in (doc.get("", "").split("\n\n", 1)[1:] + [doc.get("Description", "")])
                              if p)
    description = "\n".join(line for line in replace_tables(description).splitlines()
                            if not line.lstrip().startswith("|"))
    if description.strip():
        out += ["## Description", "", _md(description), ""]

    rows = []
    for i, (name, meaning, scale, unit) in enumerate(ACTION_ENTRIES):
        vmax = getattr(config, scale)
        rows.append((i, f"`{name}`", meaning, _num(act.low.flat[i]), _num(act.high.flat[i]),
                     f"[{_num(-vmax)}, {_num(vmax)}] {unit} (`{scale}` = {vmax:g})"))
    if act.shape[-1] != len(ACTION_ENTRIES):
        raise ValueError(f"the action space has {act.shape[-1]} entries per follower; ACTION_ENTRIES "
                         f"describes {len(ACTION_ENTRIES)}")
    out += ["## Action space", "", _md(_section(doc, single, "Action Space")), "",
            "Per follower" + (", the last axis:" if kind.batched else ":"), "",
            _table(("index", "entry", "meaning", "low", "high", "physical range at the defaults"), rows,
                   "|---:|---|---|---:|---:|---|"), ""]

    layout, entries = _observation_tables(kind.multi_agent)
    shape = {(False, False): "", (True, False): " (B, D) for the batch;",
             (False, True): " one per agent;", (True, True): " (B, N, D) for the batch;"}[
        (kind.batched, kind.multi_agent)]
    out += ["## Observation space", "", _md(_section(doc, single, "Observation Space"), entries), "",
            f"One follower's observation is a float32 vector of D entries;{shape} its layout by "
            "`sensing` and `leader_velocity`:", "", layout, "",
            "Bounds at the default config (`r_max` = "
            f"{WorldConfig.r_max:g}, `v_max` = {WorldConfig.v_max:g}, `w_max` = {WorldConfig.w_max:g}, "
            f"`xi` = {WorldConfig.xi:g}, `zeta` = {WorldConfig.zeta:g}); they scale with those fields.", ""]
    reward_params = [(f"`{f}`", f"`{getattr(WorldConfig, f)!r}`", _config_docs()[f])
                     for f in ("error_scale", "effort_weight")]
    out += ["## Reward", "", _md(_section(doc, single, "Rewards")), "", f"Type: {_kind_of(reward)}.", "",
            _table(("argument", "default", "meaning"), reward_params), ""]
    if _section(doc, single, "Starting State"):
        out += ["## Starting state", "", _md(_section(doc, single, "Starting State")), ""]

    meanings = _end_reason_meanings()
    codes = _table(("code", "name", "ends the episode as", "meaning"),
                   [(int(r), f"`{r.name}`", "terminated" if r in TERMINATING else
                     "truncated" if r == EndReason.TIME_LIMIT else "(goes on)",
                     rst_to_markdown(meanings[int(r)])) for r in EndReason],
                   "|---:|---|---|---|")
    end = _section(doc, single, "Episode End")
    out += ["## Episode end", "", _md(end, codes), "",
            f"Default length: `max_steps` = None, i.e. {make_config().horizon} steps of `dt` = "
            f"{WorldConfig.dt:g} s (30 s of simulated time).", ""]
    for name, heading in (("Info", "Info"), ("Reality gap", "Reality gap")):
        if _section(doc, single, name):
            out += [f"## {heading}", "", _md(_section(doc, single, name)), ""]

    own = [p for p in inspect.signature(cls.__init__).parameters.values()
           if p.name != "self" and p.kind is not inspect.Parameter.VAR_KEYWORD]
    missing = [p.name for p in own if p.name not in ARGUMENTS]
    if missing:
        raise ValueError(f"{cls.__name__}.__init__ takes {missing}, which agents/tools/env_pages.py "
                         "ARGUMENTS does not describe; add them")
    fields = [f for f in dataclasses.fields(WorldConfig) if f.init and f.name not in {p.name for p in own}]
    docs = _config_docs()
    config_rows = [(f"`{f.name}`", f"`{f.default!r}`", rst_to_markdown(docs[f.name]))
                   for f in fields]
    out += ["## Arguments", ""]
    if doc.get("Arguments"):
        out += [_md(doc["Arguments"]), ""]
    if own:
        out += [f"`{cls.__name__}`'s own:", "",
                _table(("argument", "default", "meaning"),
                       [(f"`{p.name}`", f"`{p.default!r}`", ARGUMENTS[p.name]) for p in own]), "",
                "and every field of `vfl_env.sim.WorldConfig`:", ""]
    else:
        out += ["Every field of `vfl_env.sim.WorldConfig` (`n_followers` must be 1):", ""]
    out += [_table(("argument", "default", "meaning"), config_rows), ""]
    history = _section(doc, single, "Version History")
    if not history:
        raise ValueError(f"{cls.__name__}'s docstring has no '## Version History' section")
    out += ["## Version history", "", _md(history), ""]
    out += ["## API", "", f"[`vfl_env.{cls.__name__}`][vfl_env.{cls.__name__}] in the "
            f"[API reference]({_API}).", ""]
    return "\n".join(out)


def pages() -> dict[str, str]:
    """``{relative path: text}`` of every env page."""
    return {str(OUT / f"{kind.stem}.md"): page(kind) for kind in KINDS}


def write_pages(root: str | Path = _ROOT) -> list[Path]:
    """Write every page under ``root`` (atomically); returns the paths."""
    from agents.common.paths import write_text

    written = []
    for rel, text in pages().items():
        path = Path(root) / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        written.append(write_text(path, text))
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m agents.tools.env_pages", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true",
                        help="write nothing; exit 1 naming the committed pages that differ")
    args = parser.parse_args(argv)
    if args.check:
        stale = [rel for rel, text in pages().items()
                 if not (_ROOT / rel).is_file() or (_ROOT / rel).read_text() != text]
        for rel in stale:
            print(f"{rel} differs from what the envs give now: run `make docs-envs`", file=sys.stderr)
        return 1 if stale else 0
    for path in write_pages():
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
