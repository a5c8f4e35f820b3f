"""A training run's log as a figure (`training.png` in the run folder): drawn by `torobo
train` as it ends and by `torobo export` beside the exported model. matplotlib loads only
when a figure is drawn, so that the commands' parsing stays light."""

from __future__ import annotations

from pathlib import Path

from torobo.pvrnn.run import read_log

PLOT_FILE = "training.png"


def plot_log(log_path: Path, out: Path) -> None:
    """Like the paper's training figure: KL of each layer (top first) and the prediction error
    against the epoch, log scale."""
    if not log_path.is_file():
        return
    log = read_log(log_path)
    if not log.get("epoch"):
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    kl_keys = sorted((k for k in log if k.startswith("kl_layer")), reverse=True)
    panels = [(k, f"KL divergence, layer {k[len('kl_layer') :]}") for k in kl_keys]
    panels.append(("pred_error", "prediction error"))
    fig, axes = plt.subplots(
        1, len(panels), figsize=(4 * len(panels), 3.2), constrained_layout=True
    )
    for ax, (key, title), letter in zip(axes, panels, "abcdefgh", strict=False):
        ax.semilogy(log["epoch"], log[key], lw=1)
        ax.set_title(f"({letter}) {title}")
        ax.set_xlabel("epoch")
        ax.grid(True, which="both", alpha=0.3)
    fig.savefig(out, dpi=120)
    plt.close(fig)
