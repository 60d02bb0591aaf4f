"""ratbrdf: fit measured BRDFs with verified, pole-free rational functions.

The Python face of the Rust engine (see the project README):

>>> import ratbrdf
>>> report = ratbrdf.fit("data/retro-3M-jaune.dat", retro_half=True, dt=1.5)  # doctest: +SKIP
>>> model = report.model                                                    # doctest: +SKIP
>>> model.eval(wi, wo)              # (n, 3) arrays in, (n,) f_r out           # doctest: +SKIP

``fit`` takes the options of ``ratbrdf fit`` as keyword arguments, with the
same defaults; errors raise ``ValueError`` (bad input or settings) or
``OSError`` (files) with the command line's messages.
"""

import json as _json

from ._ratbrdf import Dataset, FitReport, Model, Pack, Sampler, __version__, fit, read_data

__all__ = ["Dataset", "FitReport", "Model", "Pack", "Sampler", "fit", "read_data", "report_dict", "__version__"]


def report_dict(report: FitReport) -> dict:
    """The full fit report as Python objects (what ``fit --report-json`` writes)."""
    return _json.loads(report.to_json())
