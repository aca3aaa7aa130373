"""Sine-type tests (docs/qualification-sweep.md): the closed-loop sine sweep and its
resonance search, the sine-beat, and the per-cycle tracking they are measured with."""
