"""Reports: the paper's figures, response spectra and acceptance, as HTML, PDF and PNG.

Callable as :func:`shaketest.report.build.build_report` (docs/api.md).
"""

from ..callable_module import make_callable

make_callable(__name__, "shaketest.report.build:build_report")
