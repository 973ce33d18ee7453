"""Chapter 5's figures: the fractional experiment's plots (`experiment_plots`), drawn from the
experiment's own results (thesis fig. 5.7-5.9 and the Bode plots of the approximations)."""

import math
from pathlib import Path

import numpy as np

from hoap_drake.control import fractional as fr
from hoap_drake.control.controllers import rational_approximation
from hoap_drake.io import save_figure_atomic

PLOT_LABELS = {"pid": "PID", "fopid": r"PI$^\lambda$D$^\mu$"}


def experiment_plots(setup, tuned, runs, sweep, full, folder: Path) -> None:
    """Fig. 5.7-5.9 (joint tracking, nominal and overloaded), tracking errors, Bode plots of
    every approximation against the exact operator, DE convergence, the sweep's maps and the
    full-robot runs, as PNGs in `folder`."""
    kinds = tuple(tuned)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    colors = {"pid": "tab:red", "fopid": "tab:green"}
    t_ref = np.linspace(0.0, setup.reference.duration, 601)
    q_ref = np.degrees(setup.reference.sample(t_ref)[0])
    for j in range(3):
        fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
        for ax, load in zip(axes, ("nominal", "overloaded")):
            ax.plot(t_ref, q_ref[:, j], color="tab:blue", lw=2, label="reference")
            for kind in kinds:
                r = runs[kind][load]
                verdict = "stable" if r.joint_stable[j] else "unstable"
                ax.plot(r.t, np.degrees(r.q[:, j]), color=colors[kind], lw=1,
                        label=f"{PLOT_LABELS[kind]} ({verdict})")
            for b in setup.boundaries[1:-1]:
                ax.axvline(b, color="red", ls=":", lw=1)
            lo, hi = q_ref[:, j].min(), q_ref[:, j].max()
            pad = max(5.0, 0.3 * (hi - lo))
            ax.set_ylim(lo - pad, hi + pad)
            ax.set_title(f"joint {j + 1}, {load}")
            ax.set_xlabel("t (s)")
            ax.legend(fontsize=7, loc="best")
        axes[0].set_ylabel(f"q{j + 1} (deg, from the vertical)")
        fig.suptitle(f"thesis fig. 5.{7 + j}: joint {j + 1}")
        save_figure_atomic(fig, folder / f"fig5_{7 + j}_joint{j + 1}.png")
        plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8), sharey=True)
    for ax, load in zip(axes, ("nominal", "overloaded")):
        for kind in kinds:
            r = runs[kind][load]
            err = np.abs(r.q_ref - r.q)
            for j in range(3):
                ax.semilogy(r.t, np.maximum(err[:, j], 1e-9), color=colors[kind],
                            lw=0.8, ls=("-", "--", ":")[j],
                            label=f"{PLOT_LABELS[kind]} joint {j + 1}")
        ax.axhline(setup.config.stability.max_error, color="k", lw=0.8)
        ax.set_title(f"|tracking error|, {load}")
        ax.set_xlabel("t (s)")
        ax.legend(fontsize=6, ncol=2)
    axes[0].set_ylabel("rad")
    save_figure_atomic(fig, folder / "tracking_errors.png")
    plt.close(fig)

    _bode_plots(setup, tuned, folder, plt)

    fig, ax = plt.subplots(figsize=(6, 3.8))
    for kind in kinds:
        for i, r in enumerate(tuned[kind]):
            ax.semilogy(np.arange(1, len(r.history) + 1), r.history, color=colors[kind],
                        ls=("-", "--", ":")[i % 3], label=f"{PLOT_LABELS[kind]} region {i}")
    ax.set_xlabel("generation")
    ax.set_ylabel("best fitness (ISE, rad^2 s)")
    ax.legend(fontsize=7)
    save_figure_atomic(fig, folder / "de_convergence.png")
    plt.close(fig)

    if sweep is not None:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        for ax, kind in zip(axes, kinds):
            grid = np.array(sweep[kind]["stable"], dtype=float)
            ax.imshow(grid, origin="lower", cmap="RdYlGn", vmin=0, vmax=1, aspect="auto")
            ax.set_xticks(range(len(sweep["length_scale"])), [f"{v:g}" for v in sweep["length_scale"]])
            ax.set_yticks(range(len(sweep["added_mass_kg"])), [f"{v:g}" for v in sweep["added_mass_kg"]])
            ax.set_xlabel("link length scale")
            ax.set_ylabel("added mass per link (kg)")
            ax.set_title(f"{PLOT_LABELS[kind]}: {100 * sweep[kind]['success_rate']:.0f} % stable")
        save_figure_atomic(fig, folder / "sweep.png")
        plt.close(fig)

    if full:
        fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
        for j, ax in enumerate(axes):
            ax.plot(t_ref, q_ref[:, j], color="tab:blue", lw=2, label="reference")
            for (mode, load), r in full.items():
                ax.plot(r.t, np.degrees(r.q_pend[:, j]), lw=1,
                        ls="-" if load == "nominal" else "--",
                        label=f"{mode} {load}{' (fell)' if r.fell else ''}")
            lo, hi = q_ref[:, j].min(), q_ref[:, j].max()
            ax.set_ylim(lo - 15, hi + 15)
            ax.set_title(f"HOAP-3, pendulum angle q{j + 1}")
            ax.set_xlabel("t (s)")
        axes[0].set_ylabel("deg")
        axes[0].legend(fontsize=6)
        save_figure_atomic(fig, folder / "full_robot.png")
        plt.close(fig)


def _bode_plots(setup, tuned, folder: Path, plt) -> None:
    cfg = setup.config.approximation
    dt = setup.dt
    w = np.logspace(math.log10(cfg.w_lo) - 1, math.log10(min(cfg.w_hi * 3, 0.9 * math.pi / dt)), 200)
    orders = [("lambda", -r.gains.lam, i) for i, r in enumerate(tuned["fopid"])]
    orders += [("mu", r.gains.mu, i) for i, r in enumerate(tuned["fopid"])]
    for name in ("lambda", "mu"):
        rows = [o for o in orders if o[0] == name]
        fig, axes = plt.subplots(2, len(rows), figsize=(4.2 * len(rows), 6), squeeze=False)
        for col, (_, alpha, region) in enumerate(rows):
            exact = (1j * w) ** alpha
            curves = {"exact": exact}
            for method in ("oustaloup", "fit"):
                ap = rational_approximation(alpha, cfg, method, checked=False)
                curves[f"{method} (continuous)"] = fr.frequency_response(ap.zpk, w)
                disc = fr.zpk_to_cascade(fr.tustin(ap.zpk, dt, prewarp=cfg.prewarp))
                curves[f"{method} (Tustin, {dt * 1e3:g} ms)"] = fr.discrete_frequency_response(disc, w)
            gl = fr.gl_fir_state_space(alpha, dt, cfg.gl_taps)
            curves[f"Grunwald-Letnikov FIR ({cfg.gl_taps} taps)"] = fr.discrete_frequency_response(gl, w)
            for label, h in curves.items():
                style = dict(lw=2.2, color="k") if label == "exact" else dict(lw=1)
                axes[0, col].semilogx(w, 20 * np.log10(np.abs(h)), label=label, **style)
                axes[1, col].semilogx(w, np.degrees(np.angle(h)), label=label, **style)
            for ax in axes[:, col]:
                ax.axvspan(cfg.w_lo, cfg.w_hi, color="0.9", zorder=-1)
            axes[0, col].set_title(f"s^{alpha:+.2f} ({name}, region {region})")
            axes[1, col].set_xlabel("rad/s")
        axes[0, 0].set_ylabel("magnitude (dB)")
        axes[1, 0].set_ylabel("phase (deg)")
        axes[0, 0].legend(fontsize=6)
        save_figure_atomic(fig, folder / f"bode_{name}.png")
        plt.close(fig)


# --------------------------------------------------------------------------------------------
# Seed study: how much of the verdict is the DE run's luck
# --------------------------------------------------------------------------------------------


def plot_approximations(alpha: float, curves: dict, lo: float, hi: float, path: Path) -> Path:
    """Bode plot of s^alpha against its rational approximations (`curves`: method -> zpk), a
    decade beyond the band [lo, hi] rad/s on each side; written to `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w = np.logspace(math.log10(lo) - 1, math.log10(hi) + 1, 300)
    fig, axes = plt.subplots(2, 1, figsize=(6, 6), sharex=True)
    h = (1j * w) ** alpha
    axes[0].semilogx(w, 20 * np.log10(np.abs(h)), "k", lw=2, label="exact")
    axes[1].semilogx(w, np.degrees(np.angle(h)), "k", lw=2)
    for method, zpk in curves.items():
        hz = fr.frequency_response(zpk, w)
        axes[0].semilogx(w, 20 * np.log10(np.abs(hz)), label=method)
        axes[1].semilogx(w, np.degrees(np.angle(hz)))
    axes[0].set_ylabel("dB")
    axes[1].set_ylabel("deg")
    axes[1].set_xlabel("rad/s")
    axes[0].set_title(f"s^{alpha:g} and its rational approximations")
    axes[0].legend()
    out = save_figure_atomic(fig, Path(path))
    plt.close(fig)
    return out
