"""Matplotlib figures of the per-material report. They only plot arrays they are given.

BRDF values are plotted in cube root (sr^-1/3), as in the seed's lobe plots.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

__all__ = ["lobes", "fresnel_bands", "g1_bands", "residual_maps", "corner_plot"]

CHANNEL_COLOURS = {"red": "#c0392b", "green": "#27ae60", "blue": "#2e59c9"}
MODEL_STYLES = {
    "beckmann": dict(color="#e67e22", ls="--", lw=1.2),
    "ggx": dict(color="#8e44ad", ls="-.", lw=1.2),
    "published": dict(color="k", ls=":", lw=1.2),
}


def lobes(panels, theta_o_deg):
    """Incidence-plane lobes: one row per channel, one column per light angle.

    Parameters
    ----------
    panels : dict channel -> dict theta_i_deg -> dict
        Each inner dict may hold ``data`` (n,), ``band`` (3, n) = (lo, median, hi) of the
        SGD posterior predictive, and any of ``beckmann``, ``ggx``, ``published`` (n,).
    theta_o_deg : ndarray, shape (n,)
        Signed viewing angles in degrees.
    """
    channels = list(panels)
    angles = list(next(iter(panels.values())))
    fig, axes = plt.subplots(
        len(channels), len(angles), figsize=(3.0 * len(angles), 2.4 * len(channels)),
        squeeze=False, sharex=True,
    )
    for r, ch in enumerate(channels):
        for c, ti in enumerate(angles):
            ax = axes[r, c]
            cur = panels[ch][ti]
            if "band" in cur:
                lo, med, hi = np.cbrt(cur["band"])
                ax.fill_between(theta_o_deg, lo, hi, color=CHANNEL_COLOURS.get(ch, "grey"),
                                alpha=0.3, lw=0, label="SGD 95%")
                ax.plot(theta_o_deg, med, color=CHANNEL_COLOURS.get(ch, "grey"), lw=1.4,
                        label="SGD median")
            for name, style in MODEL_STYLES.items():
                if name in cur:
                    ax.plot(theta_o_deg, np.cbrt(cur[name]), label=name, **style)
            if "data" in cur:
                ax.plot(theta_o_deg, np.cbrt(cur["data"]), ".", ms=2.5, color="0.3",
                        label="data")
            ax.set_title(f"{ch}, θi = {ti:g}°", fontsize=9)
            ax.axvline(ti, color="0.8", lw=0.6)
            if c == 0:
                ax.set_ylabel("ρ^(1/3)")
            if r == len(channels) - 1:
                ax.set_xlabel("θo (deg)")
    axes[0, 0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    return fig


def fresnel_bands(theta_d_deg, bands):
    """Fresnel curves F(theta_d) with 95% bands, one line per channel.

    ``bands`` maps channel -> (3, n) array (lo, median, hi).
    """
    fig, ax = plt.subplots(figsize=(4.5, 3.2))
    for ch, (lo, med, hi) in bands.items():
        col = CHANNEL_COLOURS.get(ch, "grey")
        ax.fill_between(theta_d_deg, lo, hi, color=col, alpha=0.25, lw=0)
        ax.plot(theta_d_deg, med, color=col, label=ch)
    ax.set_xlabel("θd (deg)")
    ax.set_ylabel("F(θd)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def g1_bands(theta_deg, curves):
    """Exact G1 and its approximation's 95% band, one panel per channel.

    ``curves`` maps channel -> dict with ``exact`` (n,), ``band`` (3, n) and optionally
    ``published`` (n,).
    """
    fig, axes = plt.subplots(1, len(curves), figsize=(3.6 * len(curves), 3.0), squeeze=False)
    for ax, (ch, cur) in zip(axes[0], curves.items()):
        col = CHANNEL_COLOURS.get(ch, "grey")
        if "band" in cur:
            lo, med, hi = cur["band"]
            ax.fill_between(theta_deg, lo, hi, color=col, alpha=0.3, lw=0, label="approx. 95%")
            ax.plot(theta_deg, med, color=col, lw=1.2, label="approx. median")
        ax.plot(theta_deg, cur["exact"], "k-", lw=0.8, label="exact (ML)")
        if "published" in cur:
            ax.plot(theta_deg, cur["published"], **MODEL_STYLES["published"])
        ax.set_title(ch, fontsize=9)
        ax.set_xlabel("θ (deg)")
        ax.set_xlim(60, 90)
    axes[0, 0].set_ylabel("G1")
    axes[0, 0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    return fig


def residual_maps(maps):
    """Mean cube-root residual over (theta_h, theta_d) per channel.

    ``maps`` maps channel -> 2-D array indexed [theta_h bin, theta_d bin].
    """
    fig, axes = plt.subplots(1, len(maps), figsize=(3.8 * len(maps), 3.2), squeeze=False)
    finite = [np.nanmax(np.abs(m)) for m in maps.values() if np.isfinite(m).any()]
    vmax = max(finite) if finite else 1.0
    for ax, (ch, m) in zip(axes[0], maps.items()):
        im = ax.imshow(m.T, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-vmax,
                       vmax=vmax, extent=(0, m.shape[0], 0, 90))
        ax.set_title(ch, fontsize=9)
        ax.set_xlabel("θh bin index (θh = (i/n)² · 90°)")
        ax.set_ylabel("θd (deg)")
    fig.colorbar(im, ax=axes[0].tolist(), label="cbrt(data) − cbrt(model)")
    return fig


def corner_plot(samples, labels, truths=None):
    """Corner plot of posterior draws ``samples`` (S, d) with the ``corner`` package."""
    import corner

    return corner.corner(samples, labels=labels, truths=truths, quantiles=(0.025, 0.5, 0.975),
                         show_titles=True, title_fmt=".3g", title_kwargs={"fontsize": 8},
                         label_kwargs={"fontsize": 8})
