"""The README run top to bottom in a fresh clone (tests/readme_walk.py).

The fast walk (every command but the slow ones, about 1.5 min of CPU) runs with the suite; the
full walk is marked ``slow`` and runs with ``SHAKETEST_SLOW=1`` (or ``python
tests/readme_walk.py --full``, about 6 min of CPU).
"""

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
import readme_walk  # noqa: E402

README = (readme_walk.ROOT / "README.md").read_text(encoding="utf-8")


def _outputs(command: str) -> list[str]:
    found = re.findall(r"(?:--output|-o)\s+(\S+)", command)
    found += re.findall(r'iterate\(.*?"([^"]+\.h5)"\)', command, re.S)
    return [f.rstrip("/") for f in found]


def test_every_readme_command_is_run_or_skipped_with_a_reason():
    commands = readme_walk.readme_commands(README)
    assert len(commands) > 30
    for c in commands:
        assert c.text.startswith(("shaketest ", "make ", "export ", "from shaketest")), c.text
        assert "..." not in c.text or c.skip_reason(), c.text  # a placeholder is not run
    skipped = [c for c in commands if c.skip_reason()]
    assert all(c.skip_reason() for c in skipped) and len(skipped) < len(commands) / 3


def test_no_two_readme_commands_write_the_same_output():
    """Followed in order, the README once wrote run.h5 six times, so `export run.h5` exported
    the qualification motion's drive, not El Centro's."""
    written: dict[str, str] = {}
    for c in readme_walk.readme_commands(README):
        if "--strict" in c.text or c.skip_reason():
            continue
        for name in _outputs(c.text):
            assert name not in written, f"{name}: by `{written.get(name)}` and `{c.text}`"
            written[name] = c.text
    assert "run.h5" in written and "elcentro.csv" in written


def test_every_artifact_the_walk_can_make_has_an_expectation():
    named = {n for c in readme_walk.readme_commands(README) if not c.skip_reason()
             for n in _outputs(c.text) if n.endswith((".h5", ".csv", ".drv", ".mat"))}
    assert named <= set(readme_walk.EXPECTED)


def _walk(tmp_path, full):
    where = readme_walk.fresh_clone(tmp_path / "clone")
    result = readme_walk.walk(where, full=full)
    assert not result.failures, "\n".join(result.failures)
    return result


def test_readme_walk_fast(tmp_path):
    result = _walk(tmp_path, full=False)
    assert "run.h5" in result.checked and "elcentro.csv" in result.checked
    assert "rig-run.h5" in result.checked and len(result.ran) >= 20


@pytest.mark.slow
def test_readme_walk_full(tmp_path):
    result = _walk(tmp_path, full=True)
    assert {"biaxial-2.h5", "motion-run.h5", "api-run.h5", "qualify-ac156/report.html"} <= set(
        result.checked)
