"""Perfect tracking control (PTC): 000's feedforward, the multirate stable inverse of P_n.

000 section 2.2 (after its reference (1), Fujimoto, Hori and Kawamura, perfect tracking control
based on multirate feedforward control): the nominal plant P_n (:class:`~hil.control.
rigid_body.RigidBody`, order n = 2) is discretized with a zero-order hold at the control
period T_u = h; the reference state r = (x_ref, v_ref) is taken every T_r = n T_u (000: 1 ms,
with T_u = 0.5 ms), and the n inputs of each T_r are the ones that bring the nominal state
exactly onto the next reference state:

    s_(i+1) = A^n s_i + [A^(n-1) B, ..., A B, B] (u_1, ..., u_n)
    (u_1, ..., u_n) = [A^(n-1) B, ..., B]^-1 (r((i + 1) T_r) - A^n s_i)

(the matrix is invertible for a controllable plant and n = its order). s is the state of the
nominal model driven by these inputs, so at every T_r it equals the reference state (to the
rounding of the arithmetic), between them it follows the nominal plant. The feedback then acts
on the difference between that model trajectory and the measurement (000 Fig. 5), not on the
raw reference: on the nominal plant the feedback has nothing to do.
"""

from __future__ import annotations

import numpy as np

from hil.control.lti import check_sample_time
from hil.control.rigid_body import RigidBody
from hil.reference.base import Reference
from kernel.errors import ConfigError
from kernel.params import check_integer

_OWNER = "PerfectTracking"
ORDER = 2
"""The order of the rigid-body plant, and so the number of inputs per reference period."""


class PerfectTracking:
    """PTC feedforward [N] of ``reference`` for ``plant`` at the control period ``h`` [s], the
    reference taken every ``ratio`` control periods (000: 2)."""

    __slots__ = ("_a", "_b", "_inputs", "_k", "_n_inverse", "_state", "h", "plant", "ratio",
                 "reference")  # fmt: skip

    def __init__(
        self, reference: Reference, plant: RigidBody, h: float, ratio: int = ORDER
    ) -> None:
        self.h = check_sample_time(_OWNER, h)
        self.ratio = check_integer(_OWNER, "ratio", ratio, at_least=ORDER)
        if self.ratio != ORDER:
            raise ConfigError(
                _OWNER, "ratio", f"{ORDER} (the plant's order: n inputs for n states), got {ratio}"
            )
        self.reference = reference
        self.plant = plant
        a, b = plant.zoh(self.h)
        self._a = np.array(a)
        self._b = np.array(b)
        self._n_inverse = np.linalg.inv(np.column_stack([self._a @ self._b, self._b]))
        self._state = np.zeros(2)
        self._inputs = np.zeros(2)
        self._k = 0
        self.reset()

    def reset(self) -> None:
        """Back to the start: the model at the reference's initial state."""
        start = self.reference.sample(0.0)
        self._state = np.array([start.position, start.velocity])
        self._inputs = np.zeros(self.ratio)
        self._k = 0

    @property
    def model_position(self) -> float:
        """The nominal model's position [m] at the present control step (before its input)."""
        return float(self._state[0])

    @property
    def model_velocity(self) -> float:
        """The nominal model's velocity [m/s] at the present control step."""
        return float(self._state[1])

    def step(self) -> tuple[float, float, float]:
        """This control step's feedforward force [N] and the model's position [m] and
        velocity [m/s] it starts from; the model then advances by one step."""
        k, n = self._k, self.ratio
        if k % n == 0:
            target = self.reference.sample((k + n) * self.h)
            wanted = np.array([target.position, target.velocity])
            a_n = self._a @ self._a
            self._inputs = self._n_inverse @ (wanted - a_n @ self._state)
        u = float(self._inputs[k % n])
        position, velocity = float(self._state[0]), float(self._state[1])
        self._state = self._a @ self._state + self._b * u
        self._k = k + 1
        return u, position, velocity
