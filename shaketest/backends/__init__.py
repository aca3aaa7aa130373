"""Tables behind one interface: ``make_backend("sim" | "rig://HOST:PORT" | "files:DIR")``."""

from __future__ import annotations

from ..defaults import BACKEND, CONTROLLER, PLANT, SEED
from .interface import Backend, BackendInfo, PlaybackInterrupted, Response, play_drive
from .url import BackendUrl, parse_backend_url

__all__ = ["Backend", "BackendInfo", "BackendUrl", "PlaybackInterrupted", "Response",
           "make_backend", "parse_backend_url", "play_drive"]


def make_backend(spec: str = BACKEND, *, plant=PLANT, controller: str = CONTROLLER,
                 seed: int = SEED, single_axis: bool = False, one_axis: bool = False,
                 axis: str | None = None, **options) -> Backend:
    """Create a backend from its spec string.

    Parameters
    ----------
    spec : str
        ``"sim"`` (simulated table), ``"rig://HOST:PORT"`` (a rig over the streaming protocol),
        or ``"files:DIR"`` (file exchange with a controller that imports/exports files).
    plant, controller, seed :
        Simulator settings (preset name/path or loaded parameters, inner loop, noise seed). A
        multi-axis plant (:func:`shaketest.plant.multiaxis_preset.is_multiaxis`: ``biaxial``,
        ``3dof``, ``triaxial``, …) is simulated by
        :class:`~shaketest.backends.multiaxis_table.MultiAxisTable`, the same Backend with one
        drive channel per DOF (docs/multiaxis.md §7); a rig serves whatever table it drives.
    single_axis : bool
        For a stage that drives one axis (``sine``, ``sweep``, ``pretest``, …): a multi-axis
        ``plant`` is then refused as a single-axis preset would be read (PresetError), before
        anything is played.
    one_axis, axis : bool, str or None
        For a stage that drives one axis of any table (``sine``, ``sweep``, ``beat``,
        ``play``): a multi-axis ``plant`` is served as the one-channel view of its translation
        ``axis`` (None: the first), every other DOF held at zero
        (:class:`~shaketest.backends.axis_view.AxisView`, docs/multiaxis.md §11); ``axis``
        on a single-axis plant is refused (InputError).
    options :
        Passed to the rig or file backend.
    """
    url = parse_backend_url(spec)
    if url.kind == "sim":
        from ..plant.multiaxis_preset import is_multiaxis

        if is_multiaxis(plant) and not single_axis:
            from .multiaxis_table import MultiAxisTable

            table = MultiAxisTable(plant, controller, seed)
            if not one_axis:
                return table
            from .axis_view import AxisView

            return AxisView(table, axis)
        if axis is not None:
            from ..errors import InputError

            raise InputError(f"--axis {axis}: {getattr(plant, 'name', plant)} is a "
                             "single-axis table; drop --axis")
        from .sim import SimBackend

        return SimBackend(plant, controller, seed)
    if axis is not None:
        from ..errors import InputError

        raise InputError(f"--axis {axis}: --backend {spec} is driven through the drive "
                         "channels it declares; --axis chooses an axis of a simulated "
                         "multi-axis table (--backend sim); drop --axis")
    if url.kind == "rig":
        from .rig import RigBackend

        return RigBackend.from_url(url.text, **options)
    from .files import FileBackend

    return FileBackend(url.directory, **options)
