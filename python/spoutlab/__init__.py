"""spoutlab from Python: the virtual measurement lab's instruments on numpy
arrays, its runs, and the scores of any algorithm against the simulated truth.

Submodules (units in every docstring; docs/python.md):

- :mod:`spoutlab.piv`   synthetic PIV pairs, the multi-pass analysis, exchange formats
- :mod:`spoutlab.pept`  synthetic LoRs, the Birmingham method, tracks and velocities
- :mod:`spoutlab.ect`   sensors, sensitivity, phantoms, reconstruction
- :mod:`spoutlab.dia`   DIA normalisation, conversion and its fit
- :mod:`spoutlab.runs`  running a case, reading a run's report and truth
- :mod:`spoutlab.score` the metrics spoutlab computes, on your own results

The five lines that validate an algorithm against the truth::

    import spoutlab as sl
    pair = sl.piv.synth(width=512, height=256, dx=2.3, dy=-1.1)
    x, y, u, v = my_piv(pair.a, pair.b)                 # your algorithm
    print(sl.score.piv((x, y, u, v), pair.truth)["rms_total"])   # px
"""

from . import dia, ect, pept, piv, runs, score
from ._native import __version__
from .runs import Run, run

__all__ = ["Run", "__version__", "dia", "ect", "pept", "piv", "run", "runs", "score"]
