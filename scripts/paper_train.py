"""Compare the multibody train with the paper's Table 3 and Table 7 (issue 4).

Run: ``.venv/bin/python scripts/paper_train.py`` (about a minute on one core; ``--quick`` for
a shorter run). Nothing here is tuned toward the paper: the model is
``TrainParams.from_paper()`` as documented in docs/train_model.md.

1. The paper's validation case (section 3.2, Table 3): 15 km/h, ISO 8608 class B, full load,
   passive dampers. Floor acceleration spectrum at the lead car's front and rear aisle: peak
   frequency and peak amplitude, against the test (1.76 Hz / 0.25 m/s^2 front, 2.16 Hz /
   0.20 m/s^2 rear) and the paper's simulation (1.67 / 0.29, 2.27 / 0.22). The paper does not say
   how its spectrum is scaled; we print the amplitude spectrum (the amplitude of the sinusoid
   each frequency bin stands for, Hann window, averaged over segments) at two resolutions, the
   peak inside 0.5-20 Hz and, separately, inside 1.2-3 Hz where the paper's peaks are; and the
   same for several road seeds, because one random road gives one random spectrum.
2. 60 km/h, class B, all eight strategies: rms dynamic tyre load of the lead car's four tyres
   in the layout of Table 7 (right front, left front, right rear, left rear) with the change vs
   passive (positive = lower load, the paper's "promotion rate").
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from scipy import signal  # noqa: E402

from models import train  # noqa: E402
from models.control import STRATEGIES  # noqa: E402
from pipeline.paper import PAPER_TABLE7 as TABLE7  # noqa: E402
from pipeline.paper import TYRES as TABLE7_WHEELS  # noqa: E402
from pipeline.paper import simulate_case  # noqa: E402

TABLE3 = {  # point: (test f, test amplitude, paper simulation f, amplitude)
    "car1.front_aisle": (1.76, 0.25, 1.67, 0.29),
    "car1.rear_aisle": (2.16, 0.20, 2.27, 0.22),
}
DT = 1e-3


def amplitude_spectrum(x, fs, seg_s):
    """Amplitude spectrum [m/s^2]: Welch average of Hann-windowed segments, 'spectrum' scaling.

    A sinusoid of amplitude A gives a peak of A; a random signal gives sqrt(2 PSD df).
    """
    f, p = signal.welch(x, fs=fs, window="hann", nperseg=int(seg_s * fs), scaling="spectrum")
    return f, np.sqrt(2.0 * p)


def run_case(params, strategy, speed, duration, seed, every=5):
    return simulate_case(strategy, duration, seed, DT, params, speed_m_s=speed, output_every=every)


def table3(params, duration, seeds):
    speed = 15 / 3.6
    print(f"\n== Table 3: 15 km/h, class B, passive, {duration:g} s per road, floor acceleration "
          f"spectrum of the lead car ==")
    rows = {p: [] for p in TABLE3}
    for seed in seeds:
        r = run_case(params, "passive", speed, duration, seed)
        fs = 1.0 / r.sample_dt
        skip = r.t >= r.t[0] + 10.0
        for p in TABLE3:
            a = r.floor_acceleration[r.floor_point_names.index(p)][skip]
            out = {"rms": float(np.sqrt(np.mean(a**2)))}
            for seg in (10.0, 20.0):
                f, amp = amplitude_spectrum(a, fs, seg)
                for lo, hi in ((0.5, 20.0), (1.2, 3.0)):
                    band = (f >= lo) & (f <= hi)
                    k = np.argmax(np.where(band, amp, -1))
                    out[(seg, lo)] = (f[k], amp[k])
            rows[p].append(out)
    for p, (ft, at, fsim, asim) in TABLE3.items():
        print(f"\n{p}: test {ft} Hz / {at} m/s^2, paper simulation {fsim} Hz / {asim} m/s^2")
        print(f"  {'seed':>4s} {'rms':>6s} | {'peak 0.5-20 Hz':^30s} | {'peak 1.2-3 Hz':^30s}")
        print(f"  {'':>4s} {'m/s2':>6s} | {'df=0.1 Hz':^14s} {'df=0.05 Hz':^15s}| "
              f"{'df=0.1 Hz':^14s} {'df=0.05 Hz':^15s}")
        for seed, o in zip(seeds, rows[p]):
            cells = []
            for lo in (0.5, 1.2):
                for seg in (10.0, 20.0):
                    f, a = o[(seg, lo)]
                    cells.append(f"{f:5.2f} Hz {a:5.3f}")
            print(f"  {seed:4d} {o['rms']:6.3f} | {cells[0]:>14s} {cells[1]:>15s}| "
                  f"{cells[2]:>14s} {cells[3]:>15s}")


def table7(params, duration, seed):
    speed = 60 / 3.6
    print(f"\n== Table 7: 60 km/h, class B, {duration:g} s, rms dynamic tyre load of the lead car "
          f"[N] (change vs passive, + = lower) ==")
    res = {}
    for s in STRATEGIES:
        r = run_case(params, s, speed, duration, seed)
        skip = r.t >= r.t[0] + 5.0
        fa = r.floor_acceleration[r.floor_point_names.index("car1.front_aisle")][skip]
        res[s] = (np.array([np.sqrt(np.mean(r.tyre_force_dynamic[r.wheel(w)][skip] ** 2))
                            for w in TABLE7_WHEELS]), r.switches_per_second,
                  float(np.sqrt(np.mean(fa**2))))
    base = res["passive"][0]
    head = "".join(f"{h:>22s}" for h in ("right front", "left front", "right rear", "left rear"))
    print(f"{'strategy':20s}{head}  switches/s  front aisle rms [m/s2]")
    for s in STRATEGIES:
        v = res[s][0]
        cells = "".join(f"{x:10.1f} ({100 * (1 - x / b):+6.2f}%)" if s != "passive" else
                        f"{x:10.1f}{'':11s}" for x, b in zip(v, base))
        print(f"{s:20s}{cells}  {res[s][1]:9.1f}  {res[s][2]:6.3f}")
    print("\npaper, Table 7:")
    pbase = np.array(TABLE7["passive"])
    for s, v in TABLE7.items():
        v = np.array(v)
        cells = "".join(f"{x:10.1f} ({100 * (1 - x / b):+6.2f}%)" if s != "passive" else
                        f"{x:10.1f}{'':11s}" for x, b in zip(v, pbase))
        print(f"{s:20s}{cells}")
    fr = base[:2].mean() / base[2:].mean()
    print(f"\nmodel: front/rear rms ratio {fr:.3f} (paper {pbase[:2].mean() / pbase[2:].mean():.3f}); "
          f"static wheel load {r.static_wheel_load[0]:.0f} N -> DLC front "
          f"{base[:2].mean() / r.static_wheel_load[0]:.3f}")


def modal_context(params):
    """Body modes of the model, and with the suspension locked (springs 1000 x stiffer).

    Not a fit: it shows which rigid-body motions lie near the paper's measured peaks.
    """
    from dataclasses import replace

    print("\n== Modes near the Table 3 peaks ==")
    for label, p in (("model (Table 2 suspension)", params),
                     ("suspension locked (k x 1000: body on its tyres)",
                      replace(params, k_suspension=params.k_suspension * 1000.0))):
        m = train.modes(p)
        body = [(f, z, d) for f, z, d in zip(m.frequency_hz, m.damping_ratio, m.description)
                if f < 3.0]
        print(f"{label}:")
        for f, z, d in body:
            print(f"  {f:6.3f} Hz  zeta {z:5.3f}  {d}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args(argv)
    params = train.TrainParams.from_paper()
    modal_context(params)
    if args.quick:
        table3(params, 120.0, (1, 2))
        table7(params, 60.0, 1)
    else:
        table3(params, 300.0, (1, 2, 3, 4, 5))
        table7(params, 300.0, 1)


if __name__ == "__main__":
    main()
