"""The project's own parametric sit-to-stand with trunk flexion, balanced on the plant's feet.

The cycle is generated at a motion-capture-like rate over a natural duration, then goes
through the same processing as a recording (:mod:`sts_repro.reference.processing`). It
has four columns: hip, knee, ankle and the trunk (the plant's lumbar flexion, the
trunk relative to the pelvis). Its shape follows published sit-to-stand kinematics
(docs/reproduction-notes.md give the source of every default): the trunk and the
hips flex while the thighs are on the seat, the lumbar spine taking a fixed share of
the hip's flexion; at seat-off the hip, knee and lumbar spine start to extend together
to upright, and the ankle keeps the balance (the paper, Sec. 2.2: the ankle "provides a
minor but important angular change to maintain balance"). With events at fractions
``s`` of the cycle and the minimum-jerk blend ``m(x) = 10 x^3 - 15 x^4 + 6 x^5``:

1. Seated, ``s < s_flex``: the seated posture ``(h_0, k_0, a_0, l_0)``.
2. Flexion, ``s_flex <= s < s_so``: the hips stay on the seat, so the knee and ankle
   stay at ``k_0``, ``a_0`` (with the feet and the hips fixed the leg has no freedom)
   while the hip flexes from ``h_0`` to ``h_so`` along ``m`` and the lumbar spine with
   it, ``l = l_0 + r (h - h_0)`` (``r = lumbar_per_hip``). ``h_so`` puts the
   whole-body centre of mass ``delta`` (``com_margin_m``) in front of the heel:
   ``x(h_so, k_0, a_0, l_so) = x_so`` with

   .. math:: x_{so} = \\operatorname{softmin}_\\rho(x_{heel} + \\delta,\\, x_{reach}),
             \\qquad \\operatorname{softmin}_\\rho(a, b) = -\\rho \\log(e^{-a/\\rho} +
             e^{-b/\\rho})

   where ``x_reach`` is the most forward centre of mass flexion on the seat allows
   (hip at ``hip_max_deg``, or where the pelvis or the trunk leans 90 deg forward), so
   that a seated posture whose feet are too far forward still gives a cycle (see
   :func:`seat_off_requirement` and ``SyntheticCycle.com_behind_heel_m``).
3. Rise, ``s_so <= s <= s_end``: the hip, knee and lumbar spine go to the final
   posture along ``m((s - s_so) / (s_end - s_so))``; the ankle is solved, sample by
   sample (``scipy.optimize.brentq`` on the plant's forward kinematics), so that the
   centre of mass moves from ``x_so`` to the final posture's ``x_f`` along the same
   blend. At seat-off this is the seated ankle, and since every prescribed angle and
   the centre-of-mass path start and end with zero velocity and acceleration, the
   ankle is C2 there.
4. Final stand, ``s > s_end``: the final posture ``(h_f, k_f, a_f, l_f)``.

From seat-off on the centre of mass stays between ``x_so`` and ``x_f``: over the feet
whenever the seated posture lets flexion on the seat reach ``x_heel + delta``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.trajectory import REFERENCE_JOINTS


def min_jerk(x: np.ndarray | float) -> np.ndarray:
    """Minimum-jerk blend ``10 x^3 - 15 x^4 + 6 x^5`` of ``x`` clipped to [0, 1]."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2)


def softmin(a: np.ndarray | float, b: np.ndarray | float, rho: float) -> np.ndarray:
    """Smooth minimum ``-rho log(exp(-a/rho) + exp(-b/rho))`` (below ``min(a, b)``)."""
    return -rho * np.logaddexp(-np.asarray(a) / rho, -np.asarray(b) / rho)


@dataclass(frozen=True)
class SyntheticSettings:
    """The ``reference.synthetic`` config node (angles in degrees, times as cycle fractions).

    ``seated_deg`` and ``final_deg`` are ``(hip, knee, ankle, trunk)``.
    """

    raw_rate_hz: float
    raw_duration_s: float
    seated_deg: tuple[float, float, float, float]
    final_deg: tuple[float, float, float, float]
    lumbar_per_hip: float
    trunk_flexion_start: float
    seat_off: float
    rise_end: float
    com_margin_m: float
    hip_max_deg: float
    hip_min_deg: float
    ankle_range_deg: tuple[float, float]
    softness_m: float
    seat_off_arms_deg: tuple[float, float] = (0.0, 0.0)  # shoulder, elbow flexion

    @classmethod
    def from_config(cls, cfg: Mapping) -> SyntheticSettings:
        timing, balance = cfg["timing"], cfg["balance"]
        postures = {}
        for key in ("seated_deg", "final_deg"):
            missing = [j for j in REFERENCE_JOINTS if j not in cfg[key]]
            if missing:
                raise ReferenceDataError(f"reference.synthetic.{key}: missing {missing[0]!r}")
            postures[key] = tuple(float(cfg[key][j]) for j in REFERENCE_JOINTS)
        out = cls(
            raw_rate_hz=float(cfg["raw_rate_hz"]),
            raw_duration_s=float(cfg["raw_duration_s"]),
            seated_deg=postures["seated_deg"],
            final_deg=postures["final_deg"],
            lumbar_per_hip=float(cfg["lumbar_per_hip"]),
            trunk_flexion_start=float(timing["trunk_flexion_start"]),
            seat_off=float(timing["seat_off"]),
            rise_end=float(timing["rise_end"]),
            com_margin_m=float(balance["com_margin_m"]),
            hip_max_deg=float(balance["hip_max_deg"]),
            hip_min_deg=float(balance["hip_min_deg"]),
            ankle_range_deg=_low_high(balance["ankle_range_deg"], "balance.ankle_range_deg"),
            softness_m=float(balance["softness_m"]),
            seat_off_arms_deg=(
                float(cfg["seat_off_arms_deg"]["shoulder"]),
                float(cfg["seat_off_arms_deg"]["elbow"]),
            ),
        )
        out.check()
        return out

    def check(self) -> None:
        times = (self.trunk_flexion_start, self.seat_off, self.rise_end)
        if not (0.0 < times[0] < times[1] < times[2] < 1.0):
            raise ReferenceDataError(
                "reference.synthetic.timing: need 0 < trunk_flexion_start < seat_off < "
                f"rise_end < 1, got {times}"
            )
        if not self.raw_rate_hz > 0 or not self.raw_duration_s > 0:
            raise ReferenceDataError("reference.synthetic: raw_rate_hz and raw_duration_s > 0")
        if not self.softness_m > 0:
            raise ReferenceDataError("reference.synthetic.balance.softness_m must be positive")
        if not self.hip_min_deg < self.hip_max_deg:
            raise ReferenceDataError("reference.synthetic.balance: hip_min_deg >= hip_max_deg")
        low, high = self.ankle_range_deg
        if not low < high:
            raise ReferenceDataError(
                "reference.synthetic.balance.ankle_range_deg must be [low, high] with low < high"
            )
        if not self.lumbar_per_hip >= 0:
            raise ReferenceDataError("reference.synthetic.lumbar_per_hip must be >= 0")


def _low_high(values, key: str) -> tuple[float, float]:
    if len(values) != 2:
        raise ReferenceDataError(f"reference.synthetic.{key} must be [low, high]")
    return float(values[0]), float(values[1])


@dataclass(frozen=True)
class TrunkLaw:
    """Lumbar flexion as an affine function of the hip: ``offset + slope * hip`` (deg)."""

    offset_deg: float
    slope: float = 0.0

    def at(self, hip_deg: float) -> float:
        return self.offset_deg + self.slope * hip_deg


class BalanceModel:
    """Centre of mass of the plant in a symmetric posture (wraps ``SitToStandPhysics``)."""

    def __init__(self, physics) -> None:
        self.physics = physics
        self.heel_x, self.toe_x = (float(v) for v in physics.support_x_range())

    def com_x(
        self,
        hip_deg: float,
        knee_deg: float,
        ankle_deg: float,
        trunk_deg: float,
        arms_deg: tuple[float, float] = (0.0, 0.0),
    ) -> float:
        """World x of the whole-body centre of mass, m, both arms at ``arms_deg`` =
        (shoulder, elbow) flexion."""
        self.physics.set_posture(
            np.deg2rad([hip_deg, knee_deg, ankle_deg]),
            np.deg2rad(trunk_deg),
            tuple(np.deg2rad(arms_deg)),
        )
        return float(self.physics.center_of_mass()[0])

    def hip_reach_deg(
        self, knee_deg: float, ankle_deg: float, trunk: TrunkLaw, hip_max_deg: float
    ) -> float:
        """Hip angle of the most forward centre of mass: the limit, or 90 deg of lean.

        With the shank at ``ankle`` from vertical and the knee at ``knee``, the pelvis
        leans ``hip + ankle - knee`` forward of vertical and the trunk above it that plus
        the lumbar flexion; while both lean less than 90 deg, more hip flexion carries
        both forward, so the centre of mass is monotone in the hip below this angle.
        """
        pelvis_level = 90.0 + knee_deg - ankle_deg
        trunk_level = (90.0 + knee_deg - ankle_deg - trunk.offset_deg) / (1.0 + trunk.slope)
        return min(hip_max_deg, pelvis_level, trunk_level)

    def solve_hip_deg(
        self,
        target_x: float,
        knee_deg: float,
        ankle_deg: float,
        trunk: TrunkLaw,
        lo_deg: float,
        hi_deg: float,
        arms_deg: tuple[float, float] = (0.0, 0.0),
    ) -> float:
        """Hip angle in ``[lo_deg, hi_deg]`` putting the centre of mass at ``target_x``."""

        def gap(h: float) -> float:
            return self.com_x(h, knee_deg, ankle_deg, trunk.at(h), arms_deg) - target_x

        g_lo, g_hi = gap(lo_deg), gap(hi_deg)
        if g_lo > 0 or g_hi < 0:
            raise ReferenceDataError(
                f"reference.synthetic: no hip angle in [{lo_deg:g}, {hi_deg:g}] deg puts the "
                f"centre of mass at x={target_x:.3f} m (knee {knee_deg:.1f}, ankle "
                f"{ankle_deg:.1f} deg)"
            )
        return float(brentq(gap, lo_deg, hi_deg, xtol=1e-9))

    def solve_ankle_deg(
        self,
        target_x: float,
        hip_deg: float,
        knee_deg: float,
        trunk_deg: float,
        lo_deg: float,
        hi_deg: float,
        arms_deg: tuple[float, float] = (0.0, 0.0),
    ) -> float:
        """Ankle angle in ``[lo_deg, hi_deg]`` putting the centre of mass at ``target_x``.

        Dorsiflexion tips everything above the ankle forward, so the centre of mass is
        monotone in the ankle while it stays above it.
        """

        def gap(a: float) -> float:
            return self.com_x(hip_deg, knee_deg, a, trunk_deg, arms_deg) - target_x

        if gap(lo_deg) > 0 or gap(hi_deg) < 0:
            raise ReferenceDataError(
                f"reference.synthetic: no ankle angle in [{lo_deg:g}, {hi_deg:g}] deg puts the "
                f"centre of mass at x={target_x:.3f} m (hip {hip_deg:.1f}, knee {knee_deg:.1f}, "
                f"trunk {trunk_deg:.1f} deg)"
            )
        return float(brentq(gap, lo_deg, hi_deg, xtol=1e-9))


@dataclass(frozen=True)
class SeatOffRequirement:
    """What balance at seat-off asks of the seated posture (see :func:`seat_off_requirement`)."""

    heel_x_m: float
    target_x_m: float  # heel + margin
    reach_x_m: float  # most forward COM by trunk and hip flexion on the seat
    hip_needed_deg: float | None  # hip angle putting the COM at target_x; None if out of range
    trunk_needed_deg: float | None  # the lumbar flexion that comes with it


def _flexion_trunk(s: SyntheticSettings) -> TrunkLaw:
    """The lumbar flexion while the thighs are on the seat: ``l_0 + r (h - h_0)``."""
    h0, _, _, l0 = s.seated_deg[:4]
    return TrunkLaw(l0 - s.lumbar_per_hip * h0, s.lumbar_per_hip)


def seat_off_requirement(balance: BalanceModel, s: SyntheticSettings) -> SeatOffRequirement:
    """Can trunk and hip flexion on the seat bring the centre of mass over the heel?

    With the hips on the seat and the feet on the ground, the knee and ankle are held at
    their seated angles, so only the hip and, with it, the lumbar spine move the centre
    of mass forward, the arms at their seat-off angles (``seat_off_arms_deg``).
    """
    _, k0, a0, _ = s.seated_deg[:4]
    trunk = _flexion_trunk(s)
    target = balance.heel_x + s.com_margin_m
    arms = s.seat_off_arms_deg
    hi = balance.hip_reach_deg(k0, a0, trunk, s.hip_max_deg)
    reach = balance.com_x(hi, k0, a0, trunk.at(hi), arms)
    needed = trunk_needed = None
    if reach >= target:
        needed = balance.solve_hip_deg(target, k0, a0, trunk, s.hip_min_deg, hi, arms)
        trunk_needed = trunk.at(needed)
    return SeatOffRequirement(balance.heel_x, target, reach, needed, trunk_needed)


@dataclass(frozen=True)
class SyntheticCycle:
    """The generated cycle at the raw rate, before the paper's processing."""

    t: np.ndarray  # (M,) s
    q: np.ndarray  # (M, 6) rad, columns REFERENCE_JOINTS
    seat_off_s: float
    com_target_x: np.ndarray  # (M,) m, the centre-of-mass target (nan before seat-off)
    requirement: SeatOffRequirement

    @property
    def com_behind_heel_m(self) -> float:
        """How far the targeted centre of mass falls behind the heel after seat-off, m."""
        after = self.com_target_x[np.isfinite(self.com_target_x)]
        return float(max(0.0, self.requirement.heel_x_m - after.min()))


def synthetic_cycle(s: SyntheticSettings, balance: BalanceModel) -> SyntheticCycle:
    """Generate the cycle of the module docstring at ``s.raw_rate_hz``."""
    n = int(round(s.raw_duration_s * s.raw_rate_hz)) + 1
    t = np.linspace(0.0, s.raw_duration_s, n)
    frac = t / s.raw_duration_s
    h0, k0, a0 = s.seated_deg[:3]
    hf, kf, af, lf = s.final_deg[:4]
    # The arms (shoulder, elbow flexion): seated, swung to seat_off_arms_deg along the
    # hip's blend on the seat, then to the final angles along the rise's.
    arms0, arms_final = np.array(s.seated_deg[4:6]), np.array(s.final_deg[4:6])
    arms_so = np.array(s.seat_off_arms_deg)
    x_final = balance.com_x(hf, kf, af, lf, tuple(s.final_deg[4:6]))
    if not balance.heel_x < x_final < balance.toe_x:
        raise ReferenceDataError(
            f"reference.synthetic.final_deg: the final posture's centre of mass x={x_final:.3f} m "
            f"is outside the feet [{balance.heel_x:.3f}, {balance.toe_x:.3f}] m"
        )

    requirement = seat_off_requirement(balance, s)
    flexion = _flexion_trunk(s)
    hi0 = balance.hip_reach_deg(k0, a0, flexion, s.hip_max_deg)
    x_reach = balance.com_x(hi0, k0, a0, flexion.at(hi0), s.seat_off_arms_deg)
    x_so = float(softmin(requirement.target_x_m, x_reach, s.softness_m))
    h_so = balance.solve_hip_deg(x_so, k0, a0, flexion, s.hip_min_deg, hi0, s.seat_off_arms_deg)
    l_so = flexion.at(h_so)

    on_seat = frac < s.seat_off
    to_seat_off = min_jerk((frac - s.trunk_flexion_start) / (s.seat_off - s.trunk_flexion_start))
    rise = min_jerk((frac - s.seat_off) / (s.rise_end - s.seat_off))
    hip = np.where(on_seat, h0 + (h_so - h0) * to_seat_off, h_so + (hf - h_so) * rise)
    lumbar = np.where(on_seat, flexion.at(hip), l_so + (lf - l_so) * rise)
    knee = k0 + (kf - k0) * rise
    ankle = np.full(n, a0)
    arms = np.where(
        on_seat[:, None],
        arms0 + (arms_so - arms0) * to_seat_off[:, None],
        arms_so + (arms_final - arms_so) * rise[:, None],
    )
    target = np.where(on_seat, np.nan, x_so + (x_final - x_so) * rise)
    lo, hi = s.ankle_range_deg
    for i in np.nonzero(~on_seat)[0]:
        ankle[i] = balance.solve_ankle_deg(
            target[i], hip[i], knee[i], lumbar[i], lo, hi, tuple(arms[i])
        )

    q = np.deg2rad(np.column_stack([hip, knee, ankle, lumbar, arms]))
    return SyntheticCycle(t, q, float(s.seat_off * s.raw_duration_s), target, requirement)
