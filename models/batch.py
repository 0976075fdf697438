"""Several damper strategies over one trip at once: the train kernel with a lane per run (issue 15).

A route's vehicle stage runs every strategy over the same sample trip: the same trajectory, the
same road, the same train; only the dampers' laws (and their ranges) differ.
:func:`models.multibody.integrate` runs them one after another, and each run pays, at every
step, for what does not depend on the strategy (the road under the twelve tyres, the steps'
chainage, the cells and segments the tyres are in) and for a right-hand side of short scalar
loops. :func:`integrate_lanes` integrates :data:`LANES` runs in lock-step instead: the state
of every coordinate and point is a row of LANES values (one per run) in flat buffers, the
right-hand side, the Adams-Bashforth step and the damping changes' corrections work on those
rows as vectors (:mod:`models._lanes`: numba's own vectoriser leaves such loops scalar, as it
cannot prove the buffers distinct), and what depends on the trajectory only is computed once
per step for all lanes. The control laws, switch counts and lift-off counts stay per lane.

Each lane computes what :func:`models.multibody.integrate` computes for its run: the same
operations in the same order on the same operands, equal value for value (a zero's sign
aside: a damping change adds no ``-df * 0`` to the coordinates its damper does not move).
``tests/test_lanes.py`` compares every lane with the single run for every strategy, with the
hold at rest, knots and per-lane law parameters.

The hold at rest is per lane: a lane that has come to rest is held (its outputs repeat its
last evaluation) while the others integrate; the right-hand side is evaluated for all lanes
unless all are held, so a held lane saves little until its group holds. All lanes are released
when the train moves (that depends on the trajectory only).

Scope: the route's configuration, Adams-Bashforth 2 (``scheme`` 2 of
:func:`models.multibody.integrate`, its first step a midpoint step), the in-loop sums and the
floor sensors, no other series. Cost (``bench/train.py``): eight strategies in lanes 1.5-1.8
times faster than one after another; a group costs about 4.5 single runs, hence
:data:`MIN_GROUP`.
"""

from __future__ import annotations

import numba
import numpy as np

from models import _lanes
from models._lanes import (
    vab2,
    vadd,
    vadds,
    vaxpy,
    vcopy,
    vdf,
    vdot3,
    vfill,
    vlin2,
    vpair,
    vscale,
    vsel,
    vspring,
    vtyre,
)
from models.control import PASSIVE_CODE, damping_law, damping_laws, reads_acceleration
from models.multibody import (
    _NO_KNOTS,
    STEP_BLOCK,
    Compiled,
    Knots,
    _fill_steps,
    _refill_steps,
    _road_at,
    _unsigned,
    damper_responses,
    signal_accelerations,
)

LANE_ARRAYS = ("dm_cp", "dm_cmin", "dm_cmax", "dm_b1", "dm_b2")
"""The compiled arrays that may differ between lanes (a strategy's damper range and switching
thresholds, :class:`models.control.LawParams`); every other array of the lanes' systems must be
the same."""


LANES = _lanes.LANES
"""Runs integrated together by one call of :func:`integrate_lanes` (a compile-time constant:
the width of :mod:`models._lanes`' vector rows); fewer runs are padded with copies of the
first, more are run a group of LANES at a time."""

MIN_GROUP = 5
"""The fewest runs worth a group of :data:`LANES` (the rest padded): a group costs about as
much as 4.5 runs one at a time (``bench/train.py``), so :func:`models.train.simulate_lanes`
runs a smaller remainder one at a time."""


@numba.njit(cache=True, inline="always")
def _copy_held(held, npt, n, pz, pv, kv, to_pz, to_pv, to_kv):
    """Copy the held lanes' point states (``pz``, ``pv``: npt rows) and slopes (``kv``: n
    rows) into ``to_pz``, ``to_pv``, ``to_kv``: saved before a right-hand side evaluated
    in every lane, restored after it, so a held lane keeps its last evaluation's outputs."""
    L = np.uint64(LANES)
    for b in range(L):
        if held[b]:
            for p in range(npt):
                to_pz[p * L + b] = pz[p * L + b]
                to_pv[p * L + b] = pv[p * L + b]
            for j in range(n):
                to_kv[j * L + b] = kv[j * L + b]


@numba.njit(cache=True)
def integrate_lanes(codes, reads_acc, mass, n_multi, n_multi_force, n_single_force, pt_idx,
                    pt_coef, sp_up, sp_lo, sp_k, sp_c, dm_up, dm_lo, dm_k, dm_c0, dm_cp, dm_cmin,
                    dm_cmax, dm_b1, dm_b2, ty_pt, ty_k, ty_w, ty_track, ty_off, g_ptr, g_idx,
                    g_coef, coupled, p_c, r_c, ld_idx, ld_gain, sens_pt, tracks, tr_x0, tr_dx,
                    tr_n, chainage, signal, dt, hold, tau, u, gain, every, wb, switches,
                    lift_offs, off_road, dwell, srec, ty_static, speed, cell_dx, cell_d, cell_f,
                    cell_s, seg_start, seg_end, seg_d, seg_f2, seg_max, rest_v, rest_a, n_steps,
                    knots, kn_t0, kn_x, kn_c, kn_v, kn_a, kn_sv, kn_sa, trec, drift, drift_v):
    """Adams-Bashforth 2 for :data:`LANES` runs in lock-step; lane b is ``integrate``'s run.

    Arguments as :func:`models.multibody.integrate` with ``scheme`` 2 and ``full`` False, except
    the per-lane ones, lane first: ``codes``, ``reads_acc``, ``dm_cp``, ``dm_cmin``,
    ``dm_cmax``, ``dm_b1``, ``dm_b2``, ``gain`` (LANES x dampers), ``u`` (LANES), ``switches``
    (LANES x dampers), ``lift_offs`` (LANES x tyres), ``srec`` (LANES x sensors x stored
    steps), ``cell_f`` (LANES x tyres x cells), ``seg_f2`` and ``seg_max`` (LANES x tyres x
    segments), ``drift`` and ``drift_v`` (LANES: each lane's constraint drift, written here).
    What depends on the trajectory only is shared: ``off_road`` (tyres), ``cell_d``,
    ``cell_s``, ``seg_d`` (tyres x cells or segments) and ``trec``.

    The hold at rest (``rest_v``) is per lane: a lane whose state has come to rest is held, its
    stored steps repeating its last evaluation's outputs, while the others integrate; all are
    released when the train moves again (the same step for all: it depends on the trajectory).

    Notes
    -----
    The lanes' state is kept in flat buffers, a row of LANES values per coordinate or point
    (``x[row * LANES + b]``), which the operations of :mod:`models._lanes` read and write as
    vectors. The right-hand side is evaluated for every lane; a held lane's last evaluation
    is kept aside and put back, and the updates that follow it are masked by ``live``.
    """
    L = np.uint64(LANES)
    U = np.uint64  # lane buffers are indexed with unsigned integers: no wraparound test
    n = U(mass.shape[0])
    npt = U(pt_idx.shape[0])
    nd = U(dm_up.shape[0])
    nt = U(ty_pt.shape[0])
    m = U(g_ptr.shape[0] - 1)
    nc = U(coupled.shape[0])
    nld = U(ld_idx.shape[0])
    nsens = U(sens_pt.shape[0])
    inv_mass = 1.0 / mass
    nmu = U(n_multi)
    nmf = U(n_multi_force)
    nsf = U(n_single_force)
    n_cells = cell_d.shape[1]
    n_seg = seg_start.shape[0]
    n_sums = n_cells > 0 or n_seg > 0
    seg_ptr = np.zeros(nt, dtype=np.int64)
    # flat lane buffers: q and v rows 0 (the state) and 1 (the midpoint step's stage input);
    # kv rows 0 (measurement), 1 (first slope), 2 (midpoint slope); cb rows 0 (before this
    # step's update) and 1 (in force)
    qb = np.zeros(2 * n * L)
    vb = np.zeros(2 * n * L)
    kv = np.zeros(3 * n * L)
    rb = np.zeros((3, nt))      # the road (shared): step start, midpoint, end
    cb = np.zeros(2 * nd * L)
    pz = np.zeros(npt * L)
    pv = np.zeros(npt * L)
    fp = np.zeros(npt * L)
    gf = np.zeros(n * L)
    rhs = np.zeros(max(m, U(1)) * L)
    ph = np.zeros(L)
    phd = np.zeros(L)
    sa = np.zeros(L)
    ft_b = np.zeros(L)
    in_air = np.zeros(nt * L, dtype=np.bool_)
    vprev = np.zeros(n * L)
    aprev = np.zeros(n * L)
    pvprev = np.zeros(npt * L)
    cprev = np.zeros(nd * L)
    sprev = np.zeros(L)
    du = np.zeros(n * L)
    du1 = np.zeros(n)
    live = np.zeros(L)
    du_c = np.zeros(nc)
    save_pz = np.zeros(npt * L)
    save_pv = np.zeros(npt * L)
    save_kv = np.zeros(n * L)
    dm_resp = damper_responses(pt_idx, pt_coef, dm_up, dm_lo, inv_mass, p_c, coupled)
    # its nonzero entries (a damper moves its two bodies and the coupled coordinates)
    rs_ptr = np.zeros(nd + 1, dtype=np.int64)
    for d in range(nd):
        cnt = 0
        for j in range(n):
            if dm_resp[d, j] != 0.0:
                cnt += 1
        rs_ptr[d + 1] = rs_ptr[d] + cnt
    rs_j = np.zeros(rs_ptr[nd], dtype=np.uint64)
    rs_v = np.zeros(rs_ptr[nd])
    for d in range(nd):
        k = rs_ptr[d]
        for j in range(n):
            if dm_resp[d, j] != 0.0:
                rs_j[k] = j
                rs_v[k] = dm_resp[d, j]
                k += 1
    dfr = np.zeros(L)
    dchg = np.zeros(nd, dtype=np.bool_)
    a_meas_up = np.zeros((L, nd))
    a_meas_lo = np.zeros((L, nd))
    c_cmd = np.zeros((L, nd))
    level = np.zeros((L, nd))
    last_switch = np.full((L, nd), -(2 ** 62), dtype=np.int64)
    needs_acc = np.zeros(L, dtype=np.bool_)
    period = np.zeros(L, dtype=np.int64)
    sampled = np.zeros(L, dtype=np.bool_)
    pa = np.zeros(npt * L)
    z2d_ = np.zeros((L, nd))
    z1d_ = np.zeros((L, nd))
    c_new_ = np.zeros((L, nd))
    held = np.zeros(L, dtype=np.bool_)
    rest_next = np.zeros(L, dtype=np.bool_)
    for b in range(L):
        all_fixed = True
        for d in range(nd):
            c_cmd[b, d] = damping_law(codes[b], 0.0, 0.0, 0.0, 0.0, dm_cp[b, d],
                                      dm_cmin[b, d], dm_cmax[b, d], dm_b1[b, d], dm_b2[b, d],
                                      u[b], gain[b, d])
            if codes[b] != PASSIVE_CODE:
                all_fixed = False
            cb[(nd + d) * L + b] = c_cmd[b, d]
            level[b, d] = 0.5 * (dm_cmax[b, d] - dm_cmin[b, d])
        needs_acc[b] = reads_acc[b]
        period[b] = n_steps + 1 if all_fixed else hold
        drift[b] = 0.0
        drift_v[b] = 0.0
    lag = 1.0 - np.exp(-dt / tau) if tau > 0.0 else 1.0
    h2 = 0.5 * dt
    tr_inv_dx = 1.0 / tr_dx
    tr_last = tr_n - 1
    blen = STEP_BLOCK + every + 2
    bx = np.zeros(blen)
    ba = np.zeros(blen)
    bv = np.zeros(blen)
    kn_state = np.zeros(1, dtype=np.int64)
    kn_run = np.zeros(1)
    base = 0
    filled = min(blen, n_steps)
    _fill_steps(0, filled, 0, knots, chainage, signal, speed, dt, kn_t0, kn_x, kn_c, kn_v, kn_a,
                kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv)
    for t in range(nt):
        z, out = _road_at(tracks, tr_x0, tr_inv_dx, tr_last, ty_track[t], bx[0] - ty_off[t])
        rb[0, t] = z
        if out:
            off_road[t] += 1
    s1 = 0.0
    sm = 0.0
    n_held = 0
    for i in range(n_steps):
        if i + every + 1 - base >= filled and base + filled < n_steps:
            base, filled = _refill_steps(i, base, filled, blen, n_steps, knots, chainage,
                                         signal, speed, dt, kn_t0, kn_x, kn_c, kn_v, kn_a,
                                         kn_sv, kn_sa, kn_state, kn_run, bx, ba, bv)
        ci = i - base
        cn = ci + 1
        s0 = ba[ci]
        last = i == n_steps - 1
        if n_held > 0 and not (not last and bx[cn] == bx[ci] and ba[cn] == s0):
            # the train moves: every held lane is evaluated again from this step on
            for b in range(L):
                held[b] = False
            n_held = 0
        for stage in range(3):
            # stage 0: the state now, with the damping in force until now; stage 1: the first
            # slope (the damping from now on); stage 2: the midpoint of the first step only
            if stage == 1:
                for b in range(L):
                    live[b] = 0.0 if held[b] else 1.0
                for j in range(n):
                    vsel(kv, (n + j) * L, kv, j * L, live)
                for d in range(nd):
                    if not dchg[d]:
                        continue  # no lane's damping of d moved
                    # same state as stage 0: only damper forces differ; add the accelerations
                    # of their change (dm_resp: a damper's response to a unit force pair, its
                    # nonzero entries), in every live lane (0 where the damping stayed); for
                    # Adams-Bashforth 2 the history's slope takes the same change
                    ia = dm_up[d] * L
                    ib = dm_lo[d] * L
                    vdf(dfr, cb, (nd + d) * L, cb, d * L, pv, ia, ib, live)
                    for k in range(rs_ptr[d], rs_ptr[d + 1]):
                        vaxpy(kv, (n + rs_j[k]) * L, -rs_v[k], dfr, 0)
                    if i > 0:
                        vdf(dfr, cb, (nd + d) * L, cprev, d * L, pvprev, ia, ib, live)
                        for k in range(rs_ptr[d], rs_ptr[d + 1]):
                            vaxpy(aprev, rs_j[k] * L, -rs_v[k], dfr, 0)
            elif stage == 0 and n_held == L:
                pass  # every lane held: the last evaluations' outputs stand
            else:
                qs = U(0) if stage == 0 else n * L   # offset of the source row of q and v
                rrow = 0 if stage == 0 else 1
                sg = s0 if stage == 0 else sm
                ko = U(stage) * n * L
                if stage == 0 and n_held > 0:
                    _copy_held(held, npt, n, pz, pv, kv, save_pz, save_pv, save_kv)
                # --- right-hand side, every lane: accelerations into kv[stage] ---
                for p in range(nmf):
                    o0 = qs + pt_idx[p, 0] * L
                    o1 = qs + pt_idx[p, 1] * L
                    o2 = qs + pt_idx[p, 2] * L
                    op = p * L
                    vdot3(pz, op, qb, o0, o1, o2, pt_coef[p, 0], pt_coef[p, 1], pt_coef[p, 2])
                    vdot3(pv, op, vb, o0, o1, o2, pt_coef[p, 0], pt_coef[p, 1], pt_coef[p, 2])
                    vfill(fp, op, 0.0)
                for p in range(nmu, nmu + nsf):
                    o0 = qs + pt_idx[p, 0] * L
                    op = p * L
                    vcopy(pz, op, qb, o0)
                    vcopy(pv, op, vb, o0)
                    vfill(fp, op, 0.0)
                for e in range(sp_up.shape[0]):
                    vspring(fp, pz, pv, sp_up[e] * L, sp_lo[e] * L, sp_k[e], sp_c[e])
                for e in range(nd):
                    vpair(fp, pz, pv, dm_up[e] * L, dm_lo[e] * L, dm_k[e], cb, (nd + e) * L,
                          dm_c0[e])
                for t in range(nt):
                    vtyre(fp, pz, ty_pt[t] * L, ty_k[t], rb[rrow, t], -ty_w[t])
                for j in range(n):
                    vfill(gf, j * L, 0.0)
                for p in range(nmf):
                    op = p * L
                    for k in range(3):
                        vaxpy(gf, pt_idx[p, k] * L, pt_coef[p, k], fp, op)
                for p in range(nmu, nmu + nsf):
                    vadd(gf, pt_idx[p, 0] * L, fp, p * L)
                for j in range(nld):
                    vadds(gf, ld_idx[j] * L, ld_gain[j] * sg)
                for j in range(n):
                    vscale(kv, ko + j * L, gf, j * L, inv_mass[j])
                if nc > 0:
                    for r in range(m):
                        vfill(ph, 0, 0.0)
                        vfill(phd, 0, 0.0)
                        for k in range(g_ptr[r], g_ptr[r + 1]):
                            og = qs + g_idx[k] * L
                            vaxpy(ph, 0, g_coef[k], qb, og)
                            vaxpy(phd, 0, g_coef[k], vb, og)
                        vlin2(rhs, r * L, -2.0 * wb, phd, 0, wb * wb, ph, 0)
                    for a_ in range(nc):
                        vfill(sa, 0, 0.0)
                        for b_ in range(nc):
                            vaxpy(sa, 0, p_c[a_, b_], gf, coupled[b_] * L)
                        for r in range(m):
                            vaxpy(sa, 0, r_c[a_, r], rhs, r * L)
                        vcopy(kv, ko + coupled[a_] * L, sa, 0)
                if stage == 0 and n_held > 0:  # the held lanes' outputs stand
                    _copy_held(held, npt, n, save_pz, save_pv, save_kv, pz, pv, kv)
            if stage == 0:
                any_acc = False
                for b in range(L):
                    sampled[b] = False
                    if held[b] or i % period[b] != 0:
                        continue
                    sampled[b] = True
                    if needs_acc[b]:
                        any_acc = True
                    for d in range(nd):
                        z2d_[b, d] = pv[dm_up[d] * L + b]
                        z1d_[b, d] = pv[dm_lo[d] * L + b]
                    # the law on the velocities now and the accelerations of the last sample
                    damping_laws(codes[b], b, z2d_, z1d_, a_meas_up, a_meas_lo, dm_cp, dm_cmin,
                                 dm_cmax, dm_b1, dm_b2, u[b], gain, c_new_)
                    for d in range(nd):
                        c_new = c_new_[b, d]
                        sw = (level[b, d] > 0.0) & (abs(c_new - c_cmd[b, d]) > level[b, d])
                        if dwell > 0 and sw:
                            if i - last_switch[b, d] < dwell:
                                continue
                            last_switch[b, d] = i
                        switches[b, d] += sw
                        c_cmd[b, d] = c_new
                if any_acc:
                    # what the accelerometers read now, at every force element's point, for
                    # every lane at once (the damping in force until now)
                    # (integrate's three-term sum over the point's row, bounce-only points too)
                    for p in range(nmf):
                        vdot3(pa, p * L, kv, pt_idx[p, 0] * L, pt_idx[p, 1] * L,
                              pt_idx[p, 2] * L, pt_coef[p, 0], pt_coef[p, 1], pt_coef[p, 2])
                    for p in range(nmu, nmu + nsf):
                        vdot3(pa, p * L, kv, pt_idx[p, 0] * L, pt_idx[p, 1] * L,
                              pt_idx[p, 2] * L, pt_coef[p, 0], pt_coef[p, 1], pt_coef[p, 2])
                    for b in range(L):
                        if sampled[b] and needs_acc[b]:
                            for d in range(nd):
                                a_meas_up[b, d] = pa[dm_up[d] * L + b]
                                a_meas_lo[b, d] = pa[dm_lo[d] * L + b]
                for d in range(nd):
                    dchg[d] = False
                for b in range(L):
                    if held[b]:
                        continue
                    for d in range(nd):
                        c_in = cb[(nd + d) * L + b]
                        cb[d * L + b] = c_in
                        if tau > 0.0:
                            c_now = c_in + (c_cmd[b, d] - c_in) * lag
                        else:
                            c_now = c_cmd[b, d]
                        cb[(nd + d) * L + b] = c_now
                        dchg[d] |= c_now != c_in
            elif stage == 1:
                for r in range(m):
                    for b in range(L):
                        ph[b] = 0.0
                        phd[b] = 0.0
                    for k in range(g_ptr[r], g_ptr[r + 1]):
                        gc = g_coef[k]
                        og = g_idx[k] * L
                        for b in range(L):
                            ph[b] += gc * qb[og + b]
                            phd[b] += gc * vb[og + b]
                    for b in range(L):
                        if abs(ph[b]) > drift[b]:
                            drift[b] = abs(ph[b])
                        if abs(phd[b]) > drift_v[b]:
                            drift_v[b] = abs(phd[b])
                store = i % every == 0
                o = i // every
                for t in range(nt):
                    ip = ty_pt[t] * L
                    kt = ty_k[t]
                    wt = -ty_w[t]
                    zr = rb[0, t]
                    for b in range(L):
                        ft = kt * (zr - pz[ip + b])
                        if ft <= wt:
                            ft = wt
                            if not in_air[t * L + b]:
                                lift_offs[b, t] += 1
                            in_air[t * L + b] = True
                        else:
                            in_air[t * L + b] = False
                        ft_b[b] = ft
                    if store and n_sums:
                        x_t = bx[ci] - ty_off[t]
                        nxt = i + every
                        ds = 0.0
                        if nxt < n_steps:
                            ds = (bx[nxt - base] - ty_off[t]) - x_t
                            if ds < 0.0:
                                ds = 0.0
                        if n_cells > 0 and ds > 0.0:
                            cell = int(np.floor(x_t / cell_dx))
                            if 0 <= cell < n_cells:
                                cell_d[t, cell] += ds
                                cell_s[t, cell] += ds * bv[ci]
                                st = ty_static[t]
                                for b in range(L):
                                    cell_f[b, t, cell] += ds * (st + ft_b[b])
                        k_ = seg_ptr[t]
                        while k_ < n_seg and x_t >= seg_end[k_]:
                            k_ += 1
                        seg_ptr[t] = k_
                        if k_ < n_seg and x_t >= seg_start[k_]:
                            seg_d[t, k_] += ds
                            for b in range(L):
                                ft = ft_b[b]
                                seg_f2[b, t, k_] += ft * ft * ds
                                if ds > 0.0 and ft > seg_max[b, t, k_]:
                                    seg_max[b, t, k_] = ft
                if store and knots:
                    trec[0, o] = bx[ci]
                    trec[1, o] = bv[ci]
                    trec[2, o] = s0
                if store:
                    for s_ in range(nsens):
                        ip = sens_pt[s_]
                        o0 = n * L + pt_idx[ip, 0] * L
                        o1 = n * L + pt_idx[ip, 1] * L
                        o2 = n * L + pt_idx[ip, 2] * L
                        c0 = pt_coef[ip, 0]
                        c1 = pt_coef[ip, 1]
                        c2 = pt_coef[ip, 2]
                        for b in range(L):
                            srec[b, s_, o] = ((0.0 + c0 * kv[o0 + b]) + c1 * kv[o1 + b]) \
                                + c2 * kv[o2 + b]
                if last:
                    break
                s1 = ba[cn]
                sm = 0.5 * (s0 + s1)
                for t in range(nt):
                    z, out = _road_at(tracks, tr_x0, tr_inv_dx, tr_last, ty_track[t],
                                      bx[cn] - ty_off[t])
                    rb[2, t] = z
                    if out:
                        off_road[t] += 1
                    rb[1, t] = 0.5 * (rb[0, t] + z)
                standing = rest_v > 0.0 and bx[cn] == bx[ci] and s1 == s0
                for b in range(L):
                    rest_next[b] = False
                    if held[b] or not standing:
                        continue
                    rest_next[b] = True
                    for j in range(n):
                        if abs(vb[j * L + b]) >= rest_v or abs(kv[(n + j) * L + b]) >= rest_a:
                            rest_next[b] = False
                            break
                if i > 0:
                    # Adams-Bashforth 2 for the lanes evaluated (live), the load signal by the
                    # trapezoid rule (as integrate); du: the accelerations of its second
                    # difference, per lane (each lane's previous signal is its own: a held
                    # lane's is that of its last evaluated step)
                    for j in range(n * L):
                        du[j] = 0.0
                    for b in range(L):
                        if held[b]:
                            live[b] = 0.0
                            continue
                        live[b] = 1.0
                        d2s = s1 - 2.0 * s0 + sprev[b]
                        if d2s != 0.0:
                            signal_accelerations(d2s, ld_idx, ld_gain, inv_mass, p_c, coupled,
                                                 du1, du_c)
                            for j in range(n):
                                du[j * L + b] = du1[j]
                        sprev[b] = s0
                    for j in range(n):
                        vab2(qb, vb, kv, n * L, vprev, aprev, du, j * L, dt, live)
                    for p in range(npt):
                        vsel(pvprev, p * L, pv, p * L, live)
                    for d in range(nd):
                        vsel(cprev, d * L, cb, (nd + d) * L, live)
                    for t in range(nt):
                        rb[0, t] = rb[2, t]
                    break  # the step is done
                # the first step: a midpoint step, which starts the history
                for j in range(n * L):
                    vprev[j] = vb[j]
                    aprev[j] = kv[n * L + j]
                for p in range(npt * L):
                    pvprev[p] = pv[p]
                for d in range(nd * L):
                    cprev[d] = cb[nd * L + d]
                for b in range(L):
                    sprev[b] = s0
                for j in range(n * L):
                    qb[n * L + j] = qb[j] + h2 * vb[j]
                    vb[n * L + j] = vb[j] + h2 * kv[n * L + j]
            else:
                for j in range(n * L):
                    qb[j] += dt * vb[n * L + j]
                    vb[j] += dt * kv[2 * n * L + j]
                for t in range(nt):
                    rb[0, t] = rb[2, t]
        for b in range(L):
            if rest_next[b]:
                held[b] = True
                rest_next[b] = False
                n_held += 1


def run_lanes(compiled, codes, tracks, tr_x0, tr_dx, tr_n, chainage, signal, dt: float,
              hold: int, tau: float, u, gain, every: int = 1, baumgarte_rate: float | None = None,
              dwell_steps: int = 0, *, speed=None, cell_dx: float = 0.0, n_cells: int = 0,
              segments=None, rest: tuple[float, float] | None = None,
              knots: Knots | None = None) -> list[dict]:
    """Run B strategies over one trip in lock-step; one dict per lane, as
    :func:`models.multibody.run` with ``method="ab2"`` and ``series=False`` returns it.

    ``compiled`` is one :class:`models.multibody.Compiled` per lane (a sequence), or one for
    all; lanes may differ only in :data:`LANE_ARRAYS`. ``codes``: one strategy code per lane
    (or per lane and damper); ``u`` and ``gain``: per lane (gain also per lane and damper).
    The other arguments are shared, as :func:`models.multibody.run`'s.
    """
    from models.multibody import BAUMGARTE_RATE

    codes = np.asarray(codes, dtype=np.int64)
    if codes.ndim != 1:
        raise ValueError(f"codes: one strategy code per lane (1-D), got shape {codes.shape}")
    nb = codes.shape[0]
    if nb < 1:
        raise ValueError("run_lanes needs at least one lane")
    cps = list(compiled) if not isinstance(compiled, Compiled) else [compiled] * nb
    if len(cps) != nb:
        raise ValueError(f"one compiled system per lane: {nb} lanes, {len(cps)} systems")
    cp = cps[0]
    for k, other in enumerate(cps[1:], start=1):
        for name in Compiled.__dataclass_fields__:
            if name in LANE_ARRAYS or name == "statics":
                continue
            a, b = getattr(cp, name), getattr(other, name)
            if not np.array_equal(np.asarray(a), np.asarray(b)):
                raise ValueError(f"lane {k}'s system differs from lane 0's in {name!r}: lanes "
                                 f"may differ only in {', '.join(LANE_ARRAYS)}")
        if not np.array_equal(cp.statics.tyre_load, other.statics.tyre_load):
            raise ValueError(f"lane {k}'s static tyre loads differ from lane 0's")
    nd, nt, ns = cp.dm_up.shape[0], cp.ty_pt.shape[0], cp.sens_pt.shape[0]
    reads_acc = np.ascontiguousarray(reads_acceleration(codes))
    lane = {name: np.ascontiguousarray(np.stack([getattr(c, name) for c in cps]), dtype=float)
            for name in LANE_ARRAYS}
    u = np.ascontiguousarray(np.broadcast_to(np.asarray(u, dtype=float), (nb,)))
    gain = np.asarray(gain, dtype=float)
    gain = np.ascontiguousarray(np.broadcast_to(gain.reshape(nb, -1) if gain.ndim else gain,
                                                (nb, nd)))
    if knots is not None:
        if chainage is not None or signal is not None or speed is not None:
            raise ValueError("give the steps' chainage, signal and speed, or knots, not both")
        n_steps = knots.n_steps
        chainage = signal = speed = np.zeros(0)
    else:
        chainage = np.ascontiguousarray(chainage, dtype=float)
        signal = np.ascontiguousarray(signal, dtype=float)
        n_steps = chainage.shape[0]
        if signal.shape != (n_steps,):
            raise ValueError(f"signal must have one value per step ({n_steps}), got {signal.shape}")
        speed = np.zeros(n_steps) if speed is None else np.ascontiguousarray(speed, dtype=float)
        if speed.shape != (n_steps,):
            raise ValueError(f"speed must have one value per step ({n_steps}), got {speed.shape}")
    n_out = (n_steps - 1) // every + 1
    n_cells = int(n_cells) if cell_dx > 0 else 0
    seg = np.zeros((0, 2)) if segments is None else np.asarray(segments, dtype=float).reshape(-1, 2)
    if len(seg) and not (np.all(seg[:, 1] > seg[:, 0]) and np.all(seg[1:, 0] >= seg[:-1, 1])):
        raise ValueError("segments must be increasing [start, end) rows")
    kn = knots if knots is not None else _NO_KNOTS
    ix = _unsigned
    shared = (ix(cp.pt_idx), cp.pt_coef, ix(cp.sp_up), ix(cp.sp_lo), cp.sp_k, cp.sp_c,
              ix(cp.dm_up), ix(cp.dm_lo), cp.dm_k, cp.dm_c0)
    road = (ix(cp.ty_pt), cp.ty_k, cp.ty_w, ix(cp.ty_track), cp.ty_off, cp.g_ptr, ix(cp.g_idx),
            cp.g_coef, ix(cp.coupled), cp.p_c, cp.r_c, ix(cp.ld_idx), cp.ld_gain,
            ix(cp.sens_pt), np.ascontiguousarray(tracks, dtype=float),
            np.asarray(tr_x0, dtype=float), np.asarray(tr_dx, dtype=float),
            np.asarray(tr_n, dtype=np.int64), chainage, signal, float(dt), int(hold),
            float(tau))
    wb = float(BAUMGARTE_RATE if baumgarte_rate is None else baumgarte_rate)
    ty_static = np.ascontiguousarray(cp.statics.tyre_load, dtype=float)
    seg_start, seg_end = np.ascontiguousarray(seg[:, 0]), np.ascontiguousarray(seg[:, 1])
    L = LANES

    def per(a, take):
        return np.ascontiguousarray(a[take])

    groups = []
    for g0 in range(0, nb, L):
        # a group of LANES runs; a short last group is padded with copies of its first run
        take = np.arange(g0, min(g0 + L, nb))
        take = np.concatenate([take, np.full(L - take.size, take[0])])
        res = {"srec": np.zeros((L, ns, n_out)), "switches": np.zeros((L, nd), dtype=np.int64),
               "lift_offs": np.zeros((L, nt), dtype=np.int64),
               "off_road": np.zeros(nt, dtype=np.int64),
               "cell_d": np.zeros((nt, n_cells)), "cell_s": np.zeros((nt, n_cells)),
               "cell_f": np.zeros((L, nt, n_cells)), "seg_d": np.zeros((nt, len(seg))),
               "seg_f2": np.zeros((L, nt, len(seg))),
               "seg_max": np.full((L, nt, len(seg)), -np.inf),
               "trec": np.zeros((3, n_out if knots is not None else 0)),
               "drift": np.zeros(L), "drift_v": np.zeros(L)}
        integrate_lanes(
            per(codes, take), per(reads_acc, take), cp.mass, cp.n_multi, cp.n_multi_force,
            cp.n_single_force, *shared, per(lane["dm_cp"], take), per(lane["dm_cmin"], take),
            per(lane["dm_cmax"], take), per(lane["dm_b1"], take), per(lane["dm_b2"], take), *road, per(u, take),
            per(gain, take), int(every), wb, res["switches"], res["lift_offs"], res["off_road"],
            int(dwell_steps), res["srec"], ty_static, speed,
            float(cell_dx) if n_cells else 1.0, res["cell_d"], res["cell_f"], res["cell_s"],
            seg_start, seg_end, res["seg_d"], res["seg_f2"], res["seg_max"],
            float(rest[0]) if rest else 0.0, float(rest[1]) if rest else 0.0, int(n_steps),
            knots is not None, kn.t0, kn.t, kn.c, kn.speed, kn.signal, kn.speed_slope,
            kn.signal_slope, res["trec"], res["drift"], res["drift_v"])
        groups.append((take[:min(L, nb - g0)], res))
    n = cp.mass.shape[0]
    m = cp.g_ptr.shape[0] - 1
    outs = []
    for take, res in groups:
        # the lanes' results are views of the group's arrays (no copies: an 18 km trip's
        # floor samples are 23 MB a run); what all lanes share is one read-only array
        for key in ("off_road", "cell_d", "cell_s", "seg_d", "trec"):
            res[key].flags.writeable = False
        for b in range(take.size):
            out = {"switches": res["switches"][b], "lift_offs": res["lift_offs"][b],
                   "off_road": res["off_road"], "cell_d": res["cell_d"],
                   "cell_f": res["cell_f"][b], "cell_s": res["cell_s"], "seg_d": res["seg_d"],
                   "seg_f2": res["seg_f2"][b], "seg_max": res["seg_max"][b]}
            if knots is not None:
                out["traj"] = res["trec"]
            for key, size in (("q", n), ("acc", n), ("tyre", nt), ("c", nd), ("joint", m)):
                out[key] = np.zeros((size, 0))
            out["sensor"] = res["srec"][b]
            out["drift"] = float(res["drift"][b])
            out["drift_velocity"] = float(res["drift_v"][b])
            outs.append(out)
    return outs
