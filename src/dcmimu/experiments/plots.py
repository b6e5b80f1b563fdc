"""Figures. matplotlib is imported inside the functions so that ``import dcmimu`` stays fast."""

from __future__ import annotations

import pathlib
from typing import Optional, Union

import numpy as np

from dcmimu.filter import Result
from dcmimu.orientation import euler_from_quat


def plot_result(res: Result, path: Union[str, pathlib.Path], t: Optional[np.ndarray] = None,
                ref_quat: Optional[np.ndarray] = None, title: str = "", credit: str = "") -> None:
    """Angles (deg) and gyroscope biases with ±1σ (deg/s) against the time since the first
    sample (s), saved in the format of the file name's suffix (PNG, PDF, SVG, ...)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if t is None:
        t = np.cumsum(res.dt) - res.dt[0]
    else:
        t = np.asarray(t, dtype=float) - float(t[0])  # not epoch time on the axis
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(10, 7), sharex=True)
    names = ("roll", "pitch", "yaw")
    colors = ("tab:blue", "tab:orange", "tab:green")
    est = np.degrees(np.column_stack([np.unwrap(res.roll), res.pitch, np.unwrap(res.yaw)]))
    for k in range(3):
        ax1.plot(t, est[:, k], color=colors[k], lw=1.0, label=f"{names[k]} (dcmimu)")
    if ref_quat is not None:
        ref = np.degrees(euler_from_quat(ref_quat))
        ok = np.isfinite(ref).all(1)
        if ok.any():
            i0 = np.flatnonzero(ok)[0]
            for k in (0, 2):  # unwrap roll and yaw where the reference exists, like the estimate
                ref[ok, k] = np.degrees(np.unwrap(np.radians(ref[ok, k])))
                ref[ok, k] += 360.0 * np.round((est[i0, k] - ref[i0, k]) / 360.0)
            ref[:, 2] += est[i0, 2] - ref[i0, 2]  # relative yaw: align at the first reference sample
            for k in range(3):
                ax1.plot(t, np.where(ok, ref[:, k], np.nan), color=colors[k], lw=0.8, ls="--",
                         label=f"{names[k]} (reference)")
    ax1.set_ylabel("angle [deg]")
    ax1.legend(ncol=2, fontsize=8, loc="upper left")
    ax1.grid(alpha=0.3)
    b = np.degrees(res.bias)
    s = np.degrees(res.bias_std)
    for k, axis in enumerate("xyz"):
        ax2.plot(t, b[:, k], color=colors[k], lw=1.0, label=f"bias {axis}")
        ax2.fill_between(t, b[:, k] - s[:, k], b[:, k] + s[:, k], color=colors[k], alpha=0.2, lw=0)
    # scale to the estimates, not to the prior's ±1σ at the start (20 deg/s by default)
    fin = np.isfinite(b).all(1) & np.isfinite(s).all(1)
    if fin.any():
        lo, hi = float(b[fin].min()), float(b[fin].max())
        pad = max(3.0 * float(np.median(s[fin])), 0.1 * (hi - lo), 0.2)
        ax2.set_ylim(lo - pad, hi + pad)
    ax2.set_ylabel("gyro bias ±1σ [deg/s]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8, loc="upper right")
    ax2.grid(alpha=0.3)
    if title:
        fig.suptitle(title)
    if credit:
        fig.text(0.01, 0.005, credit, fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_benchmark(res, path: Union[str, pathlib.Path], credit: str = "") -> None:
    """Box plot of per-trial inclination and heading RMSE for each estimator (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(res.errors)
    fig, axes = plt.subplots(1, 2, figsize=(max(8, 1.3 * len(names) + 3), 4.5))
    for ax, what in zip(axes, ("inclination", "heading")):
        data = [[getattr(e, what) for e in res.errors[n].values()] for n in names]
        ax.boxplot(data, showmeans=True)
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right")
        ax.set_ylabel(f"{what} RMSE [deg]")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    fig.suptitle(f"{len(res.trials)} trials, bias {res.bias_deg_s:+g} deg/s"
                 + (", " + res.start))
    if credit:
        fig.text(0.01, 0.005, credit, fontsize=7, color="0.4")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_mag_fit(samples: np.ndarray, cal, path: Union[str, pathlib.Path]) -> None:
    """The magnetometer samples before and after the hard/soft-iron calibration, in the three
    coordinate planes (µT): after it they lie on a circle of the field's radius, centred."""
    plt = _plt()
    after = cal.apply(samples)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.2))
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2), (1, 2))):
        ax.plot(samples[:, i], samples[:, j], ".", ms=1, alpha=0.4, label="measured")
        ax.plot(after[:, i], after[:, j], ".", ms=1, alpha=0.4, label="calibrated")
        a = np.linspace(0, 2 * np.pi, 200)
        ax.plot(cal.field_uT * np.cos(a), cal.field_uT * np.sin(a), "k--", lw=0.8, label=f"|B| = {cal.field_uT:.1f}")
        ax.set_xlabel("xyz"[i] + " [µT]")
        ax.set_ylabel("xyz"[j] + " [µT]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8, markerscale=8)
    fig.suptitle("magnetometer calibration (hard and soft iron)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def reproduction_figures(rep, out_dir: Union[str, pathlib.Path]) -> dict:
    """The report's figures (PNG files in ``out_dir``); returns name -> file name."""
    plt = _plt()
    d = pathlib.Path(out_dir)
    names = {}
    # Figures 4 and 6: box plots of yaw, pitch, roll errors per method and device
    for test in rep.errors:
        devs = list(rep.errors[test])
        fig, axes = plt.subplots(len(devs), 3, figsize=(12, 3.2 * len(devs)), squeeze=False)
        for r, dev in enumerate(devs):
            per = rep.errors[test][dev]
            for c, what in enumerate(("yaw", "pitch", "roll")):
                ax = axes[r, c]
                ax.boxplot([per[m][:, c] for m in per], sym=".", flierprops=dict(markersize=2))
                ax.set_xticks(range(1, len(per) + 1), list(per), rotation=20, fontsize=8)
                ax.set_title(f"device {dev}: {what} error [deg]", fontsize=9)
                ax.grid(True, alpha=0.3)
        fig.suptitle(f"{test} test (simulated)")
        fig.tight_layout()
        names[test] = f"fig_{test}_box.png"
        fig.savefig(d / names[test], dpi=100)
        plt.close(fig)
    # Figures 8 and 9: RMSE against added bias
    srcs = list(rep.bias_sweep)
    tests = list(rep.bias_sweep[srcs[0]])
    fig, axes = plt.subplots(len(srcs), len(tests), figsize=(11, 3.6 * len(srcs)), squeeze=False)
    for r, src in enumerate(srcs):
        for c, test in enumerate(tests):
            ax = axes[r, c]
            for m, v in rep.bias_sweep[src].get(test, {}).items():
                ax.plot(rep.bias_levels, v[:, 1:].mean(1), "o-", label=m)
            ax.set_xlabel("added gyro bias [deg/s]")
            ax.set_ylabel("pitch/roll RMSE [deg]")
            ax.set_yscale("log")
            ax.set_title(f"{src}: {test}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7)
    if "BROAD" in rep.bias_sweep:
        from dcmimu.experiments.demo import BROAD_CREDIT

        fig.text(0.01, 0.003, BROAD_CREDIT, fontsize=7, color="0.4")
    fig.tight_layout(rect=(0, 0.02, 1, 1))
    names["bias"] = "fig_bias_sweep.png"
    fig.savefig(d / names["bias"], dpi=100)
    plt.close(fig)
    # Figure 10: bias estimates with 1-sigma bands
    bt = rep.bias_track
    fig, axes = plt.subplots(1, len(bt["filters"]), figsize=(12, 4), squeeze=False, sharey=True)
    for c, (name, (b, s)) in enumerate(bt["filters"].items()):
        ax = axes[0, c]
        for i, col in enumerate(("tab:blue", "tab:orange", "tab:green")):
            ax.plot(bt["t"], b[:, i], color=col, lw=1, label=f"{'xyz'[i]} estimate")
            ax.fill_between(bt["t"], b[:, i] - s[:, i], b[:, i] + s[:, i], color=col, alpha=0.2)
            ax.plot(bt["t"], bt["truth"][:, i], color=col, ls="--", lw=0.8)
        ax.set_ylim(-2, 6)
        ax.set_title(f"{name}: bias ±1σ (dashed: truth)", fontsize=9)
        ax.set_xlabel("time [s]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].set_ylabel("gyro bias [deg/s]")
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    names["track"] = "fig_bias_convergence.png"
    fig.savefig(d / names["track"], dpi=100)
    plt.close(fig)
    # Figures 11 and 12: readings against temperature with fitted lines
    w = rep.warmup
    v = w["valid"]
    fig, axes = plt.subplots(2, 3, figsize=(12, 6))
    for r, (kind, unit, scale) in enumerate((("gyr", "deg/s", 180 / np.pi), ("acc", "m/s²", 1.0))):
        data = w[kind]
        for i in range(3):
            ax = axes[r, i]
            T = w["temperature"][v]
            ax.plot(T, data[v, i] * scale, ",", color="0.5")
            k, m = w["fits"][kind]["fit"][i]
            ax.plot(T, (k * T + m) * scale, color="tab:red", lw=1.5, label="fitted line")
            ax.set_xlabel("temperature [°C]")
            ax.set_title(f"{kind} {'xyz'[i]} [{unit}]", fontsize=9)
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    names["warmup"] = "fig_temperature.png"
    fig.savefig(d / names["warmup"], dpi=100)
    plt.close(fig)
    return names
