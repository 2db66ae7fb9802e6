#!/usr/bin/env python3
"""Writes the open-loop command profiles of the thesis's section 2.5 (baseline and the
off-nominal variants) as CSV files beside this script. Re-run after changing a number.

ONC: boost at P_boost for t_boost, then the stroke pressure P_s with slope s2 until the
calibrated time the open-loop strategy believes torque capacity is gained (t_ramp), then
the capacity ramp s3 to the lock-up pressure. OFG: held at line pressure, released by a
ramp starting at t_release."""
import os

HERE = os.path.dirname(os.path.abspath(__file__))
LINE_KPA = 1600.0


def write(name, comment, t_boost, p_boost=600.0, p_s=140.0, s2=100.0, t_ramp=0.30, s3=900.0, p_lock=1200.0,
          t_release=0.24, release_s=0.12):
    onc = [(0.0, p_boost), (t_boost - 0.001, p_boost), (t_boost, p_s), (t_ramp, p_s + s2 * (t_ramp - t_boost))]
    p_r = onc[-1][1] + 40.0
    onc += [(t_ramp + 0.001, p_r), (t_ramp + 0.001 + (p_lock - p_r) / s3, p_lock), (2.0, p_lock)]
    ofg = [(0.0, LINE_KPA), (t_release - 0.001, LINE_KPA), (t_release, 350.0), (t_release + release_s, 0.0), (2.0, 0.0)]

    def at(pts, t):
        for (a, va), (b, vb) in zip(pts, pts[1:]):
            if a <= t <= b:
                return va + (vb - va) * (t - a) / (b - a)
        return pts[-1][1]

    times = sorted({round(t, 6) for t, _ in onc + ofg})
    with open(os.path.join(HERE, name), "w") as f:
        f.write(f"# {comment}\n")
        f.write(f"# ONC: boost {p_boost:.0f} kPa for {t_boost * 1e3:.0f} ms, P_s {p_s:.0f} kPa, s2 {s2:.0f} kPa/s, "
                f"ramp {s3:.0f} kPa/s from {t_ramp:.3f} s; OFG released from {t_release:.3f} s\n")
        f.write("time_s,onc_kpa,ofg_kpa\n")
        for t in times:
            f.write(f"{t:.3f},{at(onc, t):.1f},{at(ofg, t):.1f}\n")


if __name__ == "__main__":
    write("baseline.csv", "Calibrated baseline (thesis 2.5): boost, stroke ramp, capacity ramp.", t_boost=0.100)
    write("over_boost.csv", "Over-boost: the boost lasts until the clutch has stroked.", t_boost=0.190)
    write("under_boost.csv", "Under-boost: the boost ends early; the clutch fills at low pressure.", t_boost=0.040)
    write("over_stroke.csv", "Over-stroke: stroke pressure too high.", t_boost=0.100, p_s=185.0)
    write("under_stroke.csv", "Under-stroke: stroke pressure below the return-spring preload.", t_boost=0.100, p_s=90.0)
    write("over_boost_under_stroke.csv", "Over-boost and under-stroke combined (thesis Fig. 2-11).", t_boost=0.190,
          p_s=90.0)
