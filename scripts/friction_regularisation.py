"""Why ShellIntegrator's friction is not regularised: the regularised law, measured on one bead.

    python scripts/friction_regularisation.py

A bead of mass m pressed by N, pulled along the surface by F = 0.5 mu N (below the threshold:
Coulomb's law holds it still), integrated with the package's kick-drift scheme (T = 0, no Langevin
friction), in plain numpy:
- the impulse-limited step (ShellIntegrator's): v -> v + dt F/m, then |v| reduced by at most
  mu N dt / m;
- the regularised law F_t = -mu N v / sqrt(v^2 + v_eps^2), explicit, for several v_eps.
Prints, for each, the creep speed after 20000 steps (at the package's dt = 5e-4, or 1/50 of the
largest stable step where that is smaller, so that the kick dt F / m is small beside it; analytic
for the regularised law: v_eps F / sqrt((mu N)^2 - F^2)), the distance crept in the study's
compression time at full size (L0 = 100 to L/L0 = 0.5 at v = -1e-4: 5e5 tau), and the largest
stable time step found by bisection (the bead, launched at three times its creep speed, settles
to it), against the package's default 5e-4.
"""

from __future__ import annotations

import numpy as np

M, N, MU, PULL = 1.0, 20.0, 0.3, 0.5 * 0.3 * 20.0
T_STUDY = 5e5  # tau: L0 = 100 to L/L0 = 0.5 at |v| = 1e-4


def creep(v_eps: float | None, dt: float, steps: int = 20000, v0: float = 0.0) -> float:
    """The bead's velocity after ``steps`` steps from v0 (v_eps None: the impulse-limited step);
    inf where it ran away."""
    v = v0
    for _ in range(steps):
        v += dt * PULL / M
        if v_eps is None:
            limit = MU * N * dt / M
            v = 0.0 if abs(v) <= limit else v - np.sign(v) * limit
        else:
            v -= dt * MU * N * v / np.sqrt(v * v + v_eps * v_eps) / M
        if abs(v) > 1e3:
            return np.inf
    return v


def exact_creep(v_eps: float) -> float:
    """The regularised law's steady creep speed under the pull: v_eps F / sqrt((mu N)^2 - F^2)."""
    return v_eps * PULL / np.sqrt((MU * N) ** 2 - PULL**2)


def stable_dt(v_eps: float) -> float:
    """The largest dt (bisection over 1e-7 to 1e-2) at which the regularised bead settles to within
    10% of its creep speed, from three times that speed (linearised: dt < 2 m / (dF_t/dv), about
    0.5 v_eps here)."""
    lo, hi = 1e-7, 1e-2
    for _ in range(24):
        mid = np.sqrt(lo * hi)
        v = creep(v_eps, mid, steps=4000, v0=3 * exact_creep(v_eps))
        # (v after the friction: the steady state's v_eps F / sqrt(...) less the kick dt F / m)
        ok = abs(v - (exact_creep(v_eps) - mid * PULL / M)) < 0.1 * exact_creep(v_eps)
        lo, hi = (mid, hi) if ok else (lo, mid)
    return lo


def main() -> int:
    print(f"m = {M}, N = {N}, mu = {MU}, pull F = {PULL} (= 0.5 mu N)")
    head = f"{'law':28s} {'dt':>8s} {'creep speed':>12s} {'analytic':>10s} {'crept in 5e5 tau':>17s}"
    print(head + f" {'largest stable dt':>18s}")
    v = creep(None, 5e-4)
    print(
        f"{'impulse-limited (package)':28s} {5e-4:8.2g} {v:12.3g} {0.0:10.3g} {v * T_STUDY:17.3g} "
        f"{'none':>18s}"
    )
    for v_eps in (1e-2, 1e-3, 1e-4):
        limit = stable_dt(v_eps)
        dt = min(5e-4, 0.02 * limit)
        v = creep(v_eps, dt)
        print(
            f"{f'regularised, v_eps = {v_eps:g}':28s} {dt:8.2g} {v:12.3g} {exact_creep(v_eps):10.3g} "
            f"{v * T_STUDY:17.3g} {limit:18.3g}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
