"""Required response spectra and the motions synthesised to them (docs/qualification-spectra.md):
RRS, spectral matching, durations, statistically independent components, and the judgement
of a qualification run against its RRS (docs/qualification-sequence.md)."""
