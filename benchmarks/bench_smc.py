"""Speed of pfmocap.smc against pfilter and filterpy.monte_carlo, measured in one run.

Prints two markdown tables: particle-steps per second of a bootstrap filter on
a 4-D linear-Gaussian model for N = 10³ … 10⁶, and the time of one resampling
of N = 10⁶ particles per scheme. Each figure is the median of several runs.

    make bench                      # or: python benchmarks/bench_smc.py [--quick]
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from pfmocap.smc import ParticleFilter, resample
from pfmocap.smc.models import LinearGaussianModel
from timing import median_times


def benchmark_model() -> LinearGaussianModel:
    """Two damped rotations observed through two mixed channels, diagonal noises
    (so that pfilter's own noise and weight helpers express the model exactly)."""
    F = np.array([[0.9, 0.1, 0, 0], [-0.1, 0.9, 0, 0], [0, 0, 0.8, 0.2], [0, 0, -0.2, 0.8]])
    Q = 0.5 * np.eye(4)
    H = np.array([[1.0, 0, 0.5, 0], [0, 1.0, 0, 0.5]])
    return LinearGaussianModel(F, Q, H, 2.0 * np.eye(2), np.zeros(4), np.eye(4))


def run_pfmocap(model: LinearGaussianModel, y: np.ndarray, n: int) -> None:
    ParticleFilter(model, n, resampling="systematic", ess_threshold=0.5, seed=0,
                   use_proposal=False).run(y)


def run_pfilter(model: LinearGaussianModel, y: np.ndarray, n: int, idiomatic: bool) -> None:
    """The same bootstrap filter written for pfilter, which keeps weights in linear space.

    ``idiomatic`` uses pfilter's own helpers, as its README does (``gaussian_noise``
    on the legacy global RNG, ``squared_error`` on masked arrays); otherwise the
    callbacks are hand-tuned numpy (a Generator, a plain Gaussian kernel).
    Both use pfilter's fastest resampler, ``systematic_resample``.
    """
    import pfilter

    sigmas = np.sqrt(np.diag(model.process.cov))
    obs_sigma = float(np.sqrt(model.noise.cov[0, 0]))
    rng = np.random.default_rng(0)
    if idiomatic:
        noise = lambda x: pfilter.gaussian_noise(x, sigmas=sigmas)  # noqa: E731
        weight = lambda h, o: pfilter.squared_error(h, o, sigma=obs_sigma)  # noqa: E731
    else:
        def noise(x):
            return x + rng.standard_normal(x.shape) * sigmas

        def weight(hypotheses, observed):
            d = hypotheses - observed
            return np.exp(np.einsum("ij,ij->i", d, d) / (-2.0 * obs_sigma**2))

    pf = pfilter.ParticleFilter(
        prior_fn=lambda k: model.m0 + rng.standard_normal((k, model.dim)) @ model.prior.chol.T,
        observe_fn=lambda x: x @ model.H.T,
        dynamics_fn=lambda x: x @ model.F.T,
        noise_fn=noise,
        weight_fn=weight,
        resample_fn=pfilter.systematic_resample,
        n_particles=n,
        n_eff_threshold=0.5,
    )
    for obs in y:
        pf.update(obs)


def filter_table(quick: bool) -> list[str]:
    model = benchmark_model()
    sizes = [10**3, 10**4, 10**5] if quick else [10**3, 10**4, 10**5, 10**6]
    steps = {10**3: 200, 10**4: 100, 10**5: 20, 10**6: 5}
    repeats = {10**3: 9, 10**4: 9, 10**5: 9, 10**6: 3}
    rows = ["| N | steps | pfmocap | pfilter, idiomatic | ratio | pfilter, tuned callbacks "
            "| ratio |", "|---:|---:|---:|---:|---:|---:|---:|"]
    for n in sizes:
        _, y = model.simulate(np.random.default_rng(0), steps[n])
        ours, idiomatic, tuned = median_times(
            [lambda n=n, y=y: run_pfmocap(model, y, n),
             lambda n=n, y=y: run_pfilter(model, y, n, idiomatic=True),
             lambda n=n, y=y: run_pfilter(model, y, n, idiomatic=False)], repeats[n])
        work = n * len(y)
        rows.append(f"| {n:.0e} | {len(y)} | {work / ours:,.0f} | {work / idiomatic:,.0f} "
                    f"| {idiomatic / ours:.1f}× | {work / tuned:,.0f} | {tuned / ours:.1f}× |")
    return rows


def resampling_table(quick: bool) -> list[str]:
    from filterpy import monte_carlo

    n = 10**5 if quick else 10**6
    w = np.random.default_rng(1).gamma(1.0, size=n)
    w /= w.sum()
    rng = np.random.default_rng(2)
    cumulative = np.cumsum(w)
    theirs = {
        "multinomial": monte_carlo.multinomial_resample,
        "residual": monte_carlo.residual_resample,
        "stratified": monte_carlo.stratified_resample,
        "systematic": monte_carlo.systematic_resample,
    }
    rows = [f"| scheme (N = {n:.0e}) | pfmocap (ms) | filterpy (ms) | ratio "
            "| numpy searchsorted (ms) |", "|---|---:|---:|---:|---:|"]
    for scheme, reference in theirs.items():
        contenders = [lambda s=scheme: resample(w, s, rng), lambda f=reference: f(w)]
        if scheme in ("stratified", "systematic"):
            offsets = rng.random(n) if scheme == "stratified" else rng.random()
            contenders.append(lambda o=offsets: np.searchsorted(cumulative,
                                                                (np.arange(n) + o) / n))
        ours, slow, *vectorised = median_times(contenders, 5)
        numpy_cell = f"{vectorised[0] * 1e3:.2f}" if vectorised else "—"
        rows.append(f"| {scheme} | {ours * 1e3:.2f} | {slow * 1e3:.1f} | {slow / ours:.0f}× "
                    f"| {numpy_cell} |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller sizes, for a smoke test")
    args = parser.parse_args()
    print(f"# pfmocap.smc benchmark — {platform.processor() or platform.machine()}, "
          f"numpy {np.__version__}, {time.strftime('%Y-%m-%d')}\n")
    print("Bootstrap filter, 4-D linear-Gaussian model, systematic resampling when "
          "ESS < N/2; particle-steps per second (median of several interleaved runs):\n")
    print("\n".join(filter_table(args.quick)))
    print("\nOne resampling (median of several runs):\n")
    print("\n".join(resampling_table(args.quick)))


if __name__ == "__main__":
    main()
