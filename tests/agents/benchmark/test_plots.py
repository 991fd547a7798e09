"""What the ``vfl evaluate`` figures show: the leader's whole path, the slot p*, the legends."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from agents.benchmark.harness import run  # noqa: E402
from agents.benchmark.plots import error_figure, leader_path, plot_trajectories, trajectory_figure  # noqa: E402

STEPS = 120


@pytest.fixture(scope="module")
def bench():
    # random loses sight of the leader early; it comes first, as the old plot took the leader from it
    return run(["random", "observer"], ["paper"], slots=[(1.5, 1.0)], seeds=[0], noise_levels=[0.0],
               max_steps=STEPS, progress=False)


def _recorded(bench, policy):
    xy = bench.series[(policy, "paper", bench.slots[0], bench.noise_levels[0])]["leader_xy"][0]
    return int(np.isfinite(xy[:, 0]).sum())


def _line(ax, label):
    lines = [line for line in ax.get_lines() if line.get_label() == label]
    assert len(lines) == 1, f"one line labelled {label!r} in {ax.get_title()!r}"
    return lines[0]


def test_the_leader_path_is_drawn_whole_when_the_first_policy_lost_sight(bench):
    assert _recorded(bench, "random") < STEPS / 2 and _recorded(bench, "observer") == STEPS + 1
    fig = trajectory_figure(bench, bench.noise_levels[0], bench.slots[0])
    try:
        x = np.asarray(_line(fig.axes[0], "leader").get_xdata(), dtype=float)
        assert len(x) == STEPS + 1 and np.isfinite(x).all()
        assert np.array_equal(leader_path(bench, "paper", bench.slots[0], bench.noise_levels[0])[:, 0], x)
    finally:
        plt.close(fig)


def test_the_slot_is_drawn_and_in_the_legend(bench):
    fig = trajectory_figure(bench, bench.noise_levels[0], bench.slots[0])
    try:
        slot = _line(fig.axes[1], "slot p*")
        assert (list(slot.get_xdata()), list(slot.get_ydata())) == ([1.5], [1.0])
        labels = [t.get_text() for t in fig.legends[0].get_texts()]
        assert labels == ["leader", "random", "observer", "slot p*"]
        assert "\u00b1" in fig.axes[1].get_title()
    finally:
        plt.close(fig)


def test_the_error_figure_has_a_line_per_policy_and_says_one_seed(bench):
    fig = error_figure(bench, bench.noise_levels[0], bench.slots[0])
    try:
        ax = fig.axes[0]
        assert [t.get_text() for t in fig.legends[0].get_texts()] == ["random", "observer"]
        assert len(_line(ax, "observer").get_xdata()) == STEPS + 1
        assert ax.get_xlabel() == "time (s)" and "|p - p*|" in ax.get_ylabel()
        title = fig.get_suptitle()
        assert "median over 1 seed," in title
    finally:
        plt.close(fig)


def test_plot_trajectories_writes_a_png(bench, tmp_path):
    out = plot_trajectories(bench, bench.noise_levels[0], tmp_path / "t.png", bench.slots[0])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
