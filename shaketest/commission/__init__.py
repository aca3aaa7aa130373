"""Commissioning a table the suite has never seen: measure it, fit it, design its loops
(docs/commissioning.md)."""
