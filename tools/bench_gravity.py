"""Benchmark direct-summation self-gravity: DirectGravity's modes against the previous kernel and numpy.

Rates are ordered pair evaluations (i, j) per second: N^2 for one
``DirectGravity.accumulate`` call (each unordered pair is evaluated twice, once
for each side; the source sort and tile set-up are included in the time), rows
x N for the numpy reference. All run in this process on the same particles: two
touching uniform spheres (a target and an impactor of 1/8 of the particles),
h giving about 40 neighbours within 2h, so most pairs are Newtonian, as in an
impact.

Baselines, in the same process:

* ``previous``: the kernel taichi-sph used up to commit e86d529 (an i-parallel,
  j-serial loop over all pairs in the run's precision, every pair through the
  softened formula with one square root and two divisions). Kept here, and only
  here, as the yardstick; timed up to ``previous_max_n``.
* ``numpy``: ``taichi_sph.gravity.direct.direct_sum_numpy`` (float64, vectorised
  over blocks of rows), timed on the first ``numpy_rows`` rows; its answer on
  those rows is the reference of the error columns.

Usage: ``python tools/bench_gravity.py --precision f64 --n 4096 32768``
"""
import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from taichi_sph import backend  # noqa: E402


def _best_time(fn, repeats: int, sync) -> float:
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        sync()
        times.append(time.perf_counter() - t0)
    return min(times)


def _particles(n: int, seed: int = 0):
    """Target (7/8 of the particles, R = 1) touching an impactor (1/8, R = 0.5), equal masses, h ~ 40 neighbours."""
    rng = np.random.default_rng(seed)

    def ball(k, centre, radius):
        u = rng.normal(size=(k, 3))
        return centre + radius * u / np.linalg.norm(u, axis=1)[:, None] * rng.uniform(0, 1, k)[:, None] ** (1 / 3)

    x = np.concatenate([ball(n - n // 8, np.zeros(3), 1.0), ball(n // 8, np.array([1.4, 0.6, 0.0]), 0.5)])
    m = np.full(n, 1.0 / n)
    h = np.full(n, 0.5 * (40.0 * 4.0 * np.pi / 3.0 / n) ** (1.0 / 3.0)) * rng.uniform(0.8, 1.2, n)
    return x, m, h


def previous_kernel(softening):
    """The gravity kernel of commit e86d529 (the baseline): all pairs, softened formula, run's precision."""
    import taichi as ti

    real = backend.current().real

    @ti.kernel
    def accumulate(x: ti.template(), m: ti.template(), h: ti.template(), acc: ti.template(), n: ti.i32):
        ti.loop_config(block_dim=128)
        for i in range(n):
            xi = x[i]
            hi = h[i]
            a = ti.zero(xi)
            for j in range(n):
                d = xi - x[j]
                r = ti.sqrt(d.dot(d))
                hij = 0.5 * (hi + h[j])
                w = ti.select(j != i, m[j], 0.0)
                g, _ = softening.pair(r, 1.0 / r, 1.0 / hij, real)
                a -= (w * g) * d
            acc[i] += a

    return accumulate


def bench_gravity(n_list=(4096, 32768), repeats=3, softening="cubic_spline", numpy_rows=512, previous_max_n=32768):
    """Time DirectGravity (mixed and f64 pair arithmetic), the previous kernel and numpy; one dict per N.

    Uses the running backend (``backend.init`` first to choose arch/precision).
    """
    import taichi as ti

    from taichi_sph.gravity.direct import PRECISIONS, DirectGravity, direct_sum_numpy

    be = backend.current()
    real, npreal = be.real, be.numpy_real
    rows = []
    for n in n_list:
        n = int(n)
        x, m, h = _particles(n)
        X = ti.Vector.field(3, real, n)
        M = ti.field(real, n)
        H = ti.field(real, n)
        A = ti.Vector.field(3, real, n)
        P = ti.field(real, n)
        X.from_numpy(x.astype(npreal))
        M.from_numpy(m.astype(npreal))
        H.from_numpy(h.astype(npreal))
        k = min(n, int(numpy_rows))
        t_np = _best_time(lambda: direct_sum_numpy(x, m, h, 1.0, softening, rows=k), 1, lambda: None)
        acc_np, pot_np = direct_sum_numpy(x, m, h, 1.0, softening, rows=k)
        row = {"n": n, "arch": be.arch, "precision": be.precision, "numpy_pairs_per_s": k * n / t_np}
        if n <= previous_max_n:
            prev = previous_kernel(DirectGravity(1.0, softening).softening)
            prev(X, M, H, A, n)
            ti.sync()
            row["previous_pairs_per_s"] = n * n / _best_time(lambda: prev(X, M, H, A, n), repeats, ti.sync)
        for mode in PRECISIONS:
            grav = DirectGravity(1.0, softening=softening, precision=mode, capacity=n)
            A.fill(0.0)
            grav.accumulate(X, M, H, A, P, n)  # compile (or load from the cache) + first run
            grav.accumulate(X, M, H, A, None, n)
            ti.sync()
            t_acc = _best_time(lambda: grav.accumulate(X, M, H, A, None, n), repeats, ti.sync)
            t_pot = _best_time(lambda: grav.accumulate(X, M, H, A, P, n), repeats, ti.sync)
            A.fill(0.0)
            grav.accumulate(X, M, H, A, P, n)
            err = np.linalg.norm(A.to_numpy()[:k] - acc_np, axis=1) / np.linalg.norm(acc_np, axis=1)
            err_p = np.abs(P.to_numpy()[:k] - pot_np) / np.abs(pot_np)
            row[f"{mode}_pairs_per_s"] = n * n / t_acc
            row[f"{mode}_with_pot_pairs_per_s"] = n * n / t_pot
            row[f"{mode}_rms_rel_err"] = float(np.sqrt(np.mean(err**2)))
            row[f"{mode}_max_rel_err"] = float(max(err.max(), err_p.max()))
        if "previous_pairs_per_s" in row:
            row["mixed_vs_previous"] = row["mixed_pairs_per_s"] / row["previous_pairs_per_s"]
            row["f64_vs_previous"] = row["f64_pairs_per_s"] / row["previous_pairs_per_s"]
        row["mixed_vs_numpy"] = row["mixed_pairs_per_s"] / row["numpy_pairs_per_s"]
        rows.append(row)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--precision", choices=backend.PRECISIONS, default=None, help="f32 or f64 (default: env or f64)")
    ap.add_argument("--arch", choices=backend.ARCHES, default=None, help="cpu, cuda or auto (default: env or cpu)")
    ap.add_argument("--n", type=int, nargs="+", default=[4096, 32768], help="particle numbers")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--softening", choices=("cubic_spline", "exponential"), default="cubic_spline")
    ap.add_argument("--numpy-rows", type=int, default=512, help="rows timed for the numpy reference")
    args = ap.parse_args(argv)
    backend.init(args.arch, args.precision)
    for row in bench_gravity(tuple(args.n), args.repeats, args.softening, args.numpy_rows):
        print({k: (f"{v:.3g}" if isinstance(v, float) else v) for k, v in row.items()})


if __name__ == "__main__":
    main()
