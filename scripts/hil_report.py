#!/usr/bin/env python3
"""Report of one HIL run folder, from its logs alone (so it can be re-made later):

    scripts/hil_report.py RUN_DIR

Reads hil.lcmlog (lcm-logger, both processes) or else plant.lcmlog (PLANT_TRUTH,
PLANT_TIMING) and controller.lcmlog (ESTIMATOR_STATE,
SHIFT_SUMMARY, ADAPTATION) and candump.log (can-utils format); writes report.md with PNG
figures beside it and prints the per-shift summary table."""
import collections
import os
import re
import sys

import lcm
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.environ.get("CHIL_GEN_PYTHON", os.path.join(HERE, "..", "build", "default", "protocol", "gen", "python")))
from clutch_hil import (adaptation_record_t, estimator_state_t, plant_timing_t,  # noqa: E402
                        plant_truth_t, shift_summary_t)

PSI = 6894.757293168
TYPES = {"PLANT_TRUTH": plant_truth_t, "PLANT_TIMING": plant_timing_t, "ESTIMATOR_STATE": estimator_state_t,
         "SHIFT_SUMMARY": shift_summary_t, "ADAPTATION": adaptation_record_t}


def read(path):
    out = collections.defaultdict(list)
    if not os.path.exists(path):
        return out
    for ev in lcm.EventLog(path, "r"):
        t = TYPES.get(ev.channel)
        if t:
            out[ev.channel].append(t.decode(ev.data))
    return out


def shift_windows(truth):
    """(start_us, end_us) of each sequence index in the plant truth."""
    w, n = {}, collections.Counter()
    for m in truth:
        a, b = w.get(m.sequence_index, (m.sim_time_us, m.sim_time_us))
        w[m.sequence_index] = (min(a, m.sim_time_us), max(b, m.sim_time_us))
        n[m.sequence_index] += 1
    # The last index holds only the tick where the sequence ended: not a shift.
    return {k: v for k, v in w.items() if n[k] > 100}


def plot_shift(truth, est, window, title, path):
    a, b = window
    tr = [m for m in truth if a <= m.sim_time_us <= b]
    es = [m for m in est if a <= m.plant_time_us <= b]
    if not tr:
        return False
    t0 = tr[0].sim_time_us
    fig, ax = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    ax[0].plot([(m.sim_time_us - t0) / 1e6 for m in tr], [m.onc_cmd_pa / PSI for m in tr], label="command")
    ax[0].plot([(m.sim_time_us - t0) / 1e6 for m in tr], [m.onc_chamber_pa / PSI for m in tr], label="plant (true)")
    ax[0].plot([(m.plant_time_us - t0) / 1e6 for m in es], [m.p_hat_pa / PSI for m in es], label="model estimate")
    ax[0].set_ylabel("ONC pressure, psi")
    ax[0].legend()
    ax[0].set_title(title)
    ax[1].step([(m.sim_time_us - t0) / 1e6 for m in tr], [m.onc_region for m in tr], label="plant region")
    ax[1].step([(m.plant_time_us - t0) / 1e6 for m in es], [m.region for m in es], label="model region")
    ax[1].set_ylabel("region")
    ax[1].legend()
    ax[2].plot([(m.sim_time_us - t0) / 1e6 for m in tr],
               [m.turbine_speed_radps / max(1.0, m.output_speed_radps) for m in tr], label="speed ratio")
    ax2 = ax[2].twinx()
    ax2.plot([(m.sim_time_us - t0) / 1e6 for m in tr],
             [m.output_torque_nm / max(1.0, 4.0 * m.turbine_torque_nm) for m in tr], color="tab:red", label="torque ratio")
    ax[2].set_ylabel("speed ratio")
    ax2.set_ylabel("torque ratio")
    ax[2].set_xlabel("time in this test-sequence step (bench reset, then the shift), s")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return True


UNITS = (("_pa", "Pa"), ("_nm", "N m"), ("_radps", "rad/s"), ("_radps2", "rad/s^2"), ("_us", "us"), ("_s", "s"),
         ("_m", "m"), ("_j", "J"), ("_n", "N"), ("_c", "degC"), ("_mps", "m/s"))


def write_mf4(path, groups):
    """Every numeric field of every trace into one MF4 (ASAM MDF 4.10) file for automotive
    measurement tools: one channel group per LCM type, on its plant-time axis (s), with
    the unit taken from the field's name suffix."""
    import numpy as np
    from asammdf import MDF, Signal
    mdf = MDF(version="4.10")
    for name, msgs in groups:
        if not msgs:
            continue
        m0 = msgs[0]
        tkey = next((k for k in ("sim_time_us", "plant_time_us") if hasattr(m0, k)), "utime")
        t = np.array([getattr(m, tkey) for m in msgs], dtype=float) * 1e-6
        signals = []
        for k in m0.__slots__:
            v = getattr(m0, k)
            if isinstance(v, (str, bytes)):
                continue
            unit = next((u for suffix, u in UNITS if k.endswith(suffix)), "")
            if isinstance(v, (list, tuple)):
                flat = [np.ravel(np.array(getattr(m, k), dtype=float)) for m in msgs]
                for i in range(len(flat[0])):
                    signals.append(Signal(np.array([f[i] for f in flat]), t, name=f"{name}.{k}[{i}]", unit=unit))
            else:
                signals.append(Signal(np.array([float(getattr(m, k)) for m in msgs]), t, name=f"{name}.{k}", unit=unit))
        mdf.append(signals, acq_name=name, comment=f"clutch-hil LCM {name}, time axis {tkey}")
    mdf.save(path, overwrite=True)


def write_csv(path, msgs):
    """Every field of every message, one row each (arrays flattened), for spreadsheets."""
    import csv
    if not msgs:
        return
    fields = list(msgs[0].__slots__)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        header = []
        for k in fields:
            v = getattr(msgs[0], k)
            if isinstance(v, (list, tuple)) and v and isinstance(v[0], (list, tuple)):
                header += [f"{k}[{i}][{j}]" for i in range(len(v)) for j in range(len(v[0]))]
            elif isinstance(v, (list, tuple)):
                header += [f"{k}[{i}]" for i in range(len(v))]
            else:
                header.append(k)
        w.writerow(header)
        for m in msgs:
            row = []
            for k in fields:
                v = getattr(m, k)
                if isinstance(v, (list, tuple)):
                    row += [x for r in v for x in r] if v and isinstance(v[0], (list, tuple)) else list(v)
                else:
                    row.append(v)
            w.writerow(row)


def main():
    if len(sys.argv) != 2 or not os.path.isdir(sys.argv[1]):
        sys.exit("usage: hil_report.py RUN_DIR")
    run = sys.argv[1]
    # One log from lcm-logger (both processes), or one per process where no private
    # network namespace was available for LCM multicast.
    if os.path.exists(os.path.join(run, "hil.lcmlog")):
        plant = ctl = read(os.path.join(run, "hil.lcmlog"))
    else:
        plant = read(os.path.join(run, "plant.lcmlog"))
        ctl = read(os.path.join(run, "controller.lcmlog"))
    truth, est, sums = plant["PLANT_TRUTH"], ctl["ESTIMATOR_STATE"], ctl["SHIFT_SUMMARY"]
    if not sums:
        sys.exit(f"hil_report: no shift summaries in the LCM log(s) of {run}")
    lines = [f"# HIL run {os.path.basename(os.path.abspath(run))}", ""]
    # Per shift
    header = f"{'shift':>5} {'ok':>3} {'e_t23 ms':>9} {'e_t34 ms':>9} {'K1':>9} {'K2':>9} {'F0 N':>7} {'L2 mm':>6} {'P_s kPa':>8} " \
             f"{'fill':>7} {'drive kPa':>9} {'torque ph':>9} {'shift s':>8} {'dip Nm':>7} {'peak Nm':>8} {'flare':>6} {'E J':>6}"
    print(header)
    # 'torque phase': 'plates' where it ran on to the plates (the turbine torque above
    # Region 3's ceiling, controller loops.torque_phase_to_plates), else on its clock.
    # L2: the Region-2 stroke x_max - x_free the model uses (adapted with K1, K2).
    table = ["| shift | ok | e_t23 ms | e_t34 ms | K1 | K2 | F0 N | L2 mm | P_s kPa | fill | Region-3 drive kPa | torque phase "
             "| shift s | dip N m | peak N m | flare rad/s | energy J |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    # Per column of a row below (shift, ok, e_t23, e_t34, K1, K2, F0, L2, P_s, fill, drive,
    # torque phase, shift time, dip, peak, flare, energy): its precision, in the printed line
    # and the table alike, and its width in the printed line.
    ROW_SPECS = ("d", "", ".1f", ".1f", ".3g", ".3g", ".0f", ".3f", ".1f", "", ".0f", "", ".3f", ".1f", ".1f", ".1f", ".0f")
    ROW_WIDTHS = (5, 3, 9, 9, 9, 9, 7, 6, 8, 7, 9, 9, 8, 7, 8, 6, 6)
    for s in sums:
        # 'overdue': the stroke stage outwaited its bound and the approach ended the fill.
        row = (s.shift_index, "no" if s.aborted else "yes", s.e_t23_s * 1e3, s.e_t34_s * 1e3, s.k1, s.k2, s.f0_n,
               s.stroke_m * 1e3, s.stroke_pressure_pa / 1e3, "overdue" if s.fill_overdue else "", s.region3_drive_pa / 1e3,
               "plates" if s.torque_phase_to_plates else "clock", s.shift_time_s, s.torque_dip_nm, s.torque_peak_nm,
               s.turbine_flare_radps, s.clutch_energy_j)
        print(" ".join(format(v, f">{w}{spec}") for v, spec, w in zip(row, ROW_SPECS, ROW_WIDTHS)))
        # The table at the printed line's precision (a %.3g table showed energies as 1.56e+03).
        table.append("| " + " | ".join(format(v, spec) for v, spec in zip(row, ROW_SPECS)) + " |")
    lines += ["## Shifts", ""] + table + [""]
    # Figures
    w = shift_windows(truth)
    idx = sorted(w)
    for name, k in (("first", idx[0] if idx else None), ("last", idx[-1] if idx else None)):
        if k is not None and plot_shift(truth, est, w[k], f"{name} shift (sequence index {k})", os.path.join(run, f"shift_{name}.png")):
            lines += [f"## {name.capitalize()} shift", "", f"![{name} shift](shift_{name}.png)", ""]
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    n = [s.shift_index for s in sums]
    ax[0].plot(n, [s.e_t23_s * 1e3 for s in sums], "o-", label="e_t23")
    ax[0].plot(n, [s.e_t34_s * 1e3 for s in sums], "o-", label="e_t34")
    ax[0].set_ylabel("error, ms")
    ax[0].legend()
    ax[1].plot(n, [s.k1 for s in sums], "o-", label="K1")
    ax1 = ax[1].twinx()
    ax1.plot(n, [s.k2 for s in sums], "s-", color="tab:orange", label="K2")
    ax[1].set_ylabel("K1")
    ax1.set_ylabel("K2")
    ax[2].plot(n, [s.f0_n for s in sums], "o-", label="F0, N")
    ax[2].plot(n, [s.stroke_pressure_pa / 1e3 for s in sums], "s-", label="P_s, kPa")
    ax2 = ax[2].twinx()
    ax2.plot(n, [s.stroke_m * 1e3 for s in sums], "^-", color="tab:green", label="L2, mm")
    ax2.set_ylabel("L2, mm")
    ax[2].legend(loc="upper left")
    ax2.legend(loc="upper right")
    ax[2].set_xlabel("shift")
    fig.tight_layout()
    fig.savefig(os.path.join(run, "learning.png"), dpi=90)
    plt.close(fig)
    lines += ["## Learning", "", "![learning](learning.png)", ""]
    # Bus
    per_id, first, last = collections.Counter(), None, None
    pat = re.compile(r"^\((\d+\.\d+)\) \S+ ([0-9A-F]+)#([0-9A-F]*)")
    bits = 0
    path = os.path.join(run, "candump.log")
    if os.path.exists(path):
        for line in open(path):
            m = pat.match(line)
            if not m:
                continue
            t = float(m.group(1))
            first = t if first is None else first
            last = t
            per_id[m.group(2)] += 1
            dlc = len(m.group(3)) // 2
            bits += 8 * dlc + 47 + (34 + 8 * dlc - 1) // 4
    lines += ["## Bus", "", "| ID | frames |", "|---|---|"] + [f"| 0x{k} | {v} |" for k, v in sorted(per_id.items())] + [""]
    if first is not None and last and last > first:
        lines.append(f"Bus load (worst-case stuffing, 500 kbit/s) over the run: {100 * bits / (last - first) / 500e3:.1f} %")
    for name in ("plant.log", "controller.log"):
        p = os.path.join(run, name)
        if os.path.exists(p):
            tail = [l.rstrip() for l in open(p) if re.search(r"ticks|frames|rejected|jitter|simulated", l)]
            lines += ["", f"`{name}`:", "", "```"] + tail[-4:] + ["```"]
    timing = plant["PLANT_TIMING"]
    if timing:
        t = timing[-1]
        lines += ["", f"Plant timing ({t.mode}): late ticks {sum(x.late_ticks for x in timing)} of {sum(x.ticks for x in timing)}; "
                  f"last window wake-up jitter p50 {t.wakeup_jitter_p50_s * 1e6:.0f} us, p99 {t.wakeup_jitter_p99_s * 1e6:.0f} us; "
                  f"compute p99 {t.compute_p99_s * 1e6:.0f} us"]
    for name, msgs in (("plant_truth.csv", truth), ("estimator_state.csv", est), ("shift_summary.csv", sums),
                       ("adaptation.csv", ctl["ADAPTATION"]), ("plant_timing.csv", plant["PLANT_TIMING"])):
        write_csv(os.path.join(run, name), msgs)
    counts = ", ".join(f"{k} {len(v)}" for k, v in sorted({**plant, **ctl}.items()))
    lines += ["", f"LCM messages in the log(s): {counts}."]
    traces = (("plant_truth", truth), ("estimator_state", est), ("shift_summary", sums),
              ("adaptation", ctl["ADAPTATION"]), ("plant_timing", plant["PLANT_TIMING"]))
    write_mf4(os.path.join(run, "traces.mf4"), traces)
    lines += ["", "CSV exports of every trace: plant_truth.csv, estimator_state.csv, shift_summary.csv, "
              "adaptation.csv, plant_timing.csv; all of them in one MF4 file (ASAM MDF 4.10, one channel group "
              "per trace, plant-time axis): traces.mf4."]
    with open(os.path.join(run, "report.md"), "w") as f:
        f.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
