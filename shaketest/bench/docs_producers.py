"""One producer per docs-numbers block: the command it runs and the text it renders.

Each producer names the commands it needs (as a user types them, ``shaketest ...`` or
``python examples/...``); :func:`produce` runs every distinct command once, in a fresh process
with an 80-column terminal width (what the documentation shows is what a user's terminal
shows), two at a time, and hands their outputs to the producers' render functions.
``cheap`` producers are the ones the test suite runs (about a minute of CPU in all).
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import tempfile
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Output:
    """What one command printed."""

    stdout: str
    stderr: str
    code: int
    workdir: Path

    def json(self) -> dict:
        return json.loads(self.stdout)


@dataclass(frozen=True)
class Producer:
    """A block's commands and how its text is rendered from their outputs."""

    commands: tuple[str, ...]
    render: Callable[..., str]
    cheap: bool = True
    #: a timing: its text depends on the machine and its load, so it is made only when asked
    #: for (``make bench-numbers``, or by name), never by a whole run or ``--check``
    timing: bool = False


def _lines(text: str) -> str:
    """``text`` without trailing blanks on its lines or at its end (rich pads to the width)."""
    return "\n".join(line.rstrip() for line in text.strip("\n").rstrip().splitlines())


def fenced(shown: str, out: Output, stream: str = "stdout") -> str:
    """A fenced block: the command as shown, then what it printed."""
    return f"\n```\n$ {shown}\n{_lines(getattr(out, stream))}\n```\n"


def run_command(command: str, root: Path, workdir: Path) -> Output:
    """Run ``command`` in ``workdir``, 80 columns wide: ``A && B`` runs A, then B if A passed.

    A command is ``shaketest ...`` or ``python examples/...``; the output is the last one's.
    """
    out = None
    for part in command.split(" && "):
        out = _run_one(part, root, workdir)
        if out.code != 0:
            break
    return out


def _run_one(command: str, root: Path, workdir: Path) -> Output:
    argv = [str(root / a) if a.startswith("examples/") else a for a in shlex.split(command)]
    if argv[0] == "shaketest":
        argv = [sys.executable, "-m", "shaketest.cli.main", *argv[1:]]
    elif argv[0] == "python":
        argv = [sys.executable, *argv[1:]]
    env = {**os.environ, "COLUMNS": "80", "LINES": "50", "NO_COLOR": "1", "TERM": "dumb"}
    env.pop("FORCE_COLOR", None)
    done = subprocess.run(argv, cwd=workdir, env=env, capture_output=True, text=True,
                          stdin=subprocess.DEVNULL)
    return Output(done.stdout, done.stderr, done.returncode, workdir)


def produce(names: list[str], root: Path, workdir: Path | None = None) -> dict[str, str]:
    """The text of every block in ``names``, each command run once."""
    commands = sorted({c for n in names for c in PRODUCERS[n].commands}, key=_cost_first)
    with tempfile.TemporaryDirectory(prefix="docs-numbers-") as tmp:
        where = Path(workdir or tmp)
        with ThreadPoolExecutor(max_workers=2) as pool:
            outputs = dict(zip(commands, pool.map(lambda c: run_command(c, root, where),
                                                  commands), strict=True))
        failed = {c: o for c, o in outputs.items() if o.code != 0 and c not in EXPECTED_TO_FAIL}
        if failed:
            command, out = next(iter(failed.items()))
            raise RuntimeError(f"docs-numbers: `{command}` exited {out.code}: "
                               f"{(out.stderr or out.stdout).strip().splitlines()[-1:]}")
        return {n: PRODUCERS[n].render(*(outputs[c] for c in PRODUCERS[n].commands))
                for n in names}


def _cost_first(command: str) -> tuple[int, str]:
    """The long commands first, so two workers finish together."""
    return (0 if any(word in command for word in ("sweep", "qualify", "reproduce")) else 1,
            command)


# ---------------------------------------------------------------- the commands the docs show

ITERATE = ("shaketest iterate --record elcentro --pga 0.26 --controller backstepping "
           "--plant paper --iterations 5 --output run.h5")
SINE_PID = ("shaketest sine --freq 2 --amplitude 0.2 --controller pid --plant paper "
            "--output sine-pid.h5")
SINE_BS = "shaketest sine --controller backstepping --plant paper --output sine-bs.h5"
SINE_REFUSED = "shaketest sine --freq 0.5 --amplitude 0.2"
SINE_LAB_BS = "shaketest sine --controller backstepping --plant lab --output sine-lab-bs.h5 --json"
SINE_LAB_PID = "shaketest sine --controller pid --plant lab --output sine-lab-pid.h5 --json"
SINE_TVC = "shaketest sine --controller tvc --plant paper --output sine-tvc.h5 --json"
SWEEP = ("shaketest sweep --from 1 --to 33 --rate 2 --amplitude 0.1 --plant lab-specimen-light "
         "--output sweep.h5 --json")
BEAT = ("shaketest beat --freq 6 --cycles 10 --beats 5 --amplitude 0.2 --pause 2 "
        "--plant lab-specimen-light --output beat.h5 --json")
FRICTION = "shaketest friction identify --plant lab --output friction.h5"
RRS = "shaketest rrs ac156 --sds 0.9 --z-over-h 1 --output rrs-points.csv --json"
SYNTH = ("shaketest rrs ac156 --sds 0.9 --z-over-h 1 --output rrs.csv && shaketest synthesize "
         "--rrs rrs.csv --duration 30 --strong 20 --seed 0 --output motion.csv --json")
API = "python examples/api_example.py api-out"
#: docs/control-design.md §7: the law from a file against backstepping, the same 2 Hz sine
SINE_LAW, SINE_LAW_BS = (f"shaketest sine --controller {c} --plant paper --freq 2 --amplitude 0.1 "
                         f"--output sine-law-{n}.h5 --json" for c, n in (
                             ("examples/controllers/p_only.py", "p-only"), ("backstepping", "bs")))
QUALIFY = "shaketest qualify examples/ac156.toml --output qualify-ac156 --json"
YIELDING = "python examples/yielding_specimen.py yielding-out"

#: commands whose failure is what the block shows
EXPECTED_TO_FAIL = {SINE_REFUSED}


def _pct_range(values, digits=1) -> str:
    lo, hi = min(values), max(values)
    return f"{lo:+.{digits}f}–{abs(hi) if lo >= 0 else hi:.{digits}f} %".replace("-", "−")


def _iterate(out: Output) -> str:
    shown = ITERATE.replace(" --iterations", " \\\n      --iterations")
    return fenced(shown, out)


def _sine_lab(bs: Output, pid: Output, tvc: Output) -> str:
    thd = {k: o.json()["acc_thd_fundamental_pct"] for k, o in (("bs", bs), ("pid", pid),
                                                               ("tvc", tvc))}
    return (f"backstepping gives {thd['bs']:.1f} % against {thd['pid']:.1f} % for PID; the "
            f"three-variable controller (`--controller tvc`) gives {thd['tvc']:.1f} % on `paper`")


def _law_file(law: Output, bs: Output) -> str:
    m, b = law.json(), bs.json()
    return (f"comes out at {m['acc_fundamental_g']:.4f} g "
            f"({abs(m['acc_fundamental_g'] / 0.1 - 1) * 100:.1f} % "
            f"{'low' if m['acc_fundamental_g'] < 0.1 else 'high'}); the P loop, which does not "
            f"compensate friction, shows the stick-slip as acceleration distortion: "
            f"{m['acc_thd_fundamental_pct']:.1f} % of the fundamental, against "
            f"{b['acc_thd_fundamental_pct']:.2f} % for backstepping on the same sine")


def _sweep_json(out: Output) -> str:
    return fenced(SWEEP.replace(" --output", " \\\n      --output"), out)


def _sweep_prose(out: Output) -> str:
    r = out.json()
    res = r["resonances"][0]
    return (f"found at {res['frequency_hz']:.5f} Hz and {100 * res['damping_ratio']:.4f} %, "
            f"its closed-form amplification {res['amplification']:.2f}, with the table within "
            f"{r['amplitude_error_max_pct']:.2f} % of 0.1 g (THD at most "
            f"{r['thd_max_pct']:.2f} %, median {r['thd_median_pct']:.2f} %)")


def _beat(out: Output) -> str:
    r = out.json()
    beats = r["beats"]
    return (f"the fitted amplitude is within {r['amplitude_error_max_pct']:.1f} % of the "
            f"command (raw peaks {_pct_range([b['peak_error_pct'] for b in beats])}, lab's "
            f"friction spikes), the specimen peaks at "
            f"{max(b['specimen_peak_g'] for b in beats):.1f} g")


def _friction(out: Output) -> str:
    paste = out.stdout[out.stdout.index("[controller_model.friction]"):]
    paste = paste[:paste.index("\nartifact:")]
    return f"\n```\n$ {FRICTION}\n...\n{_lines(paste)}\n```\n"


def _synth_points(rrs: Output, synth: Output) -> str:
    c = synth.json()["compliance"]
    within = round(c["share_within"] * c["points"])
    share = "all " if within == c["points"] else ""
    return (f"{share}{within} of its {c['points']} points (the RRS file itself tabulates "
            f"{rrs.json()['points']}: these and AC156's 8.3 Hz corner)")


def _synth_range(synth: Output) -> str:
    c = synth.json()["compliance"]
    return f"{c['ratio_min']:.2f}–{c['ratio_max']:.2f}"


def _trs_points(synth: Output) -> str:
    return f"{synth.json()['compliance']['points']} points"


def _rrs_points(rrs: Output) -> str:
    return f"{rrs.json()['points']} points"


def _qualify(out: Output) -> str:
    """The README's sentence on the AC156 example (its first axis)."""
    summary = out.json()
    axis = next(iter(summary["axes"].values()))
    trs, motion, table = axis["trs"], axis["duration"], axis["table_duration"]
    res = axis["resonances"][0]
    passes = "pass" if axis["iterations"] == 1 else "passes"
    verdict = "passes" if summary["passed"] else "fails"
    return (f"{verdict} at {round(trs['share_within'] * trs['points'])} of its {trs['points']} "
            f"points after {axis['iterations']} {passes}, TRS/RRS {trs['ratio_min']:.3f}–"
            f"{trs['ratio_max']:.3f} ({trs['margin'] * 100:.1f} % inside the nearer bound at its "
            f"worst point, {trs['margin_at_hz']:.0f} Hz), D5–95 {motion['d5_95_s']:.2f} s "
            f"(motion) and {table['d5_95_s']:.2f} s (table), with the specimen found at "
            f"{res['before_hz']:.3f} Hz before and {res['after_hz']:.3f} Hz after")


AMPLITUDE = "shaketest bench --only amplitude --json"


def _ratio_cell(d: dict, low: str = "min_ratio") -> str:
    if "error" in d:
        return "stopped" if "stopped" in d["error"] else "refused"
    if d["max_ratio"] == d[low]:
        return f"{d['max_ratio']:.3f}"
    return f"{d['max_ratio']:.3f} / {d[low]:.3f}"


def _amplitude(out: Output) -> str:
    """The README's table of `bench --only amplitude` (held-out set)."""
    rows = out.json()["amplitude"]["rows"]
    lines = ["", "| table | specimen | controller | sweep max / min (min off fₙ) | "
             "beat max / min | sine | specimen peak / limit |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        sw = r["sweep"]
        off = sw.get("min_ratio_off_resonance")
        sweep = _ratio_cell(sw) + ("" if "error" in sw or off is None else f" ({off:.3f})")
        peaks = [r[t]["specimen_peak"] for t in ("sweep", "beat", "sine") if "error" not in r[t]]
        peak = f"{max(peaks):.2f}" if peaks else "—"
        lines.append(f"| {r['case']} | {r.get('specimen', '—')} | {r['controller']} | {sweep} | "
                     f"{_ratio_cell(r['beat'])} | {_ratio_cell(r['sine'])} | {peak} |")
    return "\n".join(lines) + "\n"


def _api(out: Output) -> str:
    return fenced(API, out)


def _yielding(out: Output) -> str:
    """The README's table and paragraph of El Centro at 0.3 g on the yielding specimens,
    staged and iterated at full level (examples/yielding_specimen.py)."""
    j = out.json()

    def pct(x, digits=2):
        return f"{100 * x:.{digits}f} %"

    def last_at(run, level):
        rows = [(int(k), r) for k, r in run["passes"].items() if r["level"] == level]
        return max(rows, key=lambda kr: kr[0]) if rows else (None, None)

    def freqs(r):
        return ", ".join(f"{f:.2f}" for f in r["frequency_hz"]) + " Hz"

    cols = [("SDOF, 25 %", j["sdof"], 0.25), ("SDOF, 50 %", j["sdof"], 0.5),
            ("SDOF, 100 % once", j["sdof"], 1.0), ("elastic twin, 100 % once", j["elastic"], 1.0),
            ("3-storey, 100 % once", j["3storey"], 1.0)]
    picked = []
    for name, run, level in cols:
        k, r = last_at(run, level)
        if r is None and run.get("stopped_in"):
            picked.append((f"{name} (pass {run['stopped_in']})", None, run["stopped"]))
        else:
            picked.append((f"{name} (pass {k})", r, None))
    lines = ["| | " + " | ".join(p[0] for p in picked) + " |",
             "|---|" + "---|" * len(picked)]

    def row(label, cell):
        cells = []
        for _, r, stop in picked:
            if r is None:
                cells.append("stopped: storey-drift interlock" if stop else "—")
            else:
                cells.append(cell(r))
        lines.append(f"| {label} | " + " | ".join(cells) + " |")

    row("in-band RMS error", lambda r: pct(r["inband"]))
    row("correlation", lambda r: pct(r["correlation"], 3))
    row("PGA error", lambda r: pct(r["pga_error"]))
    row("ductility (peak drift / yield drift, storey 1)",
        lambda r: f"{r['ductility'][0]:.2f}" if "ductility" in r else "—")
    row("specimen frequency: start, lowest, end",
        lambda r: freqs(r) if "frequency_hz" in r else "elastic")
    row("hysteretic energy since new", lambda r: f"{r['dissipated_j']:.0f} J"
        if "dissipated_j" in r else "—")
    full = j["full"]
    done = sorted((int(k), r) for k, r in full["passes"].items())
    errors = ", ".join(pct(r["inband"]) for _, r in done)
    ductility = ", ".join(f"{r['ductility'][0]:.2f}" for _, r in done)
    text = (f"Iterated at full level instead, every pass meeting the specimen the passes "
            f"before it damaged, the SDOF gives in-band errors {errors} at ductilities "
            f"{ductility} in passes 1–{len(done)}")
    if full.get("stopped"):
        text += (f", and pass {full['stopped_in']} is stopped by the storey-drift interlock "
                 f"({full['stopped'].split('; ')[0].split('interlock tripped: ')[-1]})")
    text += "."
    if j["3storey"].get("stopped"):
        text += (f" On the 3-storey specimen the full-level run after the staged levels is "
                 f"stopped by the storey-drift interlock: "
                 f"{j['3storey']['stopped'].split('; ')[0].split('interlock tripped: ')[-1]}.")
    return "\n" + "\n".join(lines) + "\n\n" + _wrap(text) + "\n"


CHAIN = "shaketest bench --only chain --json"


def _load(d: dict) -> str:
    return f"load average {d['load_before']:.1f}–{d['load_after']:.1f}"


def _chain_ratio(key: str):
    """The README's cell for ``iterate`` or ``sine`` in-process against its kernel time."""
    def render(out: Output) -> str:
        from .chain import BOUNDS

        d, bound = out.json()["chain"][key], BOUNDS[key]
        met = "met" if d["ratio_median"] <= bound else "not met"
        return (f"{d['ratio_median']:.2f}× wall (best of {d['runs']} {d['ratio_best']:.2f}×), "
                f"{d['cpu_ratio_median']:.2f}× in CPU time (best {d['cpu_ratio_best']:.2f}×; "
                f"kernel {d['kernel_cpu_s']:.2f} s of CPU) at {_load(d)}: bound {bound}× {met}")
    return render


def _chain_process(key: str):
    """The README's cell for ``iterate`` or ``report`` as a new process."""
    def render(out: Output) -> str:
        from .chain import BOUNDS

        d, bound = out.json()["chain"], BOUNDS[key]
        met = "met" if d[key] <= bound else "not met"
        return (f"{d[key]:.2f} s wall, {d[key.replace('_s', '_cpu_s')]:.2f} s of CPU at "
                f"{_load(d)}: bound {bound} s {met}")
    return render


def _wrap(text: str, width: int = 96) -> str:
    """``text`` as lines of at most ``width`` characters (the docs' line length)."""
    import textwrap

    return "\n".join(textwrap.wrap(text, width, break_on_hyphens=False))


CAMPAIGN_SCALE = "shaketest bench --only campaign-scale --json"


def _campaign_scale(out: Output) -> str:
    """The README's benchmark cell of `bench --only campaign-scale` (timings: this machine's,
    at the load it had, which the cell states)."""
    r = out.json()["campaign-scale"]
    engines = "; ".join(
        f"{what} {r[k]['runs_per_s']:.2f} runs/s ({r[k]['overhead_per_run_s']:.2f} s a run "
        f"beyond the run itself)" for k, what in (("local", "local pool"),
                                                   ("dask", "Dask, a worker killed")) if k in r)
    same = ("identical to the local one but for wall times" if r.get("summaries_identical")
            else "NOT identical to the local one")
    return (f"{r['plan_runs']} runs: {engines}, {r['workers']} workers, load average "
            f"{r['load_before']:.0f}–{r['load_after']:.0f}; Dask summary {same}; summary peak RSS "
            f"{r['summary_sine']['peak_rss_bytes'] / 1e6:.0f} MB over 1,000 sine artifacts, "
            f"{r['summary_quake']['peak_rss_bytes'] / 1e6:.0f} MB over 1,000 earthquake "
            f"artifacts ({r['summary_quake']['seconds']:.0f} s; bound < 500 MB)")


PRODUCERS: dict[str, Producer] = {
    "readme-iterate": Producer((ITERATE,), _iterate),
    "readme-sine-pid": Producer((SINE_PID,), lambda o: fenced(SINE_PID, o)),
    "readme-sine-bs": Producer((SINE_BS,), lambda o: fenced(SINE_BS, o)),
    "readme-sine-refused": Producer((SINE_REFUSED,), lambda o: fenced(SINE_REFUSED, o, "stderr")),
    "readme-sine-lab": Producer((SINE_LAB_BS, SINE_LAB_PID, SINE_TVC), _sine_lab),
    "readme-sweep": Producer((SWEEP,), _sweep_json),
    "readme-sweep-prose": Producer((SWEEP,), _sweep_prose),
    "readme-beat": Producer((BEAT,), _beat),
    "readme-friction": Producer((FRICTION,), _friction),
    "readme-synth-points": Producer((RRS, SYNTH), _synth_points),
    "trs-points": Producer((SYNTH,), _trs_points),
    "rrs-points": Producer((RRS,), _rrs_points),
    "api-example": Producer((API,), _api),
    "control-design-law-file": Producer((SINE_LAW, SINE_LAW_BS), _law_file),
    "readme-synth-range": Producer((SYNTH,), _synth_range),
    "readme-qualify": Producer((QUALIFY,), _qualify),
    "readme-amplitude": Producer((AMPLITUDE,), _amplitude, cheap=False),
    # about 3 min: three 5-pass runs and a replay, so only in `make docs-numbers`
    "readme-yielding": Producer((YIELDING,), _yielding, cheap=False),
    # issue 26's bounds (bench/chain.py), 2-5 min: timings, so only `make bench-numbers`
    "readme-chain-iterate": Producer((CHAIN,), _chain_ratio("iterate"), False, True),
    "readme-chain-sine": Producer((CHAIN,), _chain_ratio("sine"), False, True),
    "readme-chain-iterate-process": Producer((CHAIN,), _chain_process("iterate_new_process_s"),
                                             False, True),
    "readme-chain-report": Producer((CHAIN,), _chain_process("report_s"), False, True),
    # a timing: 2,000 short runs and two summaries, minutes, so only `make bench-numbers`
    "readme-campaign-scale": Producer((CAMPAIGN_SCALE,), _campaign_scale, False, True),
}
