"""Defaults of `shaketest bench` beside those in the package's table (``BENCH_*`` in
:mod:`shaketest.defaults`): the benchmarks' cases, levels and the issues' bounds they check.

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

#: first family seed `bench --only amplitude` reports; seeds below it are for tuning
BENCH_AMPLITUDE_HELD_OUT_SEED = 4000
#: family seeds tuned on: 3–17 while the sweep's loop was written; 3000–3014 were the first
#: held-out set, whose sines at fₙ went over the bound (they led to the sine's slow ramps and
#: the beat's fitted-amplitude cap), so they count as tuning now
BENCH_AMPLITUDE_TUNING_SEEDS = (3, 6, 16, 17, 3000, 3006, 3009, 3010, 3013, 3014)
#: least modulus margin of a held-out family table's designed loop for it to be benchmarked
BENCH_AMPLITUDE_MIN_MODULUS_MARGIN = 0.4
#: sweep rate of the amplitude benchmark, octaves per minute: twice AC156's, so the resonance
#: is passed faster
BENCH_AMPLITUDE_SWEEP_RATE = 4.0
#: the level, g, each test of the amplitude benchmark is lowered from
BENCH_AMPLITUDE_LEVEL_G = 0.1
#: issue's bound on backstepping's in-band RMS error after commissioning, fraction
#: (docs/commissioning.md §8) ...
BENCH_COMMISSION_INBAND_BOUND = 0.02
#: ... or this many times the table's sensor floor, whichever is larger
BENCH_COMMISSION_INBAND_FLOOR_FACTOR = 1.2
#: issue's bound on the high-band ratio after commissioning
BENCH_COMMISSION_HIGH_BAND_BOUND = 1.5
#: level of the commissioning benchmark's records, g
BENCH_COMMISSION_PGA_G = 0.15
#: share of tables (or of cases) that must meet the commissioning bounds
BENCH_COMMISSION_SHARE_BOUND = 0.95
#: issue's bound on a rehearsed first pass's in-band RMS error, fraction
BENCH_COMMISSION_REHEARSED_BOUND = 0.03
#: simulated length of each kernel benchmark scenario (single- and multi-axis), s
BENCH_KERNEL_SCENARIO_S = 20.0
#: the kernel benchmark keeps repeating a scenario for this long, s: a shared VM's slow spells
#: last seconds
BENCH_KERNEL_REPEAT_S = 3.0
#: simulated length of the kernel benchmark's baseline run (start-up cost), s
BENCH_KERNEL_BASELINE_S = 0.2
#: a mount "5 % off" in the platen benchmark: its lever arm this many times as long
BENCH_PLATEN_SHIFT = 1.05
#: level of the platen benchmark's record, g
BENCH_PLATEN_PGA_G = 0.2
#: sample rate of the rig benchmark's frames, Hz: the paper's 1 kHz
BENCH_RIG_FS = 1000.0
#: amplitude of the rig benchmark's sine drive, m
BENCH_RIG_DRIVE_AMPLITUDE = 1e-3
#: frequency of the rig benchmark's sine drive, Hz
BENCH_RIG_DRIVE_FREQUENCY_HZ = 1.0
#: length of each frame of the rig benchmark's protocol-overhead run, s
BENCH_RIG_FRAME_S = 5.0
#: first seed of the yielding benchmark's report cases' draws (seeds below it were never drawn)
BENCH_YIELDING_REPORT_SEED = 2500
#: the reduced levels the yielding benchmark's iteration runs at, fractions of full level
BENCH_YIELDING_LEVELS = (0.25, 0.5)
#: declared storey drift limit over the design's peak drift (the target ductility's)
BENCH_YIELDING_LIMIT_MARGIN = 1.5
#: and at least this over the equal-energy bound the check before a drive plays uses
#: (docs/safety.md, "Storey drift"): a lab declares what its specimen takes, and the bench
#: plays only specimens that check accepts
BENCH_YIELDING_CHECK_MARGIN = 1.05
#: passes of each commissioning-benchmark run: the paper's 5
BENCH_COMMISSION_PASSES = 5
#: passes of each platen-benchmark run
BENCH_PLATEN_PASSES = 5
#: passes of the yielding benchmark at each reduced level
BENCH_YIELDING_PASSES = 2
#: seed offset of the second noise realisation `bench --only yielding-floor` plays the same
#: full-level drive with (any offset gives independent noise; this one is far from the passes')
BENCH_YIELDING_FLOOR_SEED_OFFSET = 1000
