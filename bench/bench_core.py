"""Benchmark: railgrip's nonsmooth stepper against scipy.integrate.solve_ivp on the paper scenario.

Run from the repository root:  python bench/bench_core.py [--quick]

Measured in one run (figures and findings: bench/RESULTS_core.md):

1. railgrip at its default physics step (10 kHz): simulated seconds per wall second (best of 3), and the error
   against a converged run (160 kHz; 80 kHz shown against it to bound the reference's own error) in onset time,
   peak wheel spin v_s = r*omega - v (max over the 1 ms samples) and end of vibration (last slip event).
2. The way a user would otherwise do it: solve_ivp on eqs. (7a)-(7c) with the set-valued Gamma of (5a)
   replaced by the tanh-regularised law T_f(v_ss) = phi(|v_ss|) * tanh(v_ss/eps)  (Lewandowski et al. 2022,
   eqs. (5b), (7a)-(7d)):
   a. massless contact, T = T_f(v_ss), so v_ss is the state:  beta*T_f'(v_ss)*v_ss' = v_s - alpha*V*T - v_ss.
      T_f' vanishes at the fold (the maximum of T_f, just below T0): v_ss' is unbounded there.
   b. the remedy: a contact mass mu [kg] between the creep spring and the friction interface, with a slip
      viscosity eta [N·s/m] in parallel with the friction, overdamped (mu < eta^2*beta/4):
          beta*T' = v_s - alpha*V*T - v_ss,   mu*v_ss' = T - T_f(v_ss) - eta*v_ss.
      As mu, eta -> 0 (mu << eta^2 beta) its jump tends to railgrip's: T from T0 to T01 with a slip of
      beta*(T0 - T01).  At finite eta the contact re-adheres at the lower fold of T_f + eta*v_ss,
      T ~ T01 + eta*v0s*(1 + ln((T0 - T01)/(eta*v0s))), not at T01.
   Slip events of the scipy runs: v_ss crossing 0.1 m/s upwards (solve_ivp events); the fold passage and the
   jump take microseconds, so the threshold is immaterial at the accuracies shown.
3. The goals: >= 100x real time at the default step, onset within 0.1 ms and end of vibration within 10 ms of the
   converged run, faster than the scipy baseline.

Not a test: it prints a table.  Wall times are of one process on whatever machine runs it.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from railgrip_core.runs.scenario import load_scenario, simulate  # noqa: E402

SCENARIO = load_scenario(ROOT / "config" / "scenarios" / "paper_emu.yaml")
P = SCENARIO.params
SLIP_THRESHOLD = 0.1  # [m/s] v_ss above which a scipy run counts as slipping (event crossing upwards)
# The remedy's regularisation (formulation b): overdamped, mu < eta^2*beta/4 = 1.75e-5 kg for eta = 10 N·s/m.
CONTACT_MASS = 1.0e-5  # mu [kg]
SLIP_VISCOSITY = 10.0  # eta [N·s/m]
RTOL = 1.0e-6
ATOL_FIXED = (1.0e-9, 1.0e-9, 1.0e-3)  # v [m/s], omega [rad/s], T [N]; v_ss gets 1e-2*eps [m/s]
WALL_CAP = 50.0  # [s] a scipy run still going after this is stopped and reported as stalled
BUDGET = 170.0  # [s] the whole bench must finish in < 3 min: a scipy case that might overrun it is skipped


# --- railgrip ------------------------------------------------------------------------------------------------

def railgrip_run(rate: float) -> dict:
    """The paper scenario at physics rate `rate` [Hz]: wall time [s] and the three measured quantities."""
    scenario = dataclasses.replace(SCENARIO, physics_rate=rate)
    start = time.perf_counter()
    samples, sim = simulate(scenario)
    wall = time.perf_counter() - start
    onsets = sim.onset_times[0]
    spin = P.wheel_radius * samples.wheel_speed - samples.vehicle_speed
    return {"wall": wall, "onset": onsets[0], "end": onsets[-1], "peak": float(spin.max()), "events": len(onsets)}


# --- the scipy baseline ----------------------------------------------------------------------------------------

class WallCap(Exception):
    pass


def torque(t: float) -> float:
    """M(t) [N·m] of the scenario's piecewise-linear table, scalar (np.interp costs more than the rest of the RHS)."""
    times, values = SCENARIO.torque.times, SCENARIO.torque.torques
    if t <= times[0]:
        return values[0]
    for i in range(1, len(times)):
        if t <= times[i]:
            return values[i - 1] + (values[i] - values[i - 1]) * (t - times[i - 1]) / (times[i] - times[i - 1])
    return values[-1]


def regularised_friction(u: float, eps: float) -> tuple[float, float]:
    """T_f(u) = phi(|u|)*tanh(u/eps) [N] and dT_f/du [N·s/m] for slip velocity u [m/s], eps [m/s]."""
    t0, t01, v0s = P.adhesion_force, P.sliding_force, P.friction_decay_velocity
    decay = math.exp(-abs(u) / v0s)
    magnitude = t01 + (t0 - t01) * decay
    th = math.tanh(u / eps)
    slope = -(t0 - t01) / v0s * decay * abs(th) + magnitude * (1.0 - th * th) / eps
    return magnitude * th, slope


def fold_velocity(eps: float) -> float:
    """v_ss at the maximum of T_f (where T_f' = 0) [m/s], by bisection."""
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if regularised_friction(mid, eps)[1] > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _capped(fun, cap: float, progress: dict):
    start = time.perf_counter()

    def wrapped(t, y):
        progress["t"] = max(progress["t"], t)
        progress["nfev"] += 1
        if time.perf_counter() - start > cap:
            raise WallCap
        return fun(t, y)
    return wrapped


def massless_run(eps: float, method: str, cap: float) -> dict:
    """Formulation (a): state (v, omega, v_ss), T = T_f(v_ss).  Reports where and how the solver stops."""
    m, J, r, alpha, beta = P.mass, P.inertia, P.wheel_radius, P.creep_alpha, P.creep_beta

    def rhs(t, y):
        v, w, u = y
        force, slope = regularised_friction(u, eps)
        return [2.0 * force / m, (torque(t) - 2.0 * force * r) / J,
                (r * w - v - alpha * (r * w + v) * force - u) / (beta * slope)]

    progress = {"t": 0.0, "nfev": 0}
    start = time.perf_counter()
    try:
        sol = solve_ivp(_capped(rhs, cap, progress), (0.0, SCENARIO.duration), [0.0, 0.0, 0.0], method=method,
                        rtol=RTOL, atol=[*ATOL_FIXED[:2], 1e-2 * eps])
        outcome = "finished" if sol.status == 0 else f"failed: {sol.message}"
        t_stop, u_stop = float(sol.t[-1]), float(sol.y[2, -1])
    except WallCap:
        outcome, t_stop, u_stop = f"stalled: no progress, stopped after {cap:.0f} s wall", progress["t"], float("nan")
    return {"wall": time.perf_counter() - start, "outcome": outcome, "t_stop": t_stop, "u_stop": u_stop,
            "nfev": progress["nfev"], "fold": fold_velocity(eps)}


def contact_mass_run(eps: float, method: str, cap: float, mu: float = CONTACT_MASS, eta: float = SLIP_VISCOSITY,
                     rtol: float = RTOL) -> dict:
    """Formulation (b): state (v, omega, T, v_ss) with contact mass mu [kg] and slip viscosity eta [N·s/m]."""
    m, J, r, alpha, beta = P.mass, P.inertia, P.wheel_radius, P.creep_alpha, P.creep_beta

    def rhs(t, y):
        v, w, force, u = y
        friction, _ = regularised_friction(u, eps)
        return [2.0 * force / m, (torque(t) - 2.0 * force * r) / J,
                (r * w - v - alpha * (r * w + v) * force - u) / beta, (force - friction - eta * u) / mu]

    def jac(t, y):
        v, w, force, u = y
        _, slope = regularised_friction(u, eps)
        return [[0.0, 0.0, 2.0 / m, 0.0], [0.0, 0.0, -2.0 * r / J, 0.0],
                [(-1.0 - alpha * force) / beta, (r - alpha * r * force) / beta, -alpha * (r * w + v) / beta,
                 -1.0 / beta],
                [0.0, 0.0, 1.0 / mu, -(slope + eta) / mu]]

    def slipping(t, y):
        return y[3] - SLIP_THRESHOLD
    slipping.direction = 1.0

    def readhering(t, y):
        return y[3] - SLIP_THRESHOLD
    readhering.direction = -1.0

    n = SCENARIO.n_samples()
    t_eval = np.minimum(np.arange(1, n + 1) / SCENARIO.publish_rate, SCENARIO.duration)  # the 1 ms sample grid
    progress = {"t": 0.0, "nfev": 0}
    start = time.perf_counter()
    out = {"eps": eps, "mu": mu, "eta": eta, "method": method}
    try:
        sol = solve_ivp(_capped(rhs, cap, progress), (0.0, SCENARIO.duration), [0.0, 0.0, 0.0, 0.0],
                        method=method, rtol=rtol, atol=[*ATOL_FIXED, 1e-2 * eps], jac=jac, events=(slipping, readhering),
                        t_eval=t_eval)
        events = sol.t_events[0]
        spin = r * sol.y[1] - sol.y[0]
        out.update(outcome="finished" if sol.status == 0 else f"failed at t = {sol.t[-1]:.4f} s: {sol.message}",
                   finished=sol.status == 0, events=len(events),
                   onset=float(events[0]) if len(events) else math.nan,
                   end=float(events[-1]) if len(events) else math.nan,
                   peak=float(spin.max()) if spin.size else math.nan,
                   readhesion_force=float(np.median(sol.y_events[1][:, 2])) if len(sol.t_events[1]) else math.nan)
    except WallCap:
        out.update(outcome=f"stalled at t = {progress['t']:.4f} s after {cap:.0f} s wall", finished=False, events=0,
                   onset=math.nan, end=math.nan, peak=math.nan, readhesion_force=math.nan)
    out.update(wall=time.perf_counter() - start, nfev=progress["nfev"])
    return out


# --- report ------------------------------------------------------------------------------------------------------

def fmt(x: float, spec: str = ".2e") -> str:
    return "—" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="80 kHz reference (40 kHz against it), one eps, shorter caps (about 40 s)")
    args = parser.parse_args()
    wall_start = time.perf_counter()
    print(f"railgrip bench_core  python {platform.python_version()}  numpy {np.__version__}  scipy {scipy.__version__}"
          f"  {platform.machine()}  cpus {__import__('os').cpu_count()}" + ("  [--quick]" if args.quick else ""))

    default_rate = SCENARIO.physics_rate
    runs = [railgrip_run(default_rate) for _ in range(3)]
    best = min(runs, key=lambda d: d["wall"])
    ref_rate, check_rate = (80000.0, 40000.0) if args.quick else (160000.0, 80000.0)
    check = railgrip_run(check_rate)
    ref = railgrip_run(ref_rate)
    err = lambda d, k: abs(d[k] - ref[k])
    rtf = SCENARIO.duration / best["wall"]

    print(f"\n1. railgrip, paper scenario ({SCENARIO.duration} s), reference = {ref_rate / 1e3:.0f} kHz run "
          f"(onset {ref['onset']:.9f} s, end {ref['end']:.9f} s, peak v_s {ref['peak']:.9f} m/s, {ref['events']} events)")
    print(f"{'run':<26}{'wall [s]':>10}{'x real time':>13}{'onset err [s]':>15}{'peak v_s err':>14}{'end err [s]':>13}{'events':>8}")
    print(f"{'railgrip 10 kHz (best/3)':<26}{best['wall']:>10.3f}{rtf:>13.1f}{err(best, 'onset'):>15.2e}"
          f"{err(best, 'peak'):>14.2e}{err(best, 'end'):>13.2e}{best['events']:>8}")
    walls = ", ".join(f"{d['wall']:.3f}" for d in runs)
    print(f"  (3 runs: {walls} s wall)")
    print(f"{f'railgrip {check_rate / 1e3:.0f} kHz vs ref':<26}{check['wall']:>10.3f}"
          f"{SCENARIO.duration / check['wall']:>13.1f}{err(check, 'onset'):>15.2e}{err(check, 'peak'):>14.2e}"
          f"{err(check, 'end'):>13.2e}{check['events']:>8}")
    print(f"{f'railgrip {ref_rate / 1e3:.0f} kHz (ref)':<26}{ref['wall']:>10.3f}{SCENARIO.duration / ref['wall']:>13.1f}")

    print("\n2a. solve_ivp, massless contact, v_ss as state (beta*T_f'(v_ss)*v_ss' = v_s - alpha*V*T - v_ss),"
          f" eps = 1e-4 m/s, rtol {RTOL:g}, atol (1e-9 m/s, 1e-9 rad/s, 1e-2*eps)")
    cap_a = 3.0 if args.quick else 5.0
    for method in ("Radau", "BDF", "LSODA"):
        d = massless_run(1.0e-4, method, cap_a)
        print(f"  {method:<6} {d['outcome']}; reached t = {d['t_stop']:.6f} s (railgrip onset {ref['onset']:.6f} s),"
              f" v_ss = {fmt(d['u_stop'], '.3e')} m/s (fold at {d['fold']:.3e} m/s), {d['nfev']} RHS calls,"
              f" {d['wall']:.2f} s wall")

    print(f"\n2b. solve_ivp with contact mass mu = {CONTACT_MASS:g} kg and slip viscosity eta = {SLIP_VISCOSITY:g} N·s/m"
          f" (overdamped: mu < eta^2*beta/4 = {SLIP_VISCOSITY ** 2 * P.creep_beta / 4:.2e} kg), analytic Jacobian,"
          f" rtol {RTOL:g}, atol (1e-9 m/s, 1e-9 rad/s, 1e-3 N, 1e-2*eps)")
    cases = [(1.0e-4, "Radau")] if args.quick else [(1.0e-4, "Radau"), (3.0e-5, "Radau"),
                                                  (1.0e-5, "Radau"), (1.0e-4, "BDF"), (1.0e-4, "LSODA")]
    cap_b = 40.0 if args.quick else WALL_CAP
    print(f"  {'eps [m/s]':<10}{'method':<7}{'wall [s]':>9}{'onset err':>11}{'peak v_s err':>14}{'end err':>11}"
          f"{'events':>8}{'T re-stick [N]':>16}  outcome")
    results = []
    for eps, method in cases:
        if time.perf_counter() - wall_start > BUDGET - cap_b:
            print(f"  {eps:<10.0e}{method:<7} skipped: the bench's {BUDGET:.0f} s budget would not allow its wall cap")
            continue
        d = contact_mass_run(eps, method, cap_b)
        results.append(d)
        print(f"  {eps:<10.0e}{method:<7}{d['wall']:>9.2f}{fmt(abs(d['onset'] - ref['onset'])):>11}"
              f"{fmt(d['peak'] - ref['peak'], '+.2e'):>14}{fmt(d['end'] - ref['end'], '+.2e'):>11}{d['events']:>8}"
              f"{fmt(d['readhesion_force'], '.0f'):>16}  {d['outcome']}")
    print(f"  (T re-stick: median force where v_ss falls back through {SLIP_THRESHOLD:g} m/s; railgrip re-adheres at T01 = {P.sliding_force:.0f} N after every jump; {ref['events']} events)")

    finished = [d for d in results if d["finished"]]
    onset_rg = err(best, "onset")
    if finished:
        # the scipy run to compare with: the finished one with the best onset accuracy (none reaches railgrip's)
        chosen = min(finished, key=lambda d: abs(d["onset"] - ref["onset"]))
        ratio = chosen["wall"] / best["wall"]
        print(f"\n  chosen baseline: eps = {chosen['eps']:g} m/s, {chosen['method']} (best onset of the finished runs:"
              f" {abs(chosen['onset'] - ref['onset']):.2e} s vs railgrip's {onset_rg:.2e} s)"
              f"\n  speed: railgrip {best['wall']:.3f} s vs solve_ivp {chosen['wall']:.2f} s -> railgrip {ratio:.0f}x faster")
    else:
        chosen, ratio = None, math.nan
        print("\n  no scipy run finished the scenario: no speed ratio")

    print("\n3. goals")
    goals = [
        (">= 100x real time at the default step", rtf >= 100.0, f"{rtf:.1f}x"),
        ("onset within 0.1 ms of the converged run", onset_rg <= 1e-4, f"{onset_rg:.2e} s"),
        ("end of vibration within 10 ms", err(best, "end") <= 1e-2, f"{err(best, 'end'):.2e} s"),
        ("faster than the scipy baseline", chosen is not None and ratio > 1.0, f"{ratio:.0f}x" if chosen else "n/a"),
    ]
    for name, ok, value in goals:
        print(f"  [{'PASS' if ok else 'FAIL'}] {name}: {value}")
    print(f"\nbench wall time {time.perf_counter() - wall_start:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
