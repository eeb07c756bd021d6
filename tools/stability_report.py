"""Run every stiff/extreme case of tools/stability_cases.py and write docs/stability.md.

Usage: ``python tools/stability_report.py [--scale 1.0] [--out docs/stability.md]``
(``--scale`` shrinks the cases; the tests run them at 0.1-0.3).
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from stability_cases import CASES, run_case  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "stability.md")
    args = ap.parse_args(argv)
    rows = []
    for name in CASES:
        rec = run_case(name, scale=args.scale)
        print(rec, flush=True)
        rows.append(rec)
    lines = ["# Stability on stiff and extreme cases", "",
             f"Made by `python tools/stability_report.py --scale {args.scale}` (CPU, f64). Each case either completes "
             "(no NaN, energy error reported) or stops with a diagnostic naming the particle; "
             "`tests/test_stability.py` asserts which, at smaller sizes.", "",
             "| case | N | outcome | energy error | smallest dt | steps | wall s |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        outcome = "completes" if r["completed"] else "stops: " + r["failure"].split(":")[0]
        err = f"{r['energy_error']:.2e}" if r.get("energy_error") is not None else "-"
        dt = f"{r['dt_min']:.3g}" if r.get("dt_min") else "-"
        lines.append(f"| {r['case']} | {r['n_particles']} | {outcome} | {err} | {dt} | {r['steps']} | {r['wall_time_s']:.1f} |")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
