"""Closed-loop simulation: continuous time with the observer's jumps (:mod:`.continuous`,
:mod:`.hybrid_integration`), the fixed-step loop for the non-smooth baselines
(:mod:`.fixed_step`), the sampled-data loop with zero-order hold and an encoder
(:mod:`.sample_and_hold`, :mod:`.encoder`, :mod:`.noise`), the setup they share
(:mod:`.setup`), the recorded outputs (:mod:`.recording`, :mod:`.result`) and the
integrator's stiffness estimate (:mod:`.solver_stiffness`).

The plant's velocity and momentum exist here and in the analysis only; the controller sees
(t, q). Layer: above ``plants`` and ``control``; below ``studies``.
"""
