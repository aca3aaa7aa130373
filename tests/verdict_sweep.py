"""Forty runs judged by the suite and by the oracle (tests/verdict_oracle.py), criterion by
criterion: ``python tests/verdict_sweep.py OUTDIR`` (about half an hour on two busy cores).

Four records at 0.15 g on `lab`, its two specimen presets and `lab` with twice its
acceleration noise, with backstepping and PID (32 runs) and TVC on two of the records (8),
three passes each. Every complete pass of every run is judged by the report (``report
--json``: ``pass_verdicts``) and by the oracle; the script prints each disagreement, whether a
run passes with a failing criterion, and a summary, and exits 1 on any disagreement.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from verdict_oracle import disagreements, oracle

PLAN = """[campaign]
name = "verdict-sweep"
[defaults]
pga_g = 0.15
iterations = 3
pretest_duration_s = 30.0
[[matrix]]
record = ["northridge-sylmar-090", "lomaprieta-corralitos-000", "sanfernando-pacoima-164",
          "elcentro-270"]
plant = ["lab", "lab-specimen-light", "lab-specimen-heavy", "noisy.toml"]
controller = ["backstepping", "pid"]
[[matrix]]
record = ["northridge-sylmar-090", "elcentro-270"]
plant = ["lab", "lab-specimen-light", "lab-specimen-heavy", "noisy.toml"]
controller = ["tvc"]
"""
NOISY = ('base = "lab"\ndescription = "lab with twice its acceleration noise"\n'
         "[sensors]\nacceleration_noise = 0.02\n")


def main(out: Path) -> int:
    from shaketest.cli.main import main as cli

    out.mkdir(parents=True, exist_ok=True)
    (out / "noisy.toml").write_text(NOISY)
    (out / "plan.toml").write_text(PLAN)

    def call(args):
        try:
            cli([str(a) for a in args])
        except SystemExit as exc:
            return exc.code or 0
        return 0

    code = call(["campaign", "run", out / "plan.toml", "-o", out / "runs", "--workers", "1",
                 "--yes", "--json"])
    if code:
        return code
    paths = sorted((out / "runs" / "runs").glob("*.h5"))
    # what `report --json` says of each run, without drawing forty runs' figures
    from shaketest.report.runs import load_runs
    from shaketest.report.sections import analyse, run_json

    runs = [json.loads(json.dumps(run_json(analyse(r, (-0.1, 0.3))), default=float))
            for r in load_runs(paths)]
    bad, n_pass, n_passed, n_floor = [], 0, 0, 0
    for path, run in zip(paths, runs, strict=True):
        exp = oracle(path)
        for v in run["pass_verdicts"]:
            n_pass += 1
            bad += [f"{path.name} pass {v['iteration']}: {d}"
                    for d in disagreements(v, exp["passes"][v["iteration"]])]
            if v["passed"] and not all(c["passed"] for c in v["criteria"]):
                bad.append(f"{path.name} pass {v['iteration']}: passes with a failing "
                           "criterion")
        n_passed += run["passed"]
        n_floor += any(c["status"] == "AT FLOOR" for c in run["verdict"]["criteria"])
        failing = [f"{c['name']} {c['verdict']}" for c in run["verdict"]["criteria"]
                   if not c["passed"]]
        print(f"{path.stem[:60]:60s} best {run['best_pass']} "
              f"{'PASS' if run['passed'] else 'FAIL'} {'; '.join(failing)}")
    print("\n".join(bad) or "no disagreement")
    print(f"{len(paths)} runs, {n_pass} passes judged, {n_passed} runs pass, "
          f"{n_floor} with a criterion at the floor, {len(bad)} disagreements")
    return 1 if bad or len(paths) != 40 else 0


if __name__ == "__main__":
    sys.exit(main(Path(sys.argv[1] if len(sys.argv) > 1 else "verdict-sweep")))
