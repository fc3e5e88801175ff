"""Studies that write data: the paper's section 5 (:mod:`.paper`), the analysis of a run
(W, H_o, :mod:`.analysis`), the comparison of section 5.4 (:mod:`.comparison`), parameter
sweeps (:mod:`.sweeps`) and gain tuning (:mod:`.tuning`). Figures are drawn by
:mod:`isstrack_pin.plots` from what these return.

Layer: above ``simulation``; below ``plots``.
"""
