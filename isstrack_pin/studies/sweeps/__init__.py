"""Parameter sweeps: the design of the points (:mod:`.design`), one scenario per point
(:mod:`.scenario`), running them with resume (:mod:`.run`) and their CSV store
(:mod:`.store`)."""
