"""The LPV-MPC attitude loop of the paper's section 3.2 as a small package, each module one job.

* :mod:`~radarfly.control.mpc.config`: :class:`MPCConfig` (validated when built), its presets, ``from_dict``;
* :mod:`~radarfly.control.mpc.model`: the LPV model ``A(sigma)``, ``B(sigma)`` of eqs. (14)-(17), the motor
  set of the moments; :mod:`~radarfly.control.mpc.discretise`: its ZOH / Euler discretisation;
* :mod:`~radarfly.control.mpc.spec`: the readable plain-numpy condensed QP of eqs. (18)-(20) and the one
  definition of the cost (19);
* :mod:`~radarfly.control.mpc.qp`: :class:`QPData`, the QP both build;
* :mod:`~radarfly.control.mpc.fast`: :class:`~radarfly.control.mpc.fast.FastQP`, the fast per-step assembly
  of the same QP in preallocated buffers (tested equal to the spec to 1e-12);
* :mod:`~radarfly.control.mpc.controller`: :class:`AttitudeMPC` (which owns a ``FastQP``), DAQP, the
  fallback and the one public :meth:`AttitudeMPC.step`.

See ``docs/attitude_mpc.md``.
"""

from __future__ import annotations

from radarfly.control.mpc.config import MPCConfig
from radarfly.control.mpc.controller import AttitudeMPC
from radarfly.control.mpc.qp import QPData

__all__ = ["AttitudeMPC", "MPCConfig", "QPData"]
