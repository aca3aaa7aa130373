"""`shaketest synthesize --components x=h.csv,z=v.csv`: independent motions, one per axis
(shaketest.synthesis.synthesize_axes)."""

from __future__ import annotations

from pathlib import Path

from .common import checked_output

AXES = ("x", "y", "z")


def parse_rrs_components(text: str) -> dict[str, Path]:
    """``"x=h.csv,z=v.csv"`` -> {"x": Path("h.csv"), "z": Path("v.csv")}.

    Raises
    ------
    InputError
        Not AXIS=FILE pairs, an axis other than x, y, z, or one given twice.
    """
    from ..errors import InputError

    out = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        axis, sep, name = part.partition("=")
        axis = axis.strip().lower()
        if not sep or not name.strip() or axis not in AXES or axis in out:
            raise InputError(f"--components {text!r}: give distinct AXIS=RRS_FILE pairs with "
                             "AXIS one of x, y, z, e.g. --components x=h.csv,z=v.csv")
        out[axis] = Path(name.strip())
    if len(out) < 2:
        raise InputError(f"--components {text!r}: give two or more axes (one motion: --rrs)")
    return out


def component_path(output: Path, axis: str) -> Path:
    """``motion.csv`` -> ``motion-x.csv``: the motion file of one axis."""
    return output.with_name(f"{output.stem}-{axis}{output.suffix or '.csv'}")


def synthesize_axes_cmd(components: str, duration: float, strong: float, seed: int,
                        plant: str, output: Path, allow_reduced: bool, overwrite: bool,
                        json_out: bool) -> None:
    from ..errors import LimitError
    from ..synthesis.rrs import read_rrs
    from ..synthesis.synthesize import write_motion
    from ..synthesis.synthesize_axes import axis_tables, synthesize_components
    from .output import err_console, print_json

    files = parse_rrs_components(components)
    paths = {a: component_path(output, a) for a in files}
    for a, path in paths.items():
        checked_output(path, inputs={f"--components {a}": files[a], "--plant": plant},
                       overwrite=overwrite)
    rrs = {a: read_rrs(f) for a, f in files.items()}
    result = synthesize_components(rrs, axis_tables(plant, list(rrs)), duration, strong, seed)
    short = [a for a, s in result.components.items() if not s.compliance.passed]
    if short and not allow_reduced:
        raise LimitError(f"the table of --plant {plant} cannot hold the RRS of axis "
                         f"{', '.join(short)} (TRS/RRS within 0.9-1.3 at too few points); "
                         "lower the RRS or pass --allow-reduced")
    if not result.independent:
        raise LimitError(f"synthesize --components: {'; '.join(result.lines())}; after "
                         f"{max(result.draws.values())} draws of random phases; try another "
                         "--seed or a longer --duration")
    for a, syn in result.components.items():
        write_motion(syn, paths[a], [f"axis {a} of {', '.join(result.components)}; seeds "
                                     f"{result.seeds}", *result.lines()])
    if json_out:
        print_json({"outputs": {a: str(p) for a, p in paths.items()}, **result.as_dict()})
    else:
        _print(result, paths, plant)
    for a in short:
        err_console.print(f"warning: axis {a}: the motion is reduced to the table's capacity",
                          highlight=False)


def _print(result, paths: dict, plant: str) -> None:
    from .output import console

    for a, syn in result.components.items():
        c, d = syn.compliance, syn.conditioned
        console.print(f"axis {a} -> {paths[a]} (seed {syn.seed}, table {plant}): TRS/RRS "
                      f"{c.ratio.min():.3f}..{c.ratio.max():.3f}, within tolerance at "
                      f"{100 * c.share_within:.1f} % of {c.frequencies.size} points; PGA "
                      f"{d.pga / 9.80665:.3f} g, peak displacement {1e3 * d.pgd:.1f} mm",
                      highlight=False)
    for line in result.lines():
        console.print(line, highlight=False)
