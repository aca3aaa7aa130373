"""Defaults of the tables behind the backends: the rig emulator (docs/rig-protocol.md) and
the rig client, the files exchange, the simulated tables' ramps and stop.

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

# --- the rig emulator (docs/rig-protocol.md) ---------------------------------------------------

#: interface `rig serve` listens on: this machine only (another needs --allow-remote and a token)
RIG_HOST = "127.0.0.1"
#: TCP port `rig serve` listens on: in the private range (49152–65535), assigned to no service
RIG_PORT = 50020
#: client silence, s, after which the rig ramps down by itself: a few missed frames, not one
RIG_HEARTBEAT_TIMEOUT_S = 3.0
#: time, s, a new connection has in all to authenticate: a slow client, never a squatter
RIG_HANDSHAKE_TIMEOUT_S = 2.0

#: longest wait, s, for a prompt answer from a rig (connect, handshake steps, confirmations)
RIG_TIMEOUT_S = 5.0
#: least estimated entropy, bits, of a rig token: a recorded handshake lets anyone test guesses
#: offline, and 2⁹⁶ guesses are beyond any search; a 16-letter word estimates at most 75
RIG_TOKEN_MIN_BITS = 96.0
#: failed authentications from one address answered at once; a mistyped token is not an attack
RIG_AUTH_FREE_FAILURES = 3
#: s the next attempt waits after the first failure beyond those, doubling with each further
#: failure up to RIG_AUTH_BACKOFF_MAX_S
RIG_AUTH_BACKOFF_S = 1.0
#: s, the longest wait between two checked attempts: a guesser gets one try a minute
RIG_AUTH_BACKOFF_MAX_S = 60.0
#: bytes a response file of the files:DIR exchange may have (rig.toml 'max_response_bytes'):
#: 64 MiB holds a 4-minute frame at 1 kHz of 10 columns written with 17 digits; parsing one
#: costs a few times its size in memory, and a file past it is refused unread
FILES_MAX_RESPONSE_BYTES = 64 * 1024 * 1024
#: the most 'max_response_bytes' may declare: 1 GiB (a bigger answer is not one frame's)
FILES_MAX_RESPONSE_BYTES_CAP = 1024 * 1024 * 1024
