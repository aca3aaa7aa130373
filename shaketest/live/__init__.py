"""The live view of a running test (docs/live.md): the side channel a run writes
(:mod:`.channel`), what a viewer makes of it (:mod:`.state`), the page and its server
(:mod:`.page`, :mod:`.server`), the terminal view (:mod:`.terminal`) and the watch loop
(:mod:`.watch`)."""
