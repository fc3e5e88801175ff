"""Figures (matplotlib, the ``plots`` extra): the paper's Figures 2-6 from a run
(:mod:`.figures`), Figure 7 from a comparison (:mod:`.comparison`) and the tuning map
(:mod:`.tuning`).

Layer: above ``studies``; below ``visualization`` and ``cli``.
"""
