"""A figure's legend fits inside the figure, however many and however long the policy names."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from agents.benchmark.plots import legend_columns  # noqa: E402


@pytest.mark.parametrize("width, n, length", [(11.2, 10, 19), (12.8, 38, 26), (6.4, 3, 40), (12.8, 2, 8)])
def test_the_legend_is_never_wider_than_the_figure(width, n, length):
    fig, ax = plt.subplots(figsize=(width, 9.0), layout="constrained")
    labels = [f"{i:02d}" + "x" * (length - 2) for i in range(n)]
    for label in labels:
        ax.plot([0, 1], [0, 1], label=label)
    legend = fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center",
                        ncol=legend_columns(fig, labels), frameon=False)
    fig.canvas.draw()
    box, frame = legend.get_window_extent(), fig.bbox
    plt.close(fig)
    assert frame.x0 <= box.x0 and box.x1 <= frame.x1, (box, frame)
