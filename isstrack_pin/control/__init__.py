"""Controllers whose inputs are t and the measured q only: the interface
(:mod:`.interface`), the paper's hybrid momentum observer (:mod:`.observer`, (19)-(20)),
its tracking law (:mod:`.law`, (29), (32), (33), (39)), the gains (:mod:`.gains`), the ISS
tracking controller that joins them (:mod:`.iss_controller`), its sampled-data step
(:mod:`.sampled_step`), the solver-stiffness check (:mod:`.stiffness`), torque limits, the
feed-forward (57), the baselines of section 5.4 (:mod:`.baselines`) and the registry the CLI
and the studies read (:mod:`.registry`).

Layer: above ``trajectories``, ``geometry``, ``models``, ``kernels``; below ``plants``.
"""
