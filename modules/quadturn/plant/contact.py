"""Contact model: how the paper's ground (k = 2000 kN/m, c = 1.0 kN·s/m, friction 0.6/0.9) maps onto DART.

DART solves rigid contacts as an LCP (boxed, Dantzig with PGS fallback); there is no spring-damper ground for rigid
bodies. What it offers, and what we set:

* **Friction.** One Coulomb coefficient per ShapeNode; a contact uses the smaller of the two. The LCP bounds each
  tangent row by mu times a normal force and has no separate static coefficient. DART's Dantzig solver takes that
  normal from the step's frictionless solve, so a foot on a compliant leg, which its own friction presses into the
  ground, slides below mu times its final f_n (the robot on its PD legs at 0.42 for 0.6); the default
  ``terrain.contact_solver: nsgs`` bounds by the current normal and slides at mu, cold-started every step so that a
  step depends on the plant's state alone (docs/background/fidelity.md, Friction and the contact solver). By default
  the terrain has the paper's pair, ``friction`` 0.6 (dynamic) and ``friction_static`` 0.9, and the robot's shapes
  :data:`ROBOT_FRICTION`: the terrain's shapes hold the static value, the trunk's the dynamic one, and each foot's
  the one its slip speed chose for the next step
  (:data:`STICK_SPEED`; docs/background/fidelity.md, Static and dynamic friction), so that DART's ``min`` gives each
  foot contact its coefficient.
* **Stiffness and damping.** DART corrects penetration with an error-reduction velocity
  ``ERP * depth / h`` (capped at a maximum velocity) and regularises the LCP diagonal with a *relative* CFM
  (A_ii (1 + cfm)), not ODE's absolute compliance, so a spring constant cannot be reproduced exactly. We use ODE's
  mapping for the error reduction, ``ERP = h k / (h k + c)`` (0.9995 at h = 1 ms), i.e. penetration is removed
  within about one step, as a 2 MN/m spring would hold a 60 N foot load at 30 µm, and keep DART's default relative
  CFM 1e-5 (numerical regularisation only). The paper's ground is so stiff (contact natural frequency
  sqrt(k/m_foot-load) ~ 90 Hz, static deflection ~30 µm) that treating it as rigid is a small error; penetration
  measured in the tests is the check.

DART exposes these parameters only as *static* members of ``dart::constraint::ContactConstraint`` and dartpy 6.20 does
not bind them, so :func:`set_contact_parameters` calls the exported C++ symbols through ctypes. They are
process-wide: every DART world in the process shares them (each :class:`~quadturn.plant.Plant` sets them again at
construction and before each step if another plant changed them).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import dartpy

GROUND_STIFFNESS = 2.0e6
"""Paper §V: ground spring coefficient (N/m)."""
GROUND_DAMPING = 1.0e3
"""Paper §V: ground damping coefficient (N·s/m)."""
FRICTION_DYNAMIC = 0.6
FRICTION_STATIC = 0.9
STICK_SPEED = 5.0e-3
"""Static/dynamic friction (``terrain.friction_static``): a foot whose contact point (without a contact: its
sphere's lowest point) slid slower than this (m/s, tangential) at the end of a step sticks, and its next step's
contacts use the static coefficient. At 1 mm/s the NSGS solver's residual motion of a rigid robot standing on four
feet (2 mm/s at its 1e-6 tolerance, a foot unloaded in turn) switched a foot to dynamic and the robot slid on a
40.5° slope it holds at 5 mm/s (creeping 0.3 mm in 1 s)."""
NSGS_TOLERANCE = 1.0e-6
"""The NSGS contact solver (``terrain.contact_solver``, the default): its stopping tolerance, a tenth of DART's
1e-5, at which the rigid-legged robot on a 29.5° slope (below atan 0.6) creeps 4 mm/s; at 1e-6 it holds (1 µm/s),
37 sweeps a step (DART's cap: 100)."""
ROBOT_FRICTION = 1.0
"""Coefficient on the robot's collision shapes (>= the terrain's, so the terrain's value governs)."""

_LIB = ctypes.CDLL(dartpy.__file__)
_PREFIX = "_ZN4dart10constraint17ContactConstraint"


def _fn(name: str, setter: bool):
    sym = f"{_PREFIX}{len(name)}{name}E{'d' if setter else 'v'}"
    f = getattr(_LIB, sym)
    if setter:
        f.argtypes = [ctypes.c_double]
        f.restype = None
    else:
        f.argtypes = []
        f.restype = ctypes.c_double
    return f


_SET = {k: _fn("set" + k, True) for k in ("ErrorReductionParameter", "ConstraintForceMixing",
                                          "MaxErrorReductionVelocity", "ErrorAllowance")}
_GET = {k: _fn("get" + k, False) for k in _SET}


@dataclass(frozen=True)
class ContactParameters:
    """DART's global contact-constraint parameters."""

    erp: float
    """Error reduction parameter (fraction of the penetration removed per step), in [0, 1]."""
    cfm: float
    """Relative constraint force mixing (LCP diagonal scaled by 1 + cfm)."""
    max_erv: float
    """Cap on the error-reduction velocity (m/s)."""
    allowance: float
    """Penetration tolerated without correction (m)."""

    @classmethod
    def from_spring_damper(cls, k: float = GROUND_STIFFNESS, c: float = GROUND_DAMPING, h: float = 0.001,
                           cfm: float = 1e-5, max_erv: float = 0.1, allowance: float = 0.0) -> ContactParameters:
        """ERP from a spring-damper ground by ODE's mapping ``h k / (h k + c)``; other values DART's defaults."""
        if k <= 0 or c < 0 or h <= 0:
            raise ValueError(f"contact: need k > 0, c >= 0, h > 0 (got k={k}, c={c}, h={h})")
        return cls(erp=h * k / (h * k + c), cfm=cfm, max_erv=max_erv, allowance=allowance)


_active: ContactParameters | None = None


def set_contact_parameters(p: ContactParameters) -> None:
    """Set DART's process-wide contact-constraint parameters."""
    global _active
    _SET["ErrorReductionParameter"](p.erp)
    _SET["ConstraintForceMixing"](p.cfm)
    _SET["MaxErrorReductionVelocity"](p.max_erv)
    _SET["ErrorAllowance"](p.allowance)
    _active = p


def active_parameters() -> ContactParameters | None:
    """The parameters last set through :func:`set_contact_parameters` (None before the first call)."""
    return _active


def get_contact_parameters() -> ContactParameters:
    """Read DART's process-wide contact-constraint parameters."""
    return ContactParameters(erp=_GET["ErrorReductionParameter"](), cfm=_GET["ConstraintForceMixing"](),
                             max_erv=_GET["MaxErrorReductionVelocity"](), allowance=_GET["ErrorAllowance"]())
