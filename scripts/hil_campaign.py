#!/usr/bin/env python3
"""The robustness campaign of thesis section 3.3.3, run in lockstep in parallel.

    scripts/hil campaign [--manifest FILE] [--plants P1.toml,P2.toml] [--grid 5]
                         [--pedals 20,25,40] [--shifts 30] [--jobs N] [--out DIR] [--build-dir DIR]
                         [-- CAMPAIGN_RUN_ARGS...]
    scripts/hil campaign --report-from DIR [DIR ...] [--out DIR]
    scripts/hil campaign --compare REF_DIR NEW_DIR [--out DIR]

Each run is one `campaign_run` process (the plant and the controller in one thread, in
lockstep through the real codec): a plant config and an initial theta0 (K1, K2 scaled
from the calibration, F0 nominal). The default manifest is the thesis's: a 5 x 5 grid
of K1, K2 (log-spaced over 0.5x..2x, inside the adapter's physical bounds) on 9 plants
(nominal, +-10 % of x_max, x_free, K, K_is), plus six calibrated-baseline runs per
plant (noise seeds 1-6) for the shift-quality comparison. A manifest file holds one run per line, as JSON
({"plant": "...", "k1": 1.0, "k2": 1.0, "f0": 1.0, "baseline": false, "seed": 1}, and
optionally "pedal": 40, in %; --pedals runs every line once at each pedal, and the report
then has a row per plant and pedal, as "nominal @ 40 %"), so
the same list can be cut into pieces and spread over many machines: every run is an
independent job whose JSON result depends on nothing else (see README).

Writes into a new run folder: runs/<n>.json (each run's full result), summary.json
(machine-readable, per plant: runs, converged, shifts to converge median/max, F0 error,
converged K1/K2 and fill-flow spread, settled K1/K2 across runs against one run's wander) and
report.md (convergence against the thesis's 56 % / 57 %,
parameter spread, F0 error, detection errors, quality against the baseline).

--report-from makes summary.json and report.md again from run folders already written
(their runs/*.json, pooled; e.g. the pieces of a campaign spread over machines, or an old
campaign under this script's current report), into a new folder: nothing is overwritten.

--compare REF NEW puts two campaigns side by side, plant by plant (a config change against
the campaign it changes): convergence, detection p95s, and learned-minus-baseline shift
quality with the change in it judged against both campaigns' standard errors. It writes
compare.md into a new folder (--out) and prints it.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import datetime
import json
import math
import os
import shutil
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
THESIS = {"nominal": 0.56, "off-nominal": 0.57}
DEFAULT_PLANTS = ["plant_rt/config/nominal.toml"] + [
    f"plant_rt/config/offnominal/{p}_{s}10.toml"
    for p in ("x_max", "x_free", "k_return", "k_iso")
    for s in ("plus", "minus")
]
HARSH_MARGIN = 0.10  # a dip this fraction beyond the baseline's worst counts as rougher than the baseline
LATE_T23_S = 0.030   # a t23 read this far off the truth is a missed contact, not scatter (~10 x the p50)
# dip, peak and energy are judged on the plant's truth (true_*); the controller's own figures
# (from the torque observer and its torque estimate) are kept beside them.
QUALITY = ["shift_time_s", "fill_delay_s", "true_torque_dip_nm", "true_torque_peak_nm", "turbine_flare_radps",
           "true_clutch_energy_j", "torque_dip_nm", "torque_peak_nm", "clutch_energy_j", "over_boost_s",
           "true_clutch_energy_ofg_held_j", "true_speed_change_s", "ofg_slipped_early"]
# A shift whose off-going clutch first slipped forward (the turbine flaring above its
# 1st-gear speed) more than this before its breakaway into the speed change: let go before
# the on-coming clutch had the torque (campaign_run's true_ofg_first_slip_s, plant truth).
EARLY_SLIP_S = 0.001
FLOW_DP_PA = 200e3
# "After learning" is the last this many shifts of every run, pooled: one shift's dip
# scatters by ~5 N m (sd), so the median of 25 last shifts alone moves by ~1.5 N m between
# campaigns, as much as the differences it is meant to show.
LEARNED_SHIFTS = 10
# Six baseline runs (noise seeds) per plant. With three (until session 31) the baseline's
# mean peak carried a larger standard error than the learned runs' (nominal, 25 %: 0.23
# against 0.18 N m; x_free -10 % 0.48 against 0.16), so the baseline's few shifts decided
# how fine a difference the learned-minus-baseline verdicts could see.
BASELINE_SEEDS = (1, 2, 3, 4, 5, 6)
# Learned against the baseline per oil: shifts are compared within bins this wide (degC,
# centred on multiples of it), the adapter's temperature group (adapter.hpp).
OIL_BIN_C = 5.0
OIL_QUALITY = ["true_torque_dip_nm", "true_clutch_energy_j", "shift_time_s"]
KEYS = {"plant", "k1", "k2", "f0", "baseline", "seed", "pedal"}


class ManifestError(Exception):
    pass


def grid(n: int) -> list[float]:
    if n == 1:
        return [1.0]
    return [round(0.5 * 4.0 ** (i / (n - 1)), 4) for i in range(n)]


def with_pedals(runs: list[dict], pedals: list[float] | None) -> list[dict]:
    """The runs once at each pedal (%; campaign_run --pedal), or as they are (the plant
    configs' pedal) where none is given."""
    if not pedals:
        return runs
    return [dict(r, pedal=p) for p in pedals for r in runs]


def default_manifest(plants: list[str], n: int) -> list[dict]:
    runs = []
    for p in plants:
        # Baseline runs (BASELINE_SEEDS) per plant: its median dip over 30 shifts alone has
        # a standard error of ~1 N m, the size of the differences the report compares.
        for seed in BASELINE_SEEDS:
            runs.append({"plant": p, "k1": 1.0, "k2": 1.0, "f0": 1.0, "baseline": True, "seed": seed})
        # A noise seed of its own per run: with one seed for all, every run's first shift
        # saw the same sensor noise (its dip and flare were one sample, not 25).
        for i, (k1, k2) in enumerate((k1, k2) for k1 in grid(n) for k2 in grid(n)):
            runs.append({"plant": p, "k1": k1, "k2": k2, "f0": 1.0, "baseline": False, "seed": 1 + i})
    return runs


def read_manifest(path: Path) -> list[dict]:
    runs = []
    for lineno, line in enumerate(path.read_text().splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        where = f"{path}:{lineno}"
        try:
            r = json.loads(line)
        except json.JSONDecodeError as e:
            raise ManifestError(f"{where}: not JSON ({e.msg})") from None
        if not isinstance(r, dict) or "plant" not in r:
            raise ManifestError(f"{where}: a run needs at least {{\"plant\": ...}}")
        unknown = set(r) - KEYS
        if unknown:
            raise ManifestError(f"{where}: unknown key(s) {', '.join(sorted(unknown))} (known: {', '.join(sorted(KEYS))})")
        for k in ("k1", "k2", "f0"):
            v = r.get(k, 1.0)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not 0.01 <= v <= 100:
                raise ManifestError(f"{where}: {k} must be a number in [0.01, 100] (got {v!r})")
        if not (ROOT / r["plant"]).is_file() and not Path(r["plant"]).is_file():
            raise ManifestError(f"{where}: plant config {r['plant']!r} not found")
        pedal = r.get("pedal")
        if pedal is not None and (not isinstance(pedal, (int, float)) or isinstance(pedal, bool) or not 1 <= pedal <= 100):
            raise ManifestError(f"{where}: pedal must be a number in [1, 100] % (got {pedal!r})")
        runs.append({"plant": r["plant"], "k1": float(r.get("k1", 1.0)), "k2": float(r.get("k2", 1.0)),
                     "f0": float(r.get("f0", 1.0)), "baseline": bool(r.get("baseline", False)),
                     "seed": int(r.get("seed", 1)), **({"pedal": float(pedal)} if pedal is not None else {})})
    if not runs:
        raise ManifestError(f"{path}: no runs")
    return runs


def run_one(tool: Path, run: dict, shifts: int, tool_args: list[str] = ()) -> dict:
    cmd = [str(tool), "--plant", run["plant"], "--k1", str(run["k1"]), "--k2", str(run["k2"]), "--f0", str(run["f0"]),
           "--shifts", str(shifts), "--seed", str(run["seed"]), *tool_args]
    if run["baseline"]:
        cmd.append("--baseline")
    if run.get("pedal") is not None:
        cmd += ["--pedal", str(run["pedal"])]
    try:
        p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    except OSError as e:  # one run that cannot start is a failed run, not a failed campaign
        return {"error": f"cannot start {tool}: {e}", "run": run}
    if p.returncode != 0:
        return {"error": (p.stderr or p.stdout).strip() or f"exit {p.returncode}", "run": run}
    out = json.loads(p.stdout)
    out["run"] = run
    return out


def progress(done: int, total: int, failed: int) -> None:
    width = 40
    fill = int(width * done / total)
    sys.stderr.write(f"\r[{'#' * fill}{'.' * (width - fill)}] {done}/{total}" + (f" ({failed} failed)" if failed else ""))
    sys.stderr.flush()


def plant_name(path: str) -> str:
    return Path(path).stem


def group_name(r: dict) -> str:
    """A run's row in the report: its plant, and its pedal where the manifest gave one (runs
    at different pedals are different shifts, not more samples of one)."""
    pedal = (r.get("run") or {}).get("pedal")
    return plant_name(r["plant"]) + (f" @ {pedal:g} %" if pedal is not None else "")


def is_nominal(name: str) -> bool:
    return name.split(" @ ")[0] == "nominal"


def median(v):
    return statistics.median(v) if v else None


def quantile(v, q: float):
    """The sample at fraction q of the sorted values (the reports' p90 / p95); None if none."""
    return sorted(v)[int(q * len(v))] if v else None


def quartile_ratio(v: list[float]) -> float | None:
    """Q3 / Q1 - 1: the spread of the middle half, which one outlying run does not decide."""
    if len(v) < 2:
        return None
    q1, _, q3 = statistics.quantiles(v, n=4, method="inclusive")
    return q3 / q1 - 1


def difference(a: list[float], b: list[float]) -> dict | None:
    """Mean of a minus mean of b and its standard error (Welch), shifts taken as independent
    samples: what says whether 'better' is more than the shift-to-shift scatter."""
    if len(a) < 2 or len(b) < 2:
        return None
    se = (statistics.variance(a) / len(a) + statistics.variance(b) / len(b)) ** 0.5
    return {"diff": statistics.fmean(a) - statistics.fmean(b), "se": se}


def with_early_slip(r: dict) -> dict:
    """The run with each shift marked 1 / 0 where its off-going clutch slipped forward before
    its breakaway (EARLY_SLIP_S), None where the run predates the record."""
    def mark(s):
        first, brk = s.get("true_ofg_first_slip_s"), s.get("true_breakaway_s")
        return dict(s, ofg_slipped_early=None if first is None or brk is None else float(brk - first > EARLY_SLIP_S))
    return dict(r, shifts=[mark(s) for s in r.get("shifts", [])])


def summarise(results: list[dict]) -> dict:
    plants: dict[str, dict] = {}
    for r in map(with_early_slip, results):
        if "error" in r:
            continue
        name = group_name(r)
        p = plants.setdefault(name, {"adaptive": [], "baseline": []})
        p["baseline" if r["strategy"] == "baseline" else "adaptive"].append(r)
    summary = {}
    for name, p in sorted(plants.items()):
        ad = p["adaptive"]
        conv = [r for r in ad if r["converged"]]
        conv_truth = [r for r in ad if r["converged_truth"]]
        n_conv = [r["shifts_to_converge"] for r in conv]
        last = [r["shifts"][-1] for r in conv] if conv else []
        k1 = [s["k1"] for s in last]
        k2 = [s["k2"] for s in last]
        # What the two event times do determine: the fill flow at the fill's working pressure
        # drop (K1 dP + K2 sqrt(dP)). K1 and K2 trade along a weak direction; on the nominal
        # model it is the one that leaves the flow at ~200 kPa unchanged.
        flow = [a * FLOW_DP_PA + b * FLOW_DP_PA ** 0.5 for a, b in zip(k1, k2)]
        # The last shift's K1/K2 is one noisy sample of where a run settled: the adapter keeps
        # stepping on each window's errors, so a run wanders around its value, and max / min
        # over 25 runs takes whichever two happened to be at the ends of their wander. What a
        # run settled on is its median over the learned shifts; the runs are then compared by
        # their interquartile ratio, against the wander of one run over the same shifts.
        settled = [r["shifts"][-LEARNED_SHIFTS:] for r in conv]
        settled_k = {k: [median([s[k] for s in sh]) for sh in settled] for k in ("k1", "k2")}
        wander = {k: [max(s[k] for s in sh) / min(s[k] for s in sh) - 1 for sh in settled] for k in ("k1", "k2")}
        f0_err = [abs(r["shifts"][-1]["f0_n"] - r["plant_f0_n"]) / r["plant_f0_n"] for r in ad if r["shifts"]]
        # The Region-2 stroke the adapter settled on against the plant's (runs from before
        # it was adapted have no "stroke_m").
        stroke_err = [median([s["stroke_m"] for s in sh]) / r["plant_stroke_m"] - 1
                      for r, sh in zip(conv, settled) if "plant_stroke_m" in r and all("stroke_m" in s for s in sh)]
        det23 = [abs(s["det_err_t23_s"]) for r in ad for s in r["shifts"] if s["det_err_t23_s"] is not None]
        det34 = [abs(s["det_err_t34_s"]) for r in ad for s in r["shifts"] if s["det_err_t34_s"] is not None]
        # The off-going clutch's breakaway after the true t34 (campaign_run's tie_up_s; None
        # where the runs predate the record): a tie-up, and t34 read that late where the
        # breakaway decides it.
        tie_up = [s["tie_up_s"] for r in ad for s in r["shifts"] if s.get("tie_up_s") is not None]
        # Fills the stroke stage's bound ended with the approach (shaper.hpp, stroke_max_s);
        # None where the runs predate the record.
        recorded_overdue = any("fill_overdue" in s for r in ad for s in r["shifts"])
        overdue = sum(bool(s.get("fill_overdue")) for r in ad for s in r["shifts"]) if recorded_overdue else None

        def chosen(r, which, q):
            shifts = [s for s in r["shifts"] if not s["aborted"] and s.get(q) is not None]
            if not shifts or which == "all":
                return shifts
            return shifts[-LEARNED_SHIFTS:] if which == "learned" else [shifts[0] if which == "first" else shifts[-1]]

        def samples(runs, which):
            return {q: [s[q] for r in runs for s in chosen(r, which, q)] for q in QUALITY}

        def quality(runs, which):
            picked_q = samples(runs, which)
            out = {q: median(v) for q, v in picked_q.items()}
            # A share, not a median of 0s and 1s.
            early = picked_q["ofg_slipped_early"]
            out["ofg_slipped_early"] = statistics.fmean(early) if early else None
            # The Region-3 drive: the share of the same shifts it was on in, and its margin's
            # median over those (null on the others; older runs do not record it at all).
            picked = [s for r in runs for s in chosen(r, which, "shift_time_s")]
            driven = [s["region3_drive_pa"] for s in picked if s.get("region3_drive_pa") is not None]
            recorded = any("region3_drive_pa" in s for s in picked)
            out["region3_driven_share"] = len(driven) / len(picked) if picked and recorded else None
            out["region3_drive_pa"] = median(driven)
            return out

        learned, baseline = samples(ad, "learned"), samples(p["baseline"], "all")
        first = samples(ad, "first")
        # The tail the medians hide: a run from a poor initial model can open with shifts far
        # rougher than anything the calibrated baseline does. Per run, the shifts whose dip
        # is clearly beyond the baseline's worst (by HARSH_MARGIN of it: learned shifts
        # scatter a little wider than the baseline's narrow band, which is not the point).
        # The worst of all the baseline's shifts grows with their count: 3 -> 6 seeds
        # (session 31) took K_is -10 %'s from 47.8 to 55.7 N m, the other plants' by 0-2.
        base_dips = baseline["true_torque_dip_nm"]
        worst_base = max(base_dips) if base_dips else None
        harsh = worst_base * (1 + HARSH_MARGIN) if worst_base is not None else None
        beyond = [sum(1 for s in r["shifts"] if not s["aborted"] and s.get("true_torque_dip_nm") is not None
                      and s["true_torque_dip_nm"] > harsh) for r in ad] if harsh is not None else []
        first_dips = sorted(first["true_torque_dip_nm"])
        # Why a first shift dips: the boost still on at the contact (campaign_run's over_boost_s,
        # the boost's end minus the plant's contact; older runs do not record it).
        first_over = sorted(first["over_boost_s"])

        # Where the plant's oil changed from shift to shift (campaign_run --oil-temps), the
        # pooled comparison mixes oils in different shares (a warm-up's learned shifts are
        # all hot, the baseline's span the warm-up): compare within oil bins too.
        def oil_bin(s):
            t = s.get("oil_temperature_c")
            return None if t is None else OIL_BIN_C * round(t / OIL_BIN_C)

        def by_oil(runs, which):
            out: dict[float, dict[str, list]] = {}
            for r in runs:
                for q in OIL_QUALITY:
                    for s in chosen(r, which, q):
                        if oil_bin(s) is not None:
                            out.setdefault(oil_bin(s), {k: [] for k in OIL_QUALITY})[q].append(s[q])
            return out

        learned_oil, baseline_oil = by_oil(ad, "learned"), by_oil(p["baseline"], "all")
        oils = sorted(set(learned_oil) | set(baseline_oil))
        per_oil = None
        if len(oils) > 1:
            # The Region-3 drive's share of the learned shifts in each oil (None where the
            # runs do not record it): the drive is kept per oil, so it differs between bins.
            picked = [s for r in ad for s in chosen(r, "learned", "true_torque_dip_nm") if oil_bin(s) is not None]
            recorded = any("region3_drive_pa" in s for s in picked)

            def driven_share(t):
                here = [s for s in picked if oil_bin(s) == t]
                return sum(s.get("region3_drive_pa") is not None for s in here) / len(here) if here and recorded else None

            def tie_up_p95(t):
                return quantile([s["tie_up_s"] for s in picked if oil_bin(s) == t and s.get("tie_up_s") is not None], 0.95)

            per_oil = [{"oil_c": t,
                        "learned_shifts": len(learned_oil.get(t, {}).get("true_torque_dip_nm", [])),
                        "baseline_shifts": len(baseline_oil.get(t, {}).get("true_torque_dip_nm", [])),
                        "region3_driven_share": driven_share(t),
                        "tie_up_p95_s": tie_up_p95(t),
                        **{q: difference(learned_oil.get(t, {}).get(q, []), baseline_oil.get(t, {}).get(q, []))
                           for q in OIL_QUALITY}}
                       for t in oils if t in learned_oil]

        summary[name] = {
            "runs": len(ad),
            "converged": len(conv),
            "converged_against_truth": len(conv_truth),
            "shifts_to_converge": {"median": median(n_conv), "max": max(n_conv) if n_conv else None},
            "f0_error": {"median": median(f0_err), "max": max(f0_err) if f0_err else None},
            "settled_stroke_error": {"median": median(stroke_err), "min": min(stroke_err) if stroke_err else None,
                                     "max": max(stroke_err) if stroke_err else None},
            "converged_k1_spread": (max(k1) / min(k1) - 1) if len(k1) > 1 else None,
            "converged_k2_spread": (max(k2) / min(k2) - 1) if len(k2) > 1 else None,
            "converged_flow_spread": (max(flow) / min(flow) - 1) if len(flow) > 1 else None,
            "settled": {k: {"across_runs_iqr": quartile_ratio(settled_k[k]), "in_a_run_median": median(wander[k])}
                        for k in ("k1", "k2")},
            "detection_abs_error_s": {
                "t23_p50": median(det23), "t23_p95": quantile(det23, 0.95),
                "t34_p50": median(det34), "t34_p95": quantile(det34, 0.95),
                "t23_late_shifts": sum(1 for e in det23 if e > LATE_T23_S), "t23_shifts": len(det23),
                "tie_up_p50": median(tie_up), "tie_up_p95": quantile(tie_up, 0.95)},
            "fills_overdue": overdue,
            # The baseline does not learn: every one of its shifts is a sample of it (one
            # shift's dip alone scatters by +-10 N m: the max over the noisy observer).
            "quality": {"baseline": quality(p["baseline"], "all"), "adaptive_first": quality(ad, "first"),
                        "adaptive_last": quality(ad, "last"), "adaptive_learned": quality(ad, "learned")},
            "learned_minus_baseline": {q: difference(learned[q], baseline[q]) for q in QUALITY},
            "learned_minus_baseline_by_oil": per_oil,
            "dip_tail": {
                "baseline_max_nm": worst_base,
                "first_p90_nm": quantile(first_dips, 0.9),
                "first_max_nm": first_dips[-1] if first_dips else None,
                "first_over_boost_p90_s": quantile(first_over, 0.9),
                "harsh_nm": harsh,
                "runs_first_beyond_baseline": sum(1 for d in first_dips if harsh is not None and d > harsh),
                "shifts_beyond_baseline": {"median": median(beyond), "max": max(beyond) if beyond else None,
                                           "total": sum(beyond)}},
            "aborted_shifts": sum(s["aborted"] for r in ad for s in r["shifts"]),
            "rejected_frames": sum(r["rejected_frames"] for r in ad + p["baseline"]),
        }
    return summary


def fmt(v, scale=1.0, spec=".1f"):
    return "-" if v is None else format(v * scale, spec)


def baseline_settings(settings: dict) -> str:
    """The calibrated baseline's constants, where the runs recorded them."""
    if "baseline_fill_s" not in settings:
        return ""
    fill = settings["baseline_fill_s"]
    return (f"; the baseline's boost {1e3 * settings['baseline_boost_s']:.0f} ms, stroke pressure "
            f"{settings['baseline_stroke_pressure_pa'] / 1e3:.0f} kPa, fill "
            + (f"{1e3 * fill:.0f} ms" if fill > 0 else "ended by the detected t23"))


def pi_wait_name(value) -> str:
    """The torque PI's wait as campaign_run records it: a name, or (runs before session 13)
    true / false, which meant "always" / "never"."""
    return ("always" if value else "never") if isinstance(value, bool) else str(value)


def speed_change_settings(settings: dict) -> str:
    """The inertia phase's speed change (session 17): its own time in the feed-forward,
    whether the reference was re-aimed at it, (session 28) the converter's feed-forward
    along its plan and (session 29) whether the plan's time counts from the re-aim or from
    the change's backdated start. Older runs: the phase's time for both."""
    if not settings.get("speed_change_s"):
        return ""
    converter = settings.get("speed_change_ff") == "converter" and settings.get("speed_change_reaim")
    return (f", speed change {1e3 * settings['speed_change_s']:.0f} ms"
            + (" (the reference re-aimed at its start)" if settings.get("speed_change_reaim") else "")
            + (f", then planned over {1e3 * (settings['speed_change_plan_s'] or settings['speed_change_s']):.0f} ms "
               + ("from the re-aim " if settings.get("speed_change_plan_from_reaim") else "") + "with "
               f"the converter's turbine torque in the feed-forward (the ratio integral leaking over "
               f"{1e3 * settings['ratio_integral_leak_s']:.0f} ms)" if converter else ""))


def to_plates_settings(settings: dict) -> str:
    """A torque phase run on to the plates: the push after it (session 31: the off-going
    capacity plus a margin, or times a factor) and (session 32) whether the adaptive
    controller hands over on the model's trusted t34. Older runs recorded neither."""
    if "ofg_overpower_margin_nm" not in settings:
        return ""
    margin = settings["ofg_overpower_margin_nm"]
    push = (f"the off-going capacity plus {margin:g} N m" if margin > 0
            else f"{settings['ofg_overpower']:g} times the off-going capacity")
    on_model = settings.get("to_plates_on_model_t34")
    return (f", a phase run on to the plates pushed with {push}"
            + (f" and, adaptive, handed over {1e3 * settings['to_plates_model_lead_s']:g} ms before the model's trusted t34"
               if on_model else ""))


def settings_line(settings: dict | None, tool_args: list[str]) -> str:
    """What the controller ran with (campaign_run's 'controller' record), so a report says
    which calibration its figures belong to."""
    if not settings:
        return "Controller settings: not recorded by these runs."
    cfg = settings.get("config") or "the built-in defaults"
    return (f"Controller settings: {cfg}; torque phase {1e3 * settings['torque_phase_s']:.0f} ms, its law held to "
            f"{1e3 * settings['torque_law_min_s']:.0f} ms"
            + (f", its integral waiting for the contact: {pi_wait_name(settings['torque_pi_waits_for_contact'])}"
               if "torque_pi_waits_for_contact" in settings else "")
            + f", off-going margin {settings['ofg_margin']:g}"
            + (f", Region-3 drive {settings['region3_drive_pa'] / 1e3:.0f} kPa" if "region3_drive_pa" in settings else "")
            + (f" (down {settings['region3_drive_step_down_pa'] / 1e3:g} / up {settings['region3_drive_step_up_pa'] / 1e3:g} "
               "kPa per driven shift)" if "region3_drive_step_down_pa" in settings else "")
            + (f", {settings['region3_drive_below_ceiling_pa'] / 1e3:.0f} kPa where the turbine torque is below Region 3's "
               "ceiling" + (f" less {settings['region3_drive_below_ceiling_margin_nm']:g} N m"
                            if "region3_drive_below_ceiling_margin_nm" in settings else "")
               if settings.get("region3_drive_below_ceiling_pa", math.inf) < settings.get("region3_drive_pa", 0) else "")
            + (f", its trust within {settings['region3_drive_oil_band_c']:g} degC of oil, kept in cells "
               f"{settings['region3_drive_cell_c']:g} degC apart" if "region3_drive_cell_c" in settings else "")
            + (f", its floor held until the model puts t34 {1e3 * settings['region3_drive_after_release_s']:.0f} ms past the "
               "off-going release" if settings.get("region3_drive_after_release_s") else "")
            + speed_change_settings(settings)
            + to_plates_settings(settings)
            + (f", first fill {1e3 * settings['first_boost_cap_s']:.0f} ms then {settings['approach_pa'] / 1e3:.0f} kPa"
               if "first_boost_cap_s" in settings else "")
            + (f" for {1e3 * settings['approach_fill_s']:.0f} ms" if "approach_fill_s" in settings else "")
            + f", adapter window "
            f"{settings['adapter_window_shifts']} shifts, K prior {1e3 * settings['adapter_k_prior_s']:g} ms/unit, "
            f"Jacobian {settings['adapter_jacobian']}"
            + (f", window fitted per {settings['adapter_temperature_group_c']:g} degC of oil"
               if settings.get("adapter_temperature_group_c") else "")
            + ("" if settings.get("cap_follows_temperature", True) else ", boost caps not scaled for the oil")
            + baseline_settings(settings)
            + (f"; campaign_run arguments: `{' '.join(tool_args)}`." if tool_args else "."))


def oil_line(results: list[dict]) -> str:
    """The plants' oil temperature through the runs (campaign_run's plant_oil_temperatures_c:
    one value held, or each shift's in turn), and the pedal they ran at (plant_pedal)."""
    schedules = {tuple(r["plant_oil_temperatures_c"]) for r in results if r.get("plant_oil_temperatures_c")}
    if not schedules:
        return "Plant oil: not recorded by these runs."
    def one(t):
        return f"{t[0]:g} degC throughout" if len(t) == 1 else " / ".join(f"{v:g}" for v in t) + " degC, a shift each in turn"
    pedals = sorted({r["plant_pedal"] for r in results if r.get("plant_pedal") is not None})
    pedal = (" Pedal: " + ", ".join(f"{100 * v:g} %" for v in pedals) + ".") if pedals else ""
    return "Plant oil: " + "; ".join(one(t) for t in sorted(schedules)) + "." + pedal


def verdict_cell(x: dict | None, scale: float, spec: str) -> str:
    """A learned-minus-baseline difference, +- 2 standard errors, and whether it is more."""
    if x is None:
        return "-"
    verdict = " (better)" if x["diff"] < -2 * x["se"] else " (worse)" if x["diff"] > 2 * x["se"] else ""
    return f"{fmt(x['diff'], scale, spec)} +- {fmt(2 * x['se'], scale, spec)}{verdict}"


def drive(q: dict) -> str:
    share = q.get("region3_driven_share")
    if not share:
        return "-" if share is None else "off"
    return f"{fmt(q.get('region3_drive_pa'), 1e-3, '.0f')} ({100 * share:.0f} %)"


def report(summary: dict, failed: list[dict], shifts: int, wall_s: float | None, settings: dict | None = None,
           tool_args: list[str] = (), oil: str = "") -> str:
    lines = ["# Robustness campaign (thesis section 3.3.3)", "", settings_line(settings, list(tool_args)), "",
             *([oil, ""] if oil else []),
             f"{sum(p['runs'] for p in summary.values())} adaptive runs of {shifts} shifts"
             + (f" in {wall_s:.0f} s wall. " if wall_s is not None else " (re-made from their run files). ")
             + 
             "Converged: |e_t23| and |e_t34| (model minus detected) within 5 ms on 3 consecutive shifts; "
             "'vs truth' applies the same rule to model minus the plant's truth.", "",
             f"Spreads are max / min - 1 over the converged runs; 'flow' is K1 dP + K2 sqrt(dP) at {FLOW_DP_PA / 1e3:.0f} kPa, "
             "the combination the two times determine.", "",
             "| plant | runs | converged | % | vs truth | shifts (median / max) | F0 error median | K1 spread | K2 spread | flow spread |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    nom = [p for n, p in summary.items() if is_nominal(n)]
    off = [p for n, p in summary.items() if not is_nominal(n)]
    for name, p in summary.items():
        pct = 100.0 * p["converged"] / p["runs"] if p["runs"] else 0
        lines.append(f"| {name} | {p['runs']} | {p['converged']} | {pct:.0f} % | {p['converged_against_truth']} | "
                     f"{fmt(p['shifts_to_converge']['median'], spec='.0f')} / {fmt(p['shifts_to_converge']['max'], spec='.0f')} | "
                     f"{fmt(p['f0_error']['median'], 100)} % | {fmt(p['converged_k1_spread'], 100)} % | "
                     f"{fmt(p['converged_k2_spread'], 100)} % | {fmt(p['converged_flow_spread'], 100)} % |")
    for label, group in (("nominal", nom), ("off-nominal", off)):
        runs = sum(p["runs"] for p in group)
        if runs:
            c = sum(p["converged"] for p in group)
            lines.append(f"\n{label}: {c}/{runs} converged ({100.0 * c / runs:.0f} %; thesis {100 * THESIS[label]:.0f} %)")
    lines += ["", "## K1, K2 and the stroke L2 across initial conditions", "",
              f"A converged run's settled K1 / K2 / L2 is its median over its last {LEARNED_SHIFTS} shifts. 'Across runs' "
              "is Q3 / Q1 - 1 of the settled values over the converged runs; 'in a run' the median over runs of one "
              "run's own max / min - 1 over those shifts (the adapter's wander about where it settled), the scale "
              "the runs' differences compare with. 'L2 vs plant' is the settled Region-2 stroke (x_max - x_free) "
              "against the plant's: median (min .. max) over the converged runs.", "",
              "| plant | K1 across runs | K1 in a run | K2 across runs | K2 in a run | L2 vs plant |",
              "|---|---|---|---|---|---|"]
    for name, p in summary.items():
        st = p.get("settled")
        se = p.get("settled_stroke_error") or {}
        stroke = (f"{fmt(se['median'], 100, '+.1f')} % ({fmt(se['min'], 100, '+.1f')} .. {fmt(se['max'], 100, '+.1f')})"
                  if se.get("median") is not None else "-")
        if st:
            lines.append(f"| {name} | {fmt(st['k1']['across_runs_iqr'], 100)} % | {fmt(st['k1']['in_a_run_median'], 100)} % | "
                         f"{fmt(st['k2']['across_runs_iqr'], 100)} % | {fmt(st['k2']['in_a_run_median'], 100)} % | {stroke} |")
    lines += ["", "## Detection against the plant's truth", "",
              f"'t23 late' counts the adaptive shifts whose t23 was read more than {1e3 * LATE_T23_S:.0f} ms off the "
              "truth (a missed contact); 'fills overdue' those whose stroke stage outwaited its bound and took the "
              "approach. 'Tie-up' is the off-going clutch's breakaway after the true t34 (the plant's truth): the "
              "two clutches held together, and t34 read that late where the breakaway decides it.", "",
              "| plant | t23 p50 | t23 p95 | t34 p50 | t34 p95 | t23 late | fills overdue | tie-up p50 / p95 |",
              "|---|---|---|---|---|---|---|---|"]
    for name, p in summary.items():
        d = p["detection_abs_error_s"]
        late = f"{d['t23_late_shifts']} of {d['t23_shifts']}" if "t23_late_shifts" in d else "-"
        overdue = p.get("fills_overdue")
        lines.append(f"| {name} | {fmt(d['t23_p50'], 1e3)} ms | {fmt(d['t23_p95'], 1e3)} ms | "
                     f"{fmt(d['t34_p50'], 1e3)} ms | {fmt(d['t34_p95'], 1e3)} ms | {late} | "
                     f"{'-' if overdue is None else overdue} | "
                     + (f"{fmt(d['tie_up_p50'], 1e3)} / {fmt(d['tie_up_p95'], 1e3)} ms |"
                        if d.get("tie_up_p95") is not None else "- |"))
    lines += ["", f"## Shift quality: calibrated baseline (all its shifts), first adaptive shift and last {LEARNED_SHIFTS} "
              "adaptive shifts (medians over runs)", "",
              "Dip, peak and energy are the plant's truth (output-shaft torque, on-coming clutch); "
              "'dip, observer' is the controller's own reading through the torque observer.", "",
              "'Boost end' is the boost's end minus the plant's contact (positive: still on at the contact). "
              "'Region-3 drive' is the drive's margin (median over the shifts it was on in) and the share of shifts "
              "it was on in. 'Early slips' is the share of shifts whose off-going clutch slipped forward (a flare) "
              "before its breakaway into the speed change: let go before the on-coming clutch had the torque.", "",
              "| plant | strategy | shift time s | fill delay s | dip N m | peak N m | flare rad/s | energy J | dip, observer N m "
              "| boost end ms | Region-3 drive kPa | early slips |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, p in summary.items():
        for label, key in (("baseline", "baseline"), ("adaptive, first", "adaptive_first"),
                           (f"adaptive, last {LEARNED_SHIFTS}", "adaptive_learned")):
            q = p["quality"][key]
            lines.append(f"| {name} | {label} | {fmt(q['shift_time_s'], spec='.3f')} | {fmt(q['fill_delay_s'], spec='.3f')} | "
                         f"{fmt(q['true_torque_dip_nm'])} | {fmt(q['true_torque_peak_nm'])} | "
                         f"{fmt(q['turbine_flare_radps'])} | {fmt(q['true_clutch_energy_j'], spec='.0f')} | "
                         f"{fmt(q['torque_dip_nm'])} | {fmt(q.get('over_boost_s'), 1e3)} | {drive(q)} | "
                         f"{fmt(q.get('ofg_slipped_early'), 100, '.1f')}{'' if q.get('ofg_slipped_early') is None else ' %'} |")
    lines += ["", f"## After learning minus the baseline (means of the last {LEARNED_SHIFTS} adaptive shifts of every run "
              "against all the baseline's shifts, +- 2 standard errors)", "",
              "Negative is better for every column but the last; '(better)' / '(worse)' where the difference exceeds "
              "2 SE. Where the energy went: 'of it, off-going held' is the part dissipated before the off-going "
              "clutch broke away (the fill and hand-over, at full slip), the rest the speed change's; 'speed change' "
              "is the plant's breakaway to lock-up, not judged (a longer change costs energy and spares the peak).", "",
              "| plant | shift time ms | fill delay ms | dip N m | peak N m | flare rad/s | energy J "
              "| of it, off-going held J | early slips % | speed change ms |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for name, p in summary.items():
        d = p["learned_minus_baseline"]
        cells = []
        for q, scale, spec in (("shift_time_s", 1e3, ".0f"), ("fill_delay_s", 1e3, ".0f"), ("true_torque_dip_nm", 1, ".1f"),
                               ("true_torque_peak_nm", 1, ".1f"), ("turbine_flare_radps", 1, ".2f"),
                               ("true_clutch_energy_j", 1, ".0f"), ("true_clutch_energy_ofg_held_j", 1, ".0f"),
                               ("ofg_slipped_early", 100, ".1f")):
            cells.append(verdict_cell(d.get(q), scale, spec))
        change = d.get("true_speed_change_s")
        cells.append("-" if change is None else f"{fmt(change['diff'], 1e3, '.1f')} +- {fmt(2 * change['se'], 1e3, '.1f')}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    by_oil = [(name, row) for name, p in summary.items() for row in (p.get("learned_minus_baseline_by_oil") or [])]
    if by_oil:
        lines += ["", f"## After learning minus the baseline, in the same oil ({OIL_BIN_C:g} degC bins)", "",
                  "The plant's oil changed through the runs, so the table above compares shifts in different oils in "
                  "different shares; here each of the learned shifts above is compared with the baseline's shifts in "
                  "the same oil ('learned driven': the share of them the Region-3 drive, kept per oil, was on in; "
                  "'tie-up p95': the off-going clutch's breakaway after the true t34 in them). "
                  "Negative is better; '-' where a bin holds fewer than two shifts of either.", "",
                  "| plant | oil degC | learned / baseline shifts | learned driven | tie-up p95 ms | dip N m | energy J | "
                  "shift time ms |",
                  "|---|---|---|---|---|---|---|---|"]
        for name, row in by_oil:
            share = row.get("region3_driven_share")
            lines.append(f"| {name} | {row['oil_c']:g} | {row['learned_shifts']} / {row['baseline_shifts']} | "
                         f"{'-' if share is None else format(100 * share, '.0f') + ' %'} | "
                         f"{fmt(row.get('tie_up_p95_s'), 1e3)} | "
                         f"{verdict_cell(row['true_torque_dip_nm'], 1, '.1f')} | "
                         f"{verdict_cell(row['true_clutch_energy_j'], 1, '.0f')} | "
                         f"{verdict_cell(row['shift_time_s'], 1e3, '.0f')} |")
    lines += ["", "## The dip's tail: the first adaptive shifts against the baseline's worst", "",
              "The medians above hide the runs that start from a poor model: their first shifts can dip far deeper "
              f"than any of the baseline's. 'Beyond' counts the shifts whose dip (the truth's) exceeds the baseline's "
              f"worst shift by more than {100 * HARSH_MARGIN:.0f} % of it.", "",
              "| plant | baseline worst N m | beyond, N m | first shift p90 N m | first shift worst N m | "
              "runs whose first is beyond | shifts beyond per run (median / max / all runs) | first shift's boost end p90 ms |",
              "|---|---|---|---|---|---|---|---|"]
    for name, p in summary.items():
        t = p["dip_tail"]
        b = t["shifts_beyond_baseline"]
        lines.append(f"| {name} | {fmt(t['baseline_max_nm'])} | {fmt(t['harsh_nm'])} | {fmt(t['first_p90_nm'])} | "
                     f"{fmt(t['first_max_nm'])} | "
                     f"{t['runs_first_beyond_baseline']} of {p['runs']} | {fmt(b['median'], spec='.0f')} / "
                     f"{fmt(b['max'], spec='.0f')} / {b['total']} | {fmt(t.get('first_over_boost_p90_s'), 1e3)} |")
    if failed:
        lines += ["", f"## {len(failed)} runs failed", ""] + [f"- {f['run']}: {f['error']}" for f in failed]
    return "\n".join(lines) + "\n"


def read_runs(folders: list[Path]) -> tuple[list[dict], int, list[str]]:
    """The run results in the folders' runs/*.json, the most shifts any has, and the
    campaign_run arguments their summaries recorded (where all agree)."""
    results, args = [], set()
    for d in folders:
        files = sorted((d / "runs").glob("*.json"))
        if not files:
            raise ManifestError(f"{d}: no runs/*.json (not a campaign folder)")
        for f in files:
            try:
                r = json.loads(f.read_text())
            except (OSError, ValueError) as e:
                raise ManifestError(f"{f}: not a run result ({e})") from None
            if not isinstance(r, dict) or not ("error" in r or ("plant" in r and "strategy" in r and "shifts" in r)):
                raise ManifestError(f"{f}: not a run result (no 'plant', 'strategy' and 'shifts', nor 'error')")
            results.append(r)
        try:
            args.add(tuple(json.loads((d / "summary.json").read_text()).get("tool_args", [])))
        except (OSError, ValueError):
            args.add(None)
    shifts = max((len(r["shifts"]) for r in results if "shifts" in r), default=0)
    return results, shifts, list(args.pop()) if len(args) == 1 and None not in args else []


def write_report(out: Path, results: list[dict], shifts: int, wall: float | None, tool_args: list[str]) -> str:
    failed = [r for r in results if "error" in r]
    summary = summarise(results)
    settings = next((r["controller"] for r in results if "controller" in r and r.get("strategy") == "adaptive"), None)
    (out / "summary.json").write_text(json.dumps({"shifts_per_run": shifts, "tool_args": tool_args, "wall_s": wall,
                                                  "failed_runs": len(failed), "controller": settings,
                                                  "plants": summary}, indent=1) + "\n")
    text = report(summary, failed, shifts, wall, settings, tool_args, oil_line(results))
    (out / "report.md").write_text(text)
    return text


def read_summary(folder: Path) -> dict:
    """A campaign folder's summary.json, or ManifestError naming the folder and what is wrong."""
    path = folder / "summary.json"
    try:
        s = json.loads(path.read_text())
    except OSError as e:
        raise ManifestError(f"--compare: {path}: {e.strerror or e}") from None
    except json.JSONDecodeError as e:
        raise ManifestError(f"--compare: {path}: not JSON ({e.msg}, line {e.lineno})") from None
    if not isinstance(s, dict) or not isinstance(s.get("plants"), dict):
        raise ManifestError(f"--compare: {path}: no 'plants' table (not a campaign summary)")
    return s


# Learned-minus-baseline columns of the comparison: (summary key, heading, scale to the unit shown).
COMPARED_QUALITY = [("shift_time_s", "shift time ms", 1e3), ("true_torque_dip_nm", "dip N m", 1.0),
                    ("true_torque_peak_nm", "peak N m", 1.0), ("true_clutch_energy_j", "energy J", 1.0)]


def compare_summaries(ref: dict, new: dict, ref_name: str, new_name: str) -> str:
    """Markdown: each plant of both campaigns, REF -> NEW. A quality change is called better /
    worse where it exceeds twice the combined standard error of the two campaigns'
    learned-minus-baseline means (lower is better in every column compared). The two are
    combined as if independent: campaigns on the same seeds are positively correlated, so
    this errs towards calling a change noise."""
    def ms(v):
        return "-" if v is None else f"{v * 1e3:.1f}"

    lines = [f"# {new_name} against {ref_name}", "",
             f"REF: `{ref_name}` (campaign_run arguments: `{' '.join(ref.get('tool_args') or []) or 'none'}`)",
             f"NEW: `{new_name}` (campaign_run arguments: `{' '.join(new.get('tool_args') or []) or 'none'}`)", "",
             "Each cell is REF -> NEW. Learned minus baseline: the means of the last 10 adaptive shifts "
             "against the baseline's; the change is marked (better) / (worse) where it exceeds 2 combined SE.", "",
             "| plant | converged | vs truth | t23 p95 ms | t34 p95 ms | tie-up p95 ms | "
             + " | ".join(h for _, h, _ in COMPARED_QUALITY) + " |",
             "|---" * (6 + len(COMPARED_QUALITY)) + "|"]
    rp, np_ = ref["plants"], new["plants"]
    for name in sorted(set(rp) & set(np_)):
        a, b = rp[name], np_[name]
        da, db = a.get("detection_abs_error_s") or {}, b.get("detection_abs_error_s") or {}
        cells = [name, f"{a.get('converged')}/{a.get('runs')} -> {b.get('converged')}/{b.get('runs')}",
                 f"{a.get('converged_against_truth')} -> {b.get('converged_against_truth')}"]
        for k in ("t23_p95", "t34_p95", "tie_up_p95"):
            cells.append(f"{ms(da.get(k))} -> {ms(db.get(k))}")
        qa, qb = a.get("learned_minus_baseline") or {}, b.get("learned_minus_baseline") or {}
        for key, _, scale in COMPARED_QUALITY:
            x, y = qa.get(key), qb.get(key)
            if not x or not y:
                cells.append("-")
                continue
            change = (y["diff"] - x["diff"]) * scale
            se2 = 2 * (x["se"] ** 2 + y["se"] ** 2) ** 0.5 * scale
            verdict = " (better)" if change < -se2 else " (worse)" if change > se2 else ""
            cells.append(f"{x['diff'] * scale:+.1f} -> {y['diff'] * scale:+.1f} ({change:+.1f} +- {se2:.1f}){verdict}")
        lines.append("| " + " | ".join(cells) + " |")
    for where, names in (("REF", set(rp) - set(np_)), ("NEW", set(np_) - set(rp))):
        for name in sorted(names):
            lines.append("| " + " | ".join([name, f"only in {where}"] + [""] * (4 + len(COMPARED_QUALITY))) + " |")
    return "\n".join(lines) + "\n"


def new_folder(out: Path | None, kind: str) -> Path:
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    out = out or ROOT / "runs" / f"{stamp}-{kind}"
    n = 1
    base = out
    while out.exists():
        out = Path(f"{base}-{n}")
        n += 1
    out.mkdir(parents=True)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--report-from", type=Path, nargs="+", metavar="DIR",
                    help="make the summary and report again from these run folders' runs/*.json (into --out)")
    ap.add_argument("--compare", type=Path, nargs=2, metavar=("REF", "NEW"),
                    help="two campaign folders side by side, plant by plant (compare.md into --out)")
    ap.add_argument("--manifest", type=Path, help="one run per line (JSON); default: the thesis's grid")
    ap.add_argument("--plants", help="comma-separated plant configs for the default grid")
    ap.add_argument("--grid", type=int, default=5, help="K1 x K2 grid size of the default manifest")
    ap.add_argument("--pedals", help="comma-separated pedals (%%): every run of the manifest once at each, "
                                     "reported per plant and pedal (default: the plant configs' pedal)")
    ap.add_argument("--shifts", type=int, default=30)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--build-dir", type=Path, default=ROOT / "build/default")
    ap.add_argument("tool_args", nargs="*", metavar="-- ARG",
                    help="after --: passed to every campaign_run (e.g. -- --window 1), recorded in summary.json")
    a = ap.parse_args()
    if a.compare:
        try:
            ref, new = (read_summary(d) for d in a.compare)
        except ManifestError as e:
            print(f"hil campaign: {e}", file=sys.stderr)
            return 2
        text = compare_summaries(ref, new, str(a.compare[0]), str(a.compare[1]))
        out = new_folder(a.out, "compare")
        (out / "compare.md").write_text(text)
        print(text)
        print(f"hil campaign: comparison {out / 'compare.md'}")
        return 0
    if a.report_from:
        try:
            results, shifts, tool_args = read_runs(a.report_from)
        except ManifestError as e:
            print(f"hil campaign: {e}", file=sys.stderr)
            return 2
        out = new_folder(a.out, "report")
        print(write_report(out, results, shifts, None, tool_args))
        print(f"hil campaign: {len(results)} runs from {', '.join(map(str, a.report_from))}: report {out / 'report.md'}, "
              f"summary {out / 'summary.json'}")
        return 0
    if a.shifts < 1 or a.grid < 1 or a.jobs < 1:
        ap.error("--shifts, --grid and --jobs must be positive")
    tool = (a.build_dir / "controller/campaign_run").resolve()
    if not tool.is_file():
        print(f"hil campaign: {tool} not built (cmake --build --preset default)", file=sys.stderr)
        return 1
    try:
        if a.manifest:
            runs = read_manifest(a.manifest)
        else:
            plants = a.plants.split(",") if a.plants else DEFAULT_PLANTS
            for p in plants:
                if not (ROOT / p).is_file() and not Path(p).is_file():
                    raise ManifestError(f"plant config {p!r} not found")
            runs = default_manifest(plants, a.grid)
        pedals = None
        if a.pedals:
            try:
                pedals = [float(v) for v in a.pedals.split(",")]
            except ValueError:
                raise ManifestError(f"--pedals {a.pedals!r}: not a comma-separated list of numbers") from None
            if not all(1 <= v <= 100 for v in pedals):
                raise ManifestError(f"--pedals {a.pedals!r}: each must be in [1, 100] %")
        if pedals and "--pedal" in a.tool_args:
            raise ManifestError("--pedals and campaign_run's --pedal (after --) both set the pedal: give one")
        runs = with_pedals(runs, pedals)
    except (ManifestError, OSError) as e:
        print(f"hil campaign: {e}", file=sys.stderr)
        return 2

    out = new_folder(a.out, "campaign")
    (out / "runs").mkdir()
    (out / "manifest.jsonl").write_text("".join(json.dumps(r) + "\n" for r in runs))
    # The campaign runs its own copy of the tool: a rebuild while it runs (minutes) must
    # neither break nor mix its runs.
    shutil.copy2(tool, out / "campaign_run")
    tool = out / "campaign_run"
    print(f"hil campaign: {len(runs)} runs of {a.shifts} shifts on {a.jobs} cores -> {out}")

    start = datetime.datetime.now()
    results: list[dict] = [None] * len(runs)  # type: ignore[list-item]
    failed = []
    with cf.ThreadPoolExecutor(max_workers=a.jobs) as pool:  # each job is its own process
        futures = {pool.submit(run_one, tool, r, a.shifts, a.tool_args): i for i, r in enumerate(runs)}
        done = 0
        for f in cf.as_completed(futures):
            i = futures[f]
            results[i] = f.result()
            (out / "runs" / f"{i:04d}.json").write_text(json.dumps(results[i]) + "\n")
            if "error" in results[i]:
                failed.append(results[i])
            done += 1
            progress(done, len(runs), len(failed))
    sys.stderr.write("\n")
    wall = (datetime.datetime.now() - start).total_seconds()
    print(write_report(out, results, a.shifts, wall, a.tool_args))
    print(f"hil campaign: report {out / 'report.md'}, summary {out / 'summary.json'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
