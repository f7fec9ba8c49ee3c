"""``granlog stress [--quick] -o DIR``: the numerical stress suite (docs/stability.md)."""

from __future__ import annotations

import argparse

HELP = "stress the map: stability map, extremes, rounding; write a report with figures"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", default="stress-out",
                   help="output folder for stress.md, stress.json and the PNGs "
                   "(default stress-out)")
    p.add_argument("--quick", action="store_true",
                   help="small grids and short runs (seconds; what the test suite runs)")


def main(args: argparse.Namespace) -> int:
    from ..studies.stress import run_stress

    res = run_stress(args.output, quick=args.quick)
    counts: dict[str, int] = {}
    for row in res["extremes"]:
        counts[row["status"]] = counts.get(row["status"], 0) + 1
    print("stability map: granlog's bound safe for "
          + ", ".join(f"{law} {'yes' if r['bound_is_safe'] else 'NO'}"
                      for law, r in res["stability"]["laws"].items()))
    print("extremes: " + ", ".join(f"{n} {k}" for k, n in sorted(counts.items())))
    for row in res["extremes"]:
        if row["status"] == "fail":
            detail = row["note"] or row["measured"]
            print(f"  {row['status']}: {row['case']} ({row['setup']}): {detail}")
    for law, r in res["rounding"]["laws"].items():
        g = r["granlog"]
        print(f"rounding ({law}, {res['rounding']['steps']:g} steps): density error "
              f"{g['density_error'][-1]:.2g}, mass error {g['mass_error'][-1]:.2g}")
    print(f"report in {args.output}/stress.md ({res['wall_s']:.0f} s): "
          f"{'pass' if res['ok'] else 'FAIL'}")
    return 0 if res["ok"] else 1
