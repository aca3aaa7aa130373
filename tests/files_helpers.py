"""What a lab does on the other side of the files:DIR exchange (tests only)."""


def header_value(drive_text: str, key: str) -> str:
    """``# key = value`` from a drive file's header (session id, frame)."""
    for line in drive_text.splitlines():
        if line.startswith(f"# {key} = "):
            return line.split(" = ", 1)[1].strip()
    raise AssertionError(f"drive file has no '# {key} = ' line")


def write_marker(response, session: str, frame: int, samples: int, digest: str | None = None,
                 name: str | None = None, extra: str = ""):
    """The completion marker a lab writes once the response file is complete."""
    import hashlib

    digest = digest or hashlib.sha256(response.read_bytes()).hexdigest()
    marker = response.parent / (name or response.name.replace(".csv", ".done"))
    tmp = marker.with_name(f".{marker.name}.part")  # written whole, then renamed
    tmp.write_text(f'session = "{session}"\nframe = {frame}\nsamples = {samples}\n'
                   f'sha256 = "{digest}"\n{extra}')
    tmp.rename(marker)
    return marker
