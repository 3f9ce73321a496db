#!/usr/bin/env python3
"""Seeded held-out problem families, as .npz files qpbenchmark.Problem.load reads.

    python families.py OUT_DIR [--seed S] [--count K] [--families CMPC,PSD,DEGEN,INFEAS]

"Solve the class, not the files": besides the public MPC set, these
families are generated afresh from a seed and judged the same way
(mpc_success.py). K problems per family (default 10), named FAMILY_k:

* CMPC: condensed linear MPC of a random discrete LTI system (nx 2-6,
  nu 1-3, horizon N 10-40, n = nu N <= 120), spectral radius 0.7-1.1
  (stable and unstable), cost sum_k (x_k - r)'Q (x_k - r) + u_k'R u_k
  with the terminal weight equal to Q and a set point r on the bounded
  components; input box as lb/ub (a fraction 0.3-0.9 of the range of the
  unconstrained optimal inputs), two-sided state bounds on 1..nx state
  components as G/h rows (a fraction f of the range of the states under
  the input-box-only optimum, f above the smallest f* clarabel finds
  feasible, found by bisection; so bounds bind); x0 random; checked
  feasible with clarabel (the system is redrawn otherwise).
* PSD: P = B B' of rank r < n (r = 0, an LP, for k % 4 == 0), inequality
  rows G, 1-3 equalities A x = b, finite box; feasible by construction
  around a point of the box interior (some rows active there).
* DEGEN: dense QPs with ill-conditioned P (condition 1e6-1e9), duplicated
  rows, rows that are linear combinations of others (non-negative ones,
  implied and active with their parts, and free ones), duplicated and
  combined equalities, zero rows whose right-hand side is zero up to
  rounding (h = +-1e-17, 0; b = 1e-17), sometimes a fixed variable
  (lb = ub); feasible by construction (up to those 1e-17).
* INFEAS: infeasible QPs: contradictory inequality pairs or combinations
  (a'x <= alpha, b'x <= beta, (a+b)'x >= alpha + beta + delta), or an
  equality beyond the box; delta >= 1e-3 relative, so that the verdict is
  not a matter of tolerance. Written to OUT_DIR/infeasible/ so that
  `mpc_success.py OUT_DIR` only sees the feasible families; check them with
  infeasible_check.py OUT_DIR/infeasible.

Each problem draws from its own generator, np.random.default_rng([seed,
family, k]), so a larger --count keeps the first problems. Files are
written by qpbenchmark.Problem(...).save (np.savez; absent fields are
pickled None, which Problem.load reads back as None). OUT_DIR/families.json
records the seed, the parameters of every problem and clarabel's status
on it (default settings).
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from pathlib import Path
from typing import Any, Dict, Tuple

import numpy as np
import qpsolvers
from qpbenchmark import Problem

FAMILIES = ("CMPC", "PSD", "DEGEN", "INFEAS")


def _clarabel(problem: Problem) -> str:
    """Clarabel's status (default settings), e.g. Solved, PrimalInfeasible."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sol = qpsolvers.solve_problem(problem, solver="clarabel", verbose=False)
    return str(sol.extras.get("status", "?")).split(".")[-1]


def _infeasible(status: str) -> bool:
    return status in ("PrimalInfeasible", "AlmostPrimalInfeasible")


# ------------------------------------------------------------------ CMPC


def _lti(rng, nx: int, nu: int, rho: float):
    """A random (A, B) with spectral radius rho."""
    A = rng.standard_normal((nx, nx))
    A *= rho / max(abs(np.linalg.eigvals(A)))
    B = rng.standard_normal((nx, nu))
    return A, B


def _condense(A, B, N: int):
    """Sx (N nx x nx), Su (N nx x N nu): [x_1; ...; x_N] = Sx x0 + Su U."""
    nx, nu = B.shape
    Sx = np.zeros((N * nx, nx))
    Su = np.zeros((N * nx, N * nu))
    Ak = np.eye(nx)
    powers = []
    for k in range(N):
        powers.append(Ak)  # A^k
        Ak = A @ Ak
        Sx[k * nx:(k + 1) * nx] = Ak  # A^(k+1)
    for k in range(N):  # x_{k+1} = sum_{j<=k} A^(k-j) B u_j
        for j in range(k + 1):
            Su[k * nx:(k + 1) * nx, j * nu:(j + 1) * nu] = powers[k - j] @ B
    return Sx, Su


def cmpc(rng, name: str) -> Tuple[Problem, Dict[str, Any]]:
    for attempt in range(20):
        nx = int(rng.integers(2, 7))
        nu = int(rng.integers(1, 4))
        N = int(rng.integers(10, min(40, 120 // nu) + 1))
        rho = float(rng.uniform(0.7, 1.1))
        A, B = _lti(rng, nx, nu, rho)
        Sx, Su = _condense(A, B, N)
        L = rng.standard_normal((nx, nx))
        Q = L @ L.T / nx + 0.1 * np.eye(nx)
        R = np.diag(rng.uniform(0.01, 1.0, nu))
        Qbar = np.kron(np.eye(N), Q)  # the terminal weight is Q too
        Rbar = np.kron(np.eye(N), R)
        P = Su.T @ Qbar @ Su + Rbar
        P = 0.5 * (P + P.T)
        nb = int(rng.integers(1, nx + 1))  # bounded state components
        comps = np.sort(rng.choice(nx, nb, replace=False))
        sel = np.concatenate([k * nx + comps for k in range(N)])
        Sus, Sxs = Su[sel], Sx[sel]
        x0 = float(rng.uniform(1.0, 3.0)) * rng.uniform(-1.0, 1.0, nx)
        # a constant set point on the bounded components
        xref = np.zeros(nx)
        xref[comps] = rng.uniform(-2.0, 2.0, nb)
        q = Su.T @ Qbar @ (Sx @ x0 - np.tile(xref, N))
        # Bounds from the optimum without them, so that they bind: the
        # input box is a fraction of the unconstrained inputs' range; the
        # state bounds a fraction f of the range of the states under the
        # input-box-only optimum, f drawn above the smallest f* at which
        # clarabel finds the QP feasible (bisection: looser bounds stay
        # feasible), so some state bound is active at the optimum (f < 1).
        U = -np.linalg.solve(P, q).reshape(N, nu)
        umax = rng.uniform(0.3, 0.9, nu) * np.maximum(np.abs(U).max(axis=0), 1e-3)
        ub = np.tile(umax, N)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            box_only = qpsolvers.solve_problem(
                Problem(P, q, None, None, None, None, -ub, ub, name), solver="clarabel")
        if not box_only.found:
            continue
        X = (Sx @ x0 + Su @ box_only.x).reshape(N, nx)[:, comps]
        reach = np.maximum(np.abs(X).max(axis=0), 1e-3)
        G = np.vstack([Sus, -Sus])

        def build(f):
            xb = np.tile(f * reach, N)
            h = np.concatenate([xb - Sxs @ x0, xb + Sxs @ x0])
            return Problem(P, q, G, h, None, None, -ub.copy(), ub, name)

        lo_f, hi_f = 0.0, 1.0
        for _ in range(8):
            mid = 0.5 * (lo_f + hi_f)
            if _infeasible(_clarabel(build(mid))):
                lo_f = mid
            else:
                hi_f = mid
        f = hi_f + float(rng.uniform(0.1, 0.5)) * (1.0 - hi_f)
        prob = build(f)
        if not _infeasible(_clarabel(prob)):
            meta = dict(nx=nx, nu=nu, N=N, n=N * nu, rows=int(G.shape[0]),
                        rho=rho, bounded_states=comps.tolist(), xref=xref.tolist(),
                        umax=umax.tolist(), xmax=(f * reach).tolist(),
                        f=f, f_min=hi_f, x0=x0.tolist(), attempt=attempt)
            return prob, meta
    raise RuntimeError(f"{name}: no feasible draw in 20 attempts")


# ------------------------------------------------------------------- PSD


def psd(rng, name: str, k: int) -> Tuple[Problem, Dict[str, Any]]:
    n = int(rng.integers(5, 121))
    r = 0 if k % 4 == 0 else int(rng.integers(1, n))
    B = rng.standard_normal((n, r))
    P = B @ B.T
    P = 0.5 * (P + P.T)
    q = rng.standard_normal(n)
    lo = -rng.uniform(0.5, 3.0, n)
    hi = rng.uniform(0.5, 3.0, n)
    xf = lo + (hi - lo) * rng.uniform(0.1, 0.9, n)  # interior point
    mi = int(rng.integers(1, 2 * n + 1))
    G = rng.standard_normal((mi, n))
    slack = rng.uniform(0.0, 1.0, mi)
    slack[rng.random(mi) < 0.3] = 0.0  # active at xf
    h = G @ xf + slack
    me = int(rng.integers(1, min(3, n - 1) + 1))
    A = rng.standard_normal((me, n))
    b = A @ xf
    prob = Problem(P, q, G, h, A, b, lo, hi, name)
    return prob, dict(n=n, rank=r, m_ineq=mi, m_eq=me)


# ----------------------------------------------------------------- DEGEN


def degen(rng, name: str) -> Tuple[Problem, Dict[str, Any]]:
    n = int(rng.integers(5, 121))
    cond = float(10 ** rng.uniform(6, 9))
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    eig = np.logspace(0, -np.log10(cond), n) * rng.uniform(1, 10)
    P = (U * eig) @ U.T
    P = 0.5 * (P + P.T)
    q = rng.standard_normal(n)
    xf = rng.uniform(-1, 1, n)
    m0 = int(rng.integers(2, n + 1))
    G0 = rng.standard_normal((m0, n))
    s0 = rng.uniform(0.0, 1.0, m0)
    s0[rng.random(m0) < 0.4] = 0.0
    h0 = G0 @ xf + s0
    Gs, hs = [G0], [h0]
    # duplicated rows (same h)
    nd = int(rng.integers(1, max(2, m0 // 3) + 1))
    idx = rng.choice(m0, nd)
    Gs.append(G0[idx])
    hs.append(h0[idx])
    # non-negative combinations: implied, active where their parts are
    nc = int(rng.integers(1, 4))
    for _ in range(nc):
        parts = rng.choice(m0, min(m0, int(rng.integers(2, 4))), replace=False)
        c = rng.uniform(0.2, 2.0, len(parts))
        Gs.append((c @ G0[parts])[None])
        hs.append(np.array([c @ h0[parts]]))
    # free-sign combinations, with a slack from xf (maybe zero)
    nf = int(rng.integers(1, 4))
    for _ in range(nf):
        parts = rng.choice(m0, min(m0, 2), replace=False)
        c = rng.standard_normal(len(parts))
        g = c @ G0[parts]
        Gs.append(g[None])
        hs.append(np.array([g @ xf + (0.0 if rng.random() < 0.5 else rng.uniform(0, 1))]))
    # zero rows with a right-hand side zero up to rounding
    zh = np.array([-1e-17, 1e-17, 0.0])[: int(rng.integers(1, 4))]
    Gs.append(np.zeros((len(zh), n)))
    hs.append(zh)
    G = np.vstack(Gs)
    h = np.concatenate(hs)
    perm = rng.permutation(G.shape[0])
    G, h = G[perm], h[perm]
    # equalities: base, duplicates, a combination, maybe a zero row
    me0 = int(rng.integers(1, min(4, n - 2) + 1))
    A0 = rng.standard_normal((me0, n))
    b0 = A0 @ xf
    As, bs = [A0, A0[[0]]], [b0, b0[[0]]]
    if me0 >= 2:
        c = rng.standard_normal(me0)
        As.append((c @ A0)[None])
        bs.append(np.array([c @ b0]))
    zero_eq = bool(rng.random() < 0.5)
    if zero_eq:
        As.append(np.zeros((1, n)))
        bs.append(np.array([1e-17]))
    A = np.vstack(As)
    b = np.concatenate(bs)
    # box: finite on most variables, some infinite, maybe one fixed
    lb = xf - rng.uniform(0.0, 2.0, n)
    ub = xf + rng.uniform(0.0, 2.0, n)
    free = rng.random(n) < 0.2
    lb[free], ub[free] = -np.inf, np.inf
    fixed = -1
    if rng.random() < 0.5:
        fixed = int(rng.integers(n))
        lb[fixed] = ub[fixed] = xf[fixed]
    prob = Problem(P, q, G, h, A, b, lb, ub, name)
    meta = dict(n=n, cond=cond, m_ineq=int(G.shape[0]), m_eq=int(A.shape[0]),
                base_ineq=m0, duplicated=nd, nonneg_combos=nc, free_combos=nf,
                zero_rows_h=zh.tolist(), zero_eq_row=zero_eq, fixed_var=fixed)
    return prob, meta


# ---------------------------------------------------------------- INFEAS


def infeas(rng, name: str, k: int) -> Tuple[Problem, Dict[str, Any]]:
    n = int(rng.integers(5, 121))
    L = rng.standard_normal((n, n))
    P = L @ L.T / n + 1e-2 * np.eye(n)
    P = 0.5 * (P + P.T)
    q = rng.standard_normal(n)
    xf = rng.uniform(-1, 1, n)
    m = int(rng.integers(1, n + 1))
    G = rng.standard_normal((m, n))
    h = G @ xf + rng.uniform(0.0, 1.0, m)
    lb = -2.0 * np.ones(n)
    ub = 2.0 * np.ones(n)
    A = b = None
    kind = ("pair", "combination", "equality_beyond_box")[k % 3]
    delta = float(10 ** rng.uniform(-3, 0))
    if kind == "pair":  # g'x <= h_i and g'x >= h_i + delta |g|
        i = int(rng.integers(m))
        g = G[i]
        G = np.vstack([G, -g])
        h = np.append(h, -(h[i] + delta * np.linalg.norm(g)))
    elif kind == "combination":  # sum c_j g_j'x >= sum c_j h_j + delta
        parts = rng.choice(m, min(m, int(rng.integers(2, 4))), replace=False)
        c = rng.uniform(0.2, 2.0, len(parts))
        g = c @ G[parts]
        G = np.vstack([G, -g])
        h = np.append(h, -(c @ h[parts] + delta * np.linalg.norm(g)))
    else:  # a'x = b with b beyond max over the box of a'x
        a = rng.standard_normal(n)
        reach = float(np.abs(a) @ ub)
        A = a[None]
        b = np.array([reach * (1 + delta)])
    perm = rng.permutation(G.shape[0])
    G, h = G[perm], h[perm]
    prob = Problem(P, q, G, h, A, b, lb, ub, name)
    return prob, dict(n=n, kind=kind, delta=delta, m_ineq=int(G.shape[0]),
                      m_eq=0 if A is None else 1)


# ------------------------------------------------------------------- CLI


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Generate seeded held-out QP families (.npz).")
    parser.add_argument("out_dir")
    parser.add_argument("--seed", type=int, default=0, help="seed (default 0)")
    parser.add_argument("--count", type=int, default=10, help="problems per family (default 10)")
    parser.add_argument("--families", default=",".join(FAMILIES),
                        help=f"comma-separated subset of {','.join(FAMILIES)}")
    args = parser.parse_args(argv)
    fams = [f.strip() for f in args.families.split(",") if f.strip()]
    for f in fams:
        if f not in FAMILIES:
            raise SystemExit(f"--families: unknown family {f}")
    out = Path(args.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    manifest: Dict[str, Any] = {"seed": args.seed, "count": args.count, "problems": {}}
    for f in fams:
        fi = FAMILIES.index(f)
        target = out / "infeasible" if f == "INFEAS" else out
        target.mkdir(parents=True, exist_ok=True)
        for k in range(args.count):
            rng = np.random.default_rng([args.seed, fi, k])
            name = f"{f}_{k}"
            if f == "CMPC":
                prob, meta = cmpc(rng, name)
            elif f == "PSD":
                prob, meta = psd(rng, name, k)
            elif f == "DEGEN":
                prob, meta = degen(rng, name)
            else:
                prob, meta = infeas(rng, name, k)
            path = target / f"{name}.npz"
            prob.save(str(path))
            back = Problem.load(str(path))  # the round trip mpc_success does
            assert back.name == name and back.q.shape == prob.q.shape
            meta["file"] = str(path.relative_to(out))
            meta["clarabel_status"] = _clarabel(prob)
            manifest["problems"][name] = meta
            print(f"{path}  n={len(prob.q)}  {path.stat().st_size / 1e3:.0f} kB  "
                  f"clarabel {meta['clarabel_status']}", flush=True)
    (out / "families.json").write_text(json.dumps(manifest, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
