"""Defaults of the table backends: ramps, the files exchange, the rig check, the stop.

Re-exported by :mod:`shaketest.defaults` (read them as ``defaults.NAME``). Imports nothing.
"""

#: time a simulated table (single- and multi-axis) takes to bring the platen to rest after a
#: stop, s: a cosine ramp of the played command back to rest, short next to any record
SIM_RAMP_DOWN_S = 1.0
#: time a ramp-down of the rig emulator may take, s (declared to the client in its hello): a
#: real table's hydraulics need seconds to come to rest from a full-stroke motion
RIG_RAMP_DOWN_S = 5.0
#: wait for each response file of the files:DIR exchange, s: a lab's controller may take
#: minutes to play a long frame and write its answer
FILES_TIMEOUT_S = 600.0
#: time between two looks for a response file, s: cheap on any file system, short next to a frame
FILES_POLL_S = 0.5
#: length of the zero frame `shaketest rig check` round-trips, s: a hundred samples at 1 kHz
RIG_CHECK_FRAME_S = 0.1
#: crossover of the fallback position loop a simulated stop brings the platen home with, Hz:
#: slow and stable on every preset, whatever the law that tripped
STOP_FALLBACK_HZ = 5.0
#: share of a stop's ramp-down time spent moving; the rest holds the centre while it settles
STOP_MOVE_FRACTION = 0.8
