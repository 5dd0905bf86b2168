"""Simulation-based calibration of the BRDF posterior: simulated channels, the variants.

:func:`brdf_replication` is the ``replicate`` of :func:`sgdstat.posterior.sbc.run_sbc` for
a BRDF model: it draws model and noise parameters from a
:class:`~sgdstat.posterior.priors.Prior`, evaluates the noise-free model on a reduced MERL
grid with the synthetic generator (:func:`sgdstat.data.synth.synthesize`,
``NoiseModel(kind="none")``), adds the likelihood's own noise in its transformed space
(``T(y) = T(f) + sigma * eps``, ``eps ~ N(0, 1)``) and optionally a structured misfit (a
field of the law of :mod:`sgdstat.posterior.misfit`, proportional to ``T(f)``), fits the
maximum likelihood and samples the posterior with the workflow's own builder,
:func:`sgdstat.posterior.sampler.sample_posterior`: SBC checks the code that ships, not a
sibling of it. :data:`VARIANTS` are the workflow's runs (:func:`run_variant`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from sgdstat.config import DEFAULTS
from sgdstat.posterior.sbc import SBCResult, run_sbc

__all__ = ["BRDFSimulation", "SBC_PRIORS", "VARIANTS", "brdf_replication", "run_variant"]


@dataclass(frozen=True)
class BRDFSimulation:
    """Settings of one BRDF SBC replication.

    Attributes
    ----------
    model : str
        A registered model (:mod:`sgdstat.models.registry`).
    kind : str
        Likelihood kind (``"gaussian_cbrt"`` or ``"gaussian_log"``; Gaussian noise in
        the transformed space is simulated).
    dims : tuple of int
        Reduced MERL grid ``(n_theta_h, n_theta_d, n_phi_d)``.
    grazing_cut_deg : float
        Cut of :meth:`sgdstat.data.dataset.Material.channel`.
    misfit : float
        Structured misfit (0: none): a field of the misfit law of
        :mod:`sgdstat.posterior.misfit` with a sd of ``misfit`` times the root mean square
        of the transformed model values, with correlation lengths drawn per replication
        as fractions of the axes from ``misfit_lengths``, added to the iid noise.
    misfit_lengths : tuple of 3 (low, high) pairs
        Log-uniform ranges of ``L_a / n_a`` along ``theta_h, theta_d, phi_d``.
    scale : {"sandwich", "temper", "none"}
        Honest-scale method of the posterior.
    n_sub : int
        Subsample of the posterior's likelihood (0: all samples, no control variate).
    nsteps, burn : int
        Fixed chain length and burn-in of each replication (steps), run in chunks of
        ``SamplerConfig.chunk`` (500) steps, between which the ``"laplace"`` proposal is
        refitted as in the workflow.
    nwalkers : int
    moves : str
        Sampler moves (:data:`sgdstat.posterior.moves.MOVES`).

    The defaults of the fields that the configuration sets are the schema's
    (:data:`sgdstat.config.DEFAULTS`: ``model``, ``kind``, ``dims``, ``nsteps`` and ``burn``
    from ``sbc``, the cut from ``data``, ``scale``, ``nwalkers`` and ``moves`` from
    ``posterior``).
    """

    model: str = DEFAULTS["sbc"]["model"]
    kind: str = DEFAULTS["sbc"]["likelihood"]
    dims: tuple = DEFAULTS["sbc"]["grid"]
    grazing_cut_deg: float = DEFAULTS["data"]["grazing_cut_deg"]
    misfit: float = 0.0
    misfit_lengths: tuple = ((0.08, 0.3), (0.08, 0.3), (1.0, 3.0))
    scale: str = DEFAULTS["posterior"]["scale"]
    n_sub: int = 0
    nsteps: int = DEFAULTS["sbc"]["steps"]
    burn: int = DEFAULTS["sbc"]["burn"]
    nwalkers: int = DEFAULTS["posterior"]["nwalkers"]
    moves: str = DEFAULTS["posterior"]["moves"]


def _simulate_channel(sim: BRDFSimulation, truth: Mapping, rng: np.random.Generator):
    """One simulated channel and the pseudo-true noise scale.

    ``T(y) = T(f) + sigma * eps + a * u`` (:meth:`sgdstat.data.synth.NoiseModel.simulate`
    of the likelihood's own noise kind), with ``eps`` iid normal, ``u`` a standardised
    misfit field (:func:`sgdstat.posterior.misfit.simulate_field`) and ``a`` the
    ``misfit`` fraction of the root mean square of ``T(f)``.

    Returns
    -------
    data : sgdstat.data.dataset.ChannelData
    sigma_ref : float
        The root mean square of ``misfit * T(f) * u + sigma * eps`` over the samples'
        expectation: what the iid likelihood's ``sigma`` estimates.
    """
    from sgdstat.data.scales import transform
    from sgdstat.data.synth import LIKELIHOOD_NOISE, NoiseModel, synthesize
    from sgdstat.posterior.misfit import simulate_field

    if sim.kind not in LIKELIHOOD_NOISE:
        raise ValueError(f"SBC simulates Gaussian kinds only, got {sim.kind!r}")
    model_params = {k: v for k, v in truth.items() if k != "sigma"}
    clean = synthesize(sim.model, model_params, dims=tuple(sim.dims),
                       noise=NoiseModel(kind="none"), seed=int(rng.integers(2**31)))
    data = clean.channel(0, grazing_cut_deg=sim.grazing_cut_deg)
    t = transform(sim.kind, data.value, data.cos_i)
    field = None
    sigma_ref = float(truth["sigma"])
    if sim.misfit > 0:
        lengths = [n * float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
                   for n, (lo, hi) in zip(sim.dims, sim.misfit_lengths, strict=True)]
        u = simulate_field(tuple(sim.dims), lengths, rng)[(data.i, data.j, data.k)]
        amplitude = sim.misfit * float(np.sqrt(np.mean(t**2)))
        field = amplitude * u
        sigma_ref = float(np.hypot(truth["sigma"], amplitude))
    noise = NoiseModel(kind=LIKELIHOOD_NOISE[sim.kind], sigma=float(truth["sigma"]))
    value = noise.simulate(data.value, rng, field, cos_i=data.cos_i)
    return data.take(np.arange(len(data)), value=value), sigma_ref


def brdf_replication(sim: BRDFSimulation, prior_config: Mapping) -> Callable:
    """Build the ``replicate`` callable of :func:`run_sbc` for a BRDF model.

    Each replication simulates a channel (:func:`_simulate_channel`), fits it by maximum
    likelihood (:func:`sgdstat.fit.mle.fit_channel`, all samples, the default multi-start
    design) and samples the posterior with the workflow's own builder
    (:func:`sgdstat.posterior.sampler.sample_posterior`: honest scale, subsample and
    control variate, start, moves, restarts and exactness check), for a fixed number of
    steps.

    Parameters
    ----------
    sim : BRDFSimulation
    prior_config : mapping
        Prior of :class:`~sgdstat.posterior.priors.Prior`; the same prior generates and
        analyses the data.

    Returns
    -------
    callable
        ``replicate(truth, seed) -> (draws array[m, d], info dict)``; ``info`` holds
        ``sigma_ref`` (the pseudo-true ``sigma`` under a misfit), the run's ``n_eff``,
        ``acceptance``, ``tau_max``, ``rhat_max``, the exactness ``exact_sd`` and the
        number of parameters pinned on a bound.
    """
    from sgdstat.fit.mle import fit_channel
    from sgdstat.posterior.diagnostics import ConvergenceCriteria
    from sgdstat.posterior.ensemble import SamplerConfig
    from sgdstat.posterior.sampler import sample_posterior

    # fixed length (never stopped as converged or given up), in chunks of the
    # sampler's default length, between which the laplace proposal is refitted as in
    # the workflow
    cfg = SamplerConfig(
        nwalkers=sim.nwalkers,
        chunk=min(SamplerConfig.chunk, sim.nsteps),
        max_steps=sim.nsteps,
        moves=sim.moves,
        progress=False,
        give_up_after=1.0,
        criteria=ConvergenceCriteria(min_tau_multiple=np.inf, ess_min=0.0),
    )

    def replicate(truth, seed):
        rng = np.random.default_rng(seed)
        data, sigma_ref = _simulate_channel(sim, truth, rng)
        fit = fit_channel(data, sim.model, sim.kind, subsample=None)
        res = sample_posterior(data, sim.model, sim.kind, fit.params, prior_config=prior_config,
                               scale=sim.scale, n_sub=sim.n_sub, config=cfg, seed=seed)
        d = res.ensemble.diagnostics
        kept = res.ensemble.chain[sim.burn :: d.thin]
        nat = res.coords.to_natural(kept.reshape(-1, kept.shape[-1]))
        draws = np.column_stack([np.asarray(nat[n]).reshape(-1) for n in res.coords.space.names])
        info = {
            "sigma_ref": sigma_ref,
            "n_eff": float(res.scale.n_eff),
            "acceptance": float(np.mean(d.acceptance)),
            "tau_max": float(np.max(d.tau)),
            "rhat_max": float(np.max(d.rhat)),
            "exact_sd": float(res.exactness.sd),
            "pinned": len(res.scale.pinned),
        }
        return draws, info

    return replicate


SBC_PRIORS = {
    "rho_d": {"dist": "uniform", "low": 0.02, "high": 0.5},
    "rho_s": {"dist": "uniform", "low": 0.2, "high": 2.0},
    "alpha": {"dist": "loguniform", "low": 0.05, "high": 0.5},
    "m": {"dist": "loguniform", "low": 0.05, "high": 0.5},
    "p": {"dist": "uniform", "low": 0.0, "high": 1.5},
    "sigma": {"dist": "loguniform", "low": 0.005, "high": 0.05},
    "fresnel": {"f0_max": 1.0, "f_normal_min": 0.0},
}
"""Prior of the SBC runs: narrower than :data:`~sgdstat.posterior.priors.DEFAULT_PRIORS`
so that every simulated material has a visible, resolvable lobe on a reduced grid (SBC is
valid for any proper prior as long as the same one simulates and analyses)."""

VARIANTS = {
    "iid": {"misfit": 0.0, "scale": "sandwich"},
    "misfit": {"misfit": 0.03, "scale": "sandwich"},
    "misfit_subsample": {"misfit": 0.03, "scale": "sandwich",
                         "n_sub": DEFAULTS["posterior"]["subsample"]},
    "misfit_temper": {"misfit": 0.03, "scale": "temper"},
    "misfit_none": {"misfit": 0.03, "scale": "none"},
}
"""The SBC runs of the workflow, all with the default honest scale unless named: iid noise;
structured misfit (a relative model error of 3% of the cube-root value, correlated over
8-30% of the ``theta`` axes and along all of ``phi_d``, as in the stand-ins' residuals)
on top of it, with all samples, with the default run's subsample of 4,000 and its
control variate, with the scalar temper instead of the sandwich, and with no
correction."""


def run_variant(
    variant: str,
    *,
    replications: int,
    grid,
    seed: int,
    model: str = DEFAULTS["sbc"]["model"],
    kind: str = DEFAULTS["sbc"]["likelihood"],
    nsteps: int = DEFAULTS["sbc"]["steps"],
    burn: int = DEFAULTS["sbc"]["burn"],
    L: int = 99,
    progress: bool = True,
    overrides: Mapping | None = None,
) -> SBCResult:
    """One SBC variant of :data:`VARIANTS` with :data:`SBC_PRIORS`.

    Parameters
    ----------
    variant : str
        Key of :data:`VARIANTS`.
    replications : int
    grid : sequence of 3 int
        Reduced MERL grid.
    seed : int
    model, kind : str
        Model and Gaussian likelihood kind.
    nsteps, burn : int
        Fixed chain length and burn-in per replication.
    L : int
        Draws per rank.
    progress : bool
    overrides : mapping, optional
        :class:`BRDFSimulation` fields replacing those of the variant.

    Returns
    -------
    SBCResult
        With a misfit the rank and coverage of ``sigma`` use ``sigma_ref``.
    """
    from sgdstat.fit.transforms import parameter_space
    from sgdstat.posterior.priors import Prior

    if variant not in VARIANTS:
        raise ValueError(f"unknown SBC variant {variant!r}; expected one of {sorted(VARIANTS)}")
    sim = BRDFSimulation(
        model=model,
        kind=kind,
        dims=tuple(int(g) for g in grid),
        nsteps=nsteps,
        burn=burn,
        **{**VARIANTS[variant], **dict(overrides or {})},
    )
    prior = Prior(parameter_space(model, kind).names, SBC_PRIORS)
    result = run_sbc(
        brdf_replication(sim, SBC_PRIORS),
        prior,
        replications,
        L=L,
        seed=seed,
        progress=progress,
        reference={"sigma": "sigma_ref"} if sim.misfit > 0 else None,
    )
    result.meta = {"variant": variant, **{k: getattr(sim, k) for k in sim.__dataclass_fields__}}
    return result
