"""The momentum geometry of section 3 at a configuration q: T = M^{-1/2} (8), T⁻¹, ∂T⁻¹/∂q
and A, S, S̄ (14)-(16), from one eigendecomposition of M (:mod:`.momentum`); the small
batched linear algebra it uses (:mod:`.linalg`); the first-order prediction of the geometry
over a hold period for the sampled loop (:mod:`.prediction`).

Layer: above ``models`` (it reads M(q), ∂M/∂q from a :class:`~isstrack_pin.models.base.RobotModel`)
and ``kernels``; below ``control``.
"""
