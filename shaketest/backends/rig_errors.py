"""What the rig's refusals mean on the client: the ``error`` messages it sends turned into
exceptions with a hint at the fix, and the faults the client reports back to it before leaving
(docs/rig-protocol.md).
"""

from __future__ import annotations

from ..safety.interlocks import InterlockTrip
from .codes import ErrorCode, Message, ProtocolError

HINTS = {
    ErrorCode.AUTH_FAILED: "check that SHAKETEST_RIG_TOKEN or --token-file holds the rig's token",
    ErrorCode.BUSY: "the rig is serving another client (or too many connections are waiting "
                    "to authenticate); retry when it is free",
    ErrorCode.UNSUPPORTED_VERSION: "client and rig speak different protocol versions",
    ErrorCode.LIMIT_EXCEEDED: "the rig's own limit check refused the frame; nothing moved",
    ErrorCode.TABLE_NOT_SAFE: "a ramp-down failed on the rig; the operator must inspect the "
                              "table and run `shaketest rig clear` there",
}
#: locally detected faults in what the rig sent that the client reports back before leaving
REPORTED = {ErrorCode.BAD_MAC, ErrorCode.REPLAYED, ErrorCode.OUT_OF_ORDER,
            ErrorCode.BAD_FRAMING, ErrorCode.BAD_HEADER, ErrorCode.BAD_VALUE,
            ErrorCode.UNEXPECTED_MESSAGE, ErrorCode.SEQUENCE}


class RigError(ProtocolError):
    """The rig answered with an ``error`` message."""


def remote_error(url: str, msg: Message) -> Exception:
    """The exception an ``error`` message from the rig at ``url`` stands for: an
    :class:`~shaketest.safety.interlocks.InterlockTrip` for a sealed trip report, else a
    :class:`RigError` with a hint at the fix where there is one."""
    fields = msg.fields
    code = fields["code"]
    if code is ErrorCode.INTERLOCK_TRIP and "trip" in fields and msg.sealed:
        t = fields["trip"]
        return InterlockTrip(t["detector"], t["value"], t["limit"], t["units"], t["time"])
    hint = f"; {HINTS[code]}" if code in HINTS else ""
    unsigned = "" if msg.sealed else " (unauthenticated refusal, before the session keys)"
    versions = fields.get("x_versions")
    spoken = f" [rig speaks protocol {', '.join(map(str, versions))}]" if versions else ""
    return RigError(code, f"{url}: {code.name}: {fields['message']}{spoken}{hint}"
                    f"{unsigned}", fatal=fields["fatal"], extra={
                        k: v for k, v in fields.items() if k in ("x_versions", "trip")})
