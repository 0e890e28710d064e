r"""RBF model-free adaptive backstepping control (the paper's Sec. 3.1-3.3).

Each joint is described by the second-order ultra-local model

.. math:: \ddot q = F(t) + a\,\tau

whose lumped unknown ``F`` is estimated by a fixed-centre Gaussian RBF network with
``sigma``-modification leakage:

.. math::

    x = [q, \dot q, q_d, \dot q_d], \qquad
    h_r(x) = \exp\!\Big(-\frac{\|x - C_r\|^2}{2\sigma^2}\Big), \qquad
    \hat F = \hat W^\top h(x), \qquad
    \dot{\hat W} = \lambda_A\, e_2\, h(x) - \eta\, \hat W

and a backstepping law with a robust term and saturation:

.. math::

    e_1 = q - q_d, \quad \beta = \dot q_d - k_1 e_1, \quad e_2 = \dot q - \beta

    \tau_{eq} = \frac{1}{a}\big[\ddot q_d - \hat F - k_1 \dot e_1 - e_1 - k_2 e_2\big],
    \qquad
    \tau_r = -\frac{1}{a} K_r \|h(x)\|^2 e_2, \qquad
    \tau = \mathrm{sat}(\tau_{eq} + \tau_r)

One network and one set of states per joint and side; the gains are per joint type.

**Sign of the k1 term.** ``de2 = F + a tau - dbeta`` with ``dbeta = qdd_d - k1 de1``,
so cancelling ``dbeta`` takes ``- k1 de1`` in ``tau_eq``; the paper prints ``+ k1 de1``.
Written out with ``e2 = de1 + k1 e1``,

.. math::

    a\,\tau_{eq} = \ddot q_d - \hat F - (1 + k_1 k_2)\, e_1 - (k_2 \pm k_1)\, \dot e_1

with ``+`` for the derived and ``-`` for the printed sign: printed, the rate feedback is
``k2 - k1``, negative for the hip and knee gains of Tables 5 and 6, and the loop
diverges unless ``K_r ||h||^2`` (extra rate feedback wherever the network is active)
makes up the difference. ``printed_sign=True`` selects the printed law.

**Units.** ``e1``, ``e2``, ``F`` and ``qdd_d`` are in ``error_unit`` (degrees by default:
the paper does not say in which unit its gains act, and in radians they cannot hold the
body; see docs/reproduction-notes.md, "Units of the gains"); ``tau`` is in Nm, so ``a`` is in
``error_unit``/s^2 per Nm. Every term of ``a tau`` is linear in the unit, so degrees are
the radian law with ``a`` divided by 180/pi: the loop gains are 57 times stiffer. The RBF
inputs are in ``rbf_input_unit`` (default: the error unit, the same signals as the
errors); :func:`rest_centres` says what the unit does to the network. The weight law is
integrated by forward Euler at ``dt_s`` after the tick's torque is computed.

**Gain scaling (TD3).** :meth:`RBFMFAC.set_gain_scale` multiplies ``k1, k2, K_r`` per joint
type by factors in ``[0.5, 1.5]`` (Sec. 3.4) until changed; :meth:`RBFMFAC.reset`
restores the constant scale ``gain_scale`` (config ``controller.gain_scale``: 1 unless
set, e.g. 1.5 everywhere for the ablation's ``rbf_mfac_max``, or the tune stage's best
constant scales for ``rbf_mfac_tuned``, :func:`gain_scale_from_config`).

**A network active along the motion (beyond the paper).** With ``rbf.along_reference``
the centres, the input normalisation and the width come from the reference the
controller will track (:meth:`RBFMFAC.place_centres_along`, :func:`reference_centres`).
Per joint, with the reference's angle ``q_d(t)`` and velocity ``\dot q_d(t)``, each input
is divided by the reference's range of its signal,

.. math::

    s = [R_q, R_{\dot q}, R_q, R_{\dot q}], \qquad
    R_q = \max_t q_d - \min_t q_d, \quad R_{\dot q} = \max_t \dot q_d - \min_t \dot q_d,
    \qquad z = x \oslash s

so that every input spans about one unit over the rise. Perfect tracking puts the inputs
on the path ``z_d(t) = [q_d, \dot q_d, q_d, \dot q_d] \oslash s``; the five centres
``C_r`` are the points of that path at equal arc length (``r = 0 .. 4`` at arc fractions
``r / 4``: the first at the seated, the last at the final standing sample), and the width
makes neighbouring neurons overlap:

.. math::

    \sigma = w \cdot \frac{1}{4} \sum_{r=0}^{3} \| z(C_{r+1}) - z(C_r) \|, \qquad
    h_r(x) = \exp\!\Big(-\frac{\|(x - C_r) \oslash s\|^2}{2\sigma^2}\Big)

with ``w`` = ``rbf.width`` (a multiple of the mean spacing, unitless). Midway between
two neighbours a distance ``sigma`` apart each answers ``exp(-1/8) = 0.88``, so
``||h||^2 > 1`` everywhere on the path (the rest-centred default answers below 1e-50 at
the hip while the body rises).

**The estimate at work.** :meth:`RBFMFAC.record_estimate` keeps, per tick, ``F-hat`` (in
``error_unit``/s^2) and ``||h||^2`` of both legs for the rollout's record.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numba
import numpy as np

from sts_repro.controllers import (
    ControllerConfigError,
    error_unit_scale,
    keyframe_posture,
    per_joint,
    positive_scalar,
)
from sts_repro.controllers.schedule import GAIN_SCALE_RANGE
from sts_repro.joints import JOINTS

N_NEURONS = 5
N_INPUTS = 4
CENTRE_KEYFRAMES: tuple[str, str] = ("standing", "seated")
"""The plant keyframes the default centres span."""


def rest_centres(physics: Any) -> np.ndarray:
    """Default ``(3, 5, 4)`` centres, rad: at rest, evenly from standing to seated.

    ``C_r = [p_r, 0, p_r, 0]`` with ``p_r`` evenly spaced from the plant's ``standing`` to
    its ``seated`` keyframe angle of each joint type.

    The paper gives no centres. Tracking keeps ``q`` close to ``q_d``, so the network's
    inputs live near ``{[p, v, p, v]}``, and the body rests (``v = 0``) at the two ends of
    the rise. Five centres evenly along that line put one on each rest posture, where
    the network has time to learn the static load, and three between them. Taking the
    ends from the plant's keyframes keeps the centres on the rise when the subject or
    the seated posture changes. How much the network sees depends on the input unit:
    with the paper's width 2.236 in degrees a neuron answers only within a few degrees
    (and deg/s) of its centre, so the estimator is active at rest and nearly silent
    while the body moves; in radians the five overlap and act as one smooth regressor
    over the whole motion.
    """
    ends = [keyframe_posture(physics, name, "rbf.centres_deg") for name in CENTRE_KEYFRAMES]
    p = np.linspace(ends[0], ends[1], N_NEURONS).T  # (3 joints, 5)
    centres = np.zeros((len(JOINTS), N_NEURONS, N_INPUTS))
    centres[:, :, 0] = p
    centres[:, :, 2] = p
    return centres


_GAIN_KEYS = ("a", "k1", "k2", "k_r", "lambda_a", "eta")
_SCALED_GAINS = ("k1", "k2", "k_r")


def reference_centres(
    q_ref: np.ndarray, qd_ref: np.ndarray, width_factor: float = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Centres, input scales and widths of the network active along the reference.

    Parameters
    ----------
    q_ref, qd_ref : (N, 3) the reference's angles (rad) and velocities (rad/s).
    width_factor : ``w``, the width as a multiple of the mean neighbour spacing.

    Returns
    -------
    centres : (3, 5, 4) ``C_r`` in rad and rad/s, on the reference's path at equal arc
        length in normalised units (module docstring).
    input_scale : (3, 4) ``s``, the reference's range of each input, rad or rad/s (1
        where a signal is constant).
    width : (3,) ``sigma`` per joint type, normalised units.
    """
    q_ref = np.asarray(q_ref, dtype=float).reshape(-1, len(JOINTS))
    qd_ref = np.asarray(qd_ref, dtype=float).reshape(-1, len(JOINTS))
    centres = np.zeros((len(JOINTS), N_NEURONS, N_INPUTS))
    input_scale = np.ones((len(JOINTS), N_INPUTS))
    width = np.empty(len(JOINTS))
    for j in range(len(JOINTS)):
        path = np.column_stack([q_ref[:, j], qd_ref[:, j], q_ref[:, j], qd_ref[:, j]])
        spread = np.ptp(path, axis=0)
        scale = np.where(spread > 0.0, spread, 1.0)
        z = path / scale
        arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(z, axis=0), axis=1))])
        targets = np.linspace(0.0, arc[-1], N_NEURONS)
        picks = np.minimum(np.searchsorted(arc, targets), len(arc) - 1)
        centres[j] = path[picks]
        spacing = np.linalg.norm(np.diff(z[picks], axis=0), axis=1).mean()
        input_scale[j] = scale
        width[j] = width_factor * spacing if spacing > 0.0 else width_factor
    return centres, input_scale, width


def gain_scale_from_config(value: Any) -> np.ndarray:
    """The ``(3, 3)`` constant gain scale of ``controller.gain_scale``.

    ``value`` is null (all 1), a mapping ``{k1: {hip, knee, ankle}, k2: .., k_r: ..}`` of
    factors in :data:`GAIN_SCALE_RANGE`, or the path of a JSON file holding that mapping
    (the tune stage's ``best_scales.json``).

    Raises
    ------
    ControllerConfigError
        One line naming the key or the file.
    """
    where = "controller.gain_scale"
    if value is None:
        return np.ones((len(JOINTS), len(_SCALED_GAINS)))
    if isinstance(value, str):
        path = Path(value)
        if not path.exists():
            raise ControllerConfigError(
                f"{path}: tuned gain scales not found (run `make tune`; {where})"
            )
        try:
            value = json.loads(path.read_text())["scales"]
        except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as err:
            raise ControllerConfigError(f"{path}: not a gain-scale file ({err!r})") from None
        where = str(path)
    if not isinstance(value, Mapping) or sorted(map(str, value)) != sorted(_SCALED_GAINS):
        raise ControllerConfigError(f"{where}: expected a mapping with keys k1, k2, k_r")
    scale = np.column_stack(
        [per_joint(value[gain], f"gain_scale.{gain}", "positive") for gain in _SCALED_GAINS]
    )
    lo, hi = GAIN_SCALE_RANGE
    if not np.all((scale >= lo) & (scale <= hi)):
        raise ControllerConfigError(
            f"{where}: scales must lie in [{lo}, {hi}], got {scale.min():g}..{scale.max():g}"
        )
    return scale


def centres_from_config(centres_deg: Mapping[str, Any]) -> np.ndarray:
    """``(3, 5, 4)`` centres in rad and rad/s from a config mapping in degrees.

    ``centres_deg`` (``controller.rbf.centres_deg``) maps each joint type to 5 entries,
    each an angle ``p`` (the centre ``[p, 0, p, 0]``: at rest at ``p``) or a full
    ``[q, qd, q_d, qd_d]`` in deg and deg/s.
    """
    where = "controller.rbf.centres_deg"
    missing = [j for j in JOINTS if j not in centres_deg]
    unknown = sorted(set(map(str, centres_deg)) - set(JOINTS))
    if missing or unknown:
        what = f"missing joint {missing[0]!r}" if missing else f"unknown joint {unknown[0]!r}"
        raise ControllerConfigError(f"{where}: {what}")
    out = np.zeros((len(JOINTS), N_NEURONS, N_INPUTS))
    for i, joint in enumerate(JOINTS):
        key = f"{where}.{joint}"
        rows = list(centres_deg[joint])
        if len(rows) != N_NEURONS:
            raise ControllerConfigError(f"{key}: expected {N_NEURONS} centres, got {len(rows)}")
        for r, row in enumerate(rows):
            try:
                vec = np.asarray(row, dtype=float)
            except (TypeError, ValueError):
                raise ControllerConfigError(f"{key}[{r}]={row!r} is not numeric") from None
            if vec.ndim == 0:
                vec = np.array([vec, 0.0, vec, 0.0])
            if vec.shape != (N_INPUTS,) or not np.all(np.isfinite(vec)):
                raise ControllerConfigError(
                    f"{key}[{r}]={row!r}: expected an angle or a finite [q, qd, q_d, qd_d]"
                )
            out[i, r] = np.deg2rad(vec)
    return out


class RBFMFAC:
    """RBF model-free adaptive backstepping controller, one network per joint and side.

    Parameters
    ----------
    a, k1, k2, k_r, lambda_a, eta : (3,) per joint type (hip, knee, ankle): the ultra-local
        input gain ``a`` (``error_unit``/s^2 per Nm), the backstepping gains ``k1, k2``
        (1/s), the robust gain ``K_r``, the adaptation gain ``lambda_A`` and the leakage
        ``eta`` (1/s). ``k1, k2, K_r`` are the nominal gains the gain scale multiplies.
    torque_limits_nm : (3,) symmetric saturation limits of ``sat(tau_raw)``.
    centres_rad : (3, 5, 4) RBF centres in rad and rad/s (converted to
        ``rbf_input_unit``).
    width : Gaussian width ``sigma``, in ``rbf_input_unit``.
    error_unit : ``"deg"`` or ``"rad"``.
    rbf_input_unit : ``"deg"``, ``"rad"`` or ``None`` (same as ``error_unit``).
    printed_sign : use the paper's printed ``+k1 de1`` instead of the derived ``-k1 de1``.
    init_weight_std : standard deviation of the initial weights (units of ``F``).
    seed : seed of the initial weights (the same weights on both sides).
    dt_s : control period for the weight law.
    name : controller name used in reports.
    gain_scale : (3, 3) the constant scale of ``k1, k2, K_r`` that :meth:`reset` restores
        (rows joints, columns ``[k1, k2, K_r]``); None is 1.
    along_reference : place the centres, input scales and widths on the reference
        (:meth:`place_centres_along`, required before the first episode); ``width`` is
        then the multiple ``w`` of the mean neighbour spacing.

    Attributes
    ----------
    weights : (2, 3, 5) current ``W``, ``error_unit``/s^2.
    k1, k2, k_r : (3,) the gains in force (nominal times the gain scale).
    gain_scale : (3, 3) current scale, rows joints, columns ``[k1, k2, K_r]``.
    constant_gain_scale : (3, 3) the scale :meth:`reset` restores (a constant schedule).
    along_reference : whether the network waits for :meth:`place_centres_along`.
    centres : (3, 5, 4) the centres, in ``rbf_input_unit``.
    """

    def __init__(
        self,
        a: np.ndarray,
        k1: np.ndarray,
        k2: np.ndarray,
        k_r: np.ndarray,
        lambda_a: np.ndarray,
        eta: np.ndarray,
        torque_limits_nm: np.ndarray,
        *,
        centres_rad: np.ndarray,
        width: float = 2.236,
        error_unit: str = "deg",
        rbf_input_unit: str | None = None,
        printed_sign: bool = False,
        init_weight_std: float = 0.01,
        seed: int = 0,
        dt_s: float = 0.001,
        name: str = "rbf_mfac",
        gain_scale: np.ndarray | None = None,
        along_reference: bool = False,
    ) -> None:
        self.name = name
        self.error_unit = error_unit
        self.rbf_input_unit = error_unit if rbf_input_unit is None else rbf_input_unit
        self.printed_sign = bool(printed_sign)
        self.dt_s = float(dt_s)
        self._c = error_unit_scale(error_unit)
        self._cx = error_unit_scale(self.rbf_input_unit)
        self.a = np.asarray(a, dtype=float).reshape(3)
        self.k1_nominal = np.asarray(k1, dtype=float).reshape(3)
        self.k2_nominal = np.asarray(k2, dtype=float).reshape(3)
        self.k_r_nominal = np.asarray(k_r, dtype=float).reshape(3)
        self.lambda_a = np.asarray(lambda_a, dtype=float).reshape(3)
        self.eta = np.asarray(eta, dtype=float).reshape(3)
        self.torque_limits_nm = np.asarray(torque_limits_nm, dtype=float).reshape(3)
        self.width = float(width)
        centres = np.asarray(centres_rad, dtype=float).reshape(3, N_NEURONS, N_INPUTS)
        self.centres = centres * self._cx  # in rbf_input_unit
        rng = np.random.default_rng(int(seed))
        self._w0 = np.broadcast_to(
            rng.normal(0.0, float(init_weight_std), size=(3, N_NEURONS)), (2, 3, N_NEURONS)
        ).copy()

        # The law runs in radians. Every term of a tau is linear in the unit, so working in
        # ``error_unit`` is the same law with a/c in place of a and W/c in place of W; the
        # input unit folds into the kernel: ||c x - c C||^2 / (2 sigma^2) with x, C in rad,
        # as the per-input factor c (1/s along the reference) and -1/(2 sigma^2) per joint.
        # Per joint type the columns of the table the compiled law reads:
        # [c/a, k1, k2, K_r, dt lambda_A, 1 - dt eta, tau_max].
        self.along_reference = bool(along_reference)
        self._centres_rad = np.ascontiguousarray(centres)
        self._input_factor = np.full((3, N_INPUTS), self._cx)
        self._neg_inv_2s2 = np.full(3, -0.5 / self.width**2)
        self._placed = not self.along_reference
        self._law = np.stack(
            [
                self._c / self.a,
                self.k1_nominal,
                self.k2_nominal,
                self.k_r_nominal,
                self.dt_s * self.lambda_a,
                1.0 - self.dt_s * self.eta,
                self.torque_limits_nm,
            ],
            axis=1,
        )
        self._w = self._w0 / self._c  # W in rad/s^2
        self.constant_gain_scale = (
            np.ones((3, 3)) if gain_scale is None else np.asarray(gain_scale, dtype=float)
        )
        self.gain_scale = np.ones((3, 3))
        self.set_gain_scale(self.constant_gain_scale)
        # F-hat and ||h||^2 of the last tick, (2, 3); per tick when recording.
        self._f_hat = np.zeros((2, 3))
        self._h_sq = np.zeros((2, 3))
        self._trace: tuple[np.ndarray, np.ndarray] | None = None
        # Calls recorded since reset: an array, which a compiled closed loop advances.
        self._trace_tick, self._no_trace = np.zeros(1, dtype=np.int64), np.zeros((0, 2, 3))

    @property
    def k1(self) -> np.ndarray:
        """(3,) ``k1`` in force (nominal times the gain scale), 1/s."""
        return self.k1_nominal * self.gain_scale[:, 0]

    @property
    def k2(self) -> np.ndarray:
        """(3,) ``k2`` in force, 1/s."""
        return self.k2_nominal * self.gain_scale[:, 1]

    @property
    def k_r(self) -> np.ndarray:
        """(3,) ``K_r`` in force."""
        return self.k_r_nominal * self.gain_scale[:, 2]

    @property
    def weights(self) -> np.ndarray:
        """(2, 3, 5) current RBF weights, ``error_unit``/s^2."""
        return self._c * self._w

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> RBFMFAC:
        """Build from a ``conf/controller/mfac.yaml`` or ``rbf_mfac.yaml`` node."""
        constraint = {"a": "positive", "k1": "positive", "k2": "positive"}
        gains = {
            key: per_joint(params[key], key, constraint.get(key, "nonnegative"))
            for key in _GAIN_KEYS
        }
        rbf = params["rbf"]
        std = rbf["init_weight_std"]
        if not (np.isfinite(std) and std >= 0):
            raise ControllerConfigError(f"controller.rbf.init_weight_std={std:g} must be >= 0")
        centres_deg = rbf["centres_deg"]
        along_reference = bool(rbf.get("along_reference", False))
        if along_reference and centres_deg is not None:
            raise ControllerConfigError(
                "controller.rbf.centres_deg must be null with rbf.along_reference=true"
            )
        input_unit = rbf["input_unit"]
        if input_unit is not None:
            error_unit_scale(input_unit)  # validates
        return cls(
            **gains,
            torque_limits_nm=per_joint(physics.torque_limits_nm(), "torque_limits_nm", "positive"),
            centres_rad=(
                rest_centres(physics) if centres_deg is None else centres_from_config(centres_deg)
            ),
            width=positive_scalar(rbf["width"], "rbf.width"),
            error_unit=params["error_unit"],
            rbf_input_unit=input_unit,
            printed_sign=params["printed_sign"],
            init_weight_std=float(std),
            seed=rbf["seed"],
            dt_s=positive_scalar(params["dt_s"], "dt_s"),
            name=params["name"],
            gain_scale=gain_scale_from_config(params.get("gain_scale")),
            along_reference=along_reference,
        )

    # -- the network along the reference ------------------------------------------------
    def place_centres_along(self, q_ref: np.ndarray, qd_ref: np.ndarray) -> None:
        """Centres, input scales and widths from the reference (:func:`reference_centres`,
        the module docstring's rule), for a controller built with ``along_reference``.

        Parameters
        ----------
        q_ref, qd_ref : (N, 3) the reference's angles (rad) and velocities (rad/s).
        """
        centres, input_scale, width = reference_centres(q_ref, qd_ref, self.width)
        self._centres_rad[...] = centres
        self.centres = centres * self._cx
        self._input_factor[...] = 1.0 / input_scale
        self._neg_inv_2s2[...] = -0.5 / width**2
        self._placed = True

    def activation(self, x: np.ndarray) -> np.ndarray:
        """``h(x)`` (..., 3, 5) of inputs ``x`` (..., 3, 4) in rad and rad/s per joint type."""
        d = (np.asarray(x, dtype=float)[..., None, :] - self._centres_rad) * self._input_factor[
            :, None, :
        ]
        return np.exp(self._neg_inv_2s2[:, None] * np.sum(d * d, axis=-1))

    # -- the estimate's record ---------------------------------------------------------
    def record_estimate(self, n_ticks: int) -> None:
        """Keep ``F-hat`` and ``||h||^2`` of the next ``n_ticks`` ticks (from the next
        :meth:`reset`), read back by :meth:`estimate_record`."""
        self._trace = (np.zeros((n_ticks, 2, 3)), np.zeros((n_ticks, 2, 3)))
        self._trace_tick[0] = 0

    def estimate_record(self) -> tuple[np.ndarray, np.ndarray]:
        """``(F-hat, ||h||^2)``, each (ticks so far, 2, 3), ``F-hat`` in ``error_unit``/s^2,
        tick ``i`` the ``i``-th torque call since the last :meth:`reset`."""
        if self._trace is None:
            raise RuntimeError(f"{self.name}: record_estimate was not called")
        f_hat, h_sq = self._trace
        n = int(self._trace_tick[0])
        return self._c * f_hat[:n].copy(), h_sq[:n].copy()

    # -- gain scaling ------------------------------------------------------------------
    def set_gain_scale(self, scale: np.ndarray) -> None:
        """Scale ``k1, k2, K_r`` per joint type until the next call or :meth:`reset`.

        Parameters
        ----------
        scale : (3, 3) factors, rows hip, knee, ankle, columns ``[k1, k2, K_r]``, each in
            :data:`GAIN_SCALE_RANGE`.
        """
        s = np.asarray(scale, dtype=float)
        if s.shape != (3, 3):
            raise ValueError(f"gain scale must be shaped (3 joints, 3 gains), got {s.shape}")
        lo, hi = GAIN_SCALE_RANGE
        # NaN fails the comparison too (min and max are NaN then).
        if not (s.min() >= lo - 1e-9 and s.max() <= hi + 1e-9):
            raise ValueError(
                f"gain scale must lie in [{lo}, {hi}], got {s.min():.6g}..{s.max():.6g}"
            )
        self.gain_scale[...] = s

    # -- Controller protocol -----------------------------------------------------------
    def reset(self) -> None:
        """Restore the initial weights and the constant gain scale."""
        if not self._placed:
            raise ControllerConfigError(
                f"{self.name}: controller.rbf.along_reference needs the reference's centres "
                "(place_centres_along) before an episode"
            )
        np.divide(self._w0, self._c, out=self._w)
        self.gain_scale[...] = self.constant_gain_scale
        self._trace_tick[0] = 0

    def torque(
        self,
        time_s: float,
        q: np.ndarray,
        qd: np.ndarray,
        q_ref: np.ndarray,
        qd_ref: np.ndarray,
        qdd_ref: np.ndarray,
    ) -> np.ndarray:
        """Return the saturated ``(2, 3)`` torque in Nm and advance the weights one tick."""
        torque = np.empty((2, 3))
        *law, f_hat, h_sq, trace_f_hat, trace_h_sq, trace_tick = self.law_arrays()
        i = trace_tick[0]
        if i < len(trace_f_hat):
            f_hat, h_sq = trace_f_hat[i], trace_h_sq[i]
            trace_tick[0] = i + 1
        _rbf_mfac_law(q, qd, q_ref, qd_ref, qdd_ref, *law, torque, f_hat, h_sq)
        return torque

    def law_arrays(self) -> tuple:
        """What :func:`_rbf_mfac_law` reads after the reference, and where its estimate goes:
        ``(law, gain_scale, printed_sign, centres, input_factor, neg_inv_2s2, weights,
        f_hat, h_sq, trace_f_hat, trace_h_sq, trace_tick)``. The weights advance in place;
        the estimate goes to row ``trace_tick[0]`` of the record (:meth:`record_estimate`,
        then ``trace_tick`` advances) while it has rows, else to ``f_hat, h_sq`` (2, 3).
        A compiled closed loop calls the law on them as :meth:`torque` does."""
        trace = self._trace if self._trace is not None else (self._no_trace, self._no_trace)
        law = (self._law, self.gain_scale, self.printed_sign, self._centres_rad)
        law += (self._input_factor, self._neg_inv_2s2, self._w)
        return (*law, self._f_hat, self._h_sq, *trace, self._trace_tick)


@numba.njit(cache=True)
def _rbf_mfac_law(
    q: np.ndarray,
    qd: np.ndarray,
    q_ref: np.ndarray,
    qd_ref: np.ndarray,
    qdd_ref: np.ndarray,
    law: np.ndarray,
    gain_scale: np.ndarray,
    printed_sign: bool,
    centres: np.ndarray,
    input_factor: np.ndarray,
    neg_inv_2s2: np.ndarray,
    weights: np.ndarray,
    torque: np.ndarray,
    f_hat_out: np.ndarray,
    h_sq_out: np.ndarray,
) -> None:
    """The RBF-MFAC law of one tick in radians into ``torque``; advances ``weights``
    (rad/s^2) in place.

    ``law`` is ``(3, 7)``: per joint type ``[c/a, k1, k2, K_r, dt lambda_A, 1 - dt eta,
    tau_max]`` with the nominal ``k1, k2, K_r``, which ``gain_scale`` (3, 3) multiplies.
    ``centres`` is ``(3, 5, 4)`` in rad, and
    ``h_r = exp(neg_inv_2s2[j] ||(x - C_r) * input_factor[j]||^2)`` per joint type ``j``;
    ``W^T h`` (rad/s^2) and ``||h||^2`` go to ``f_hat_out`` and ``h_sq_out`` (2, 3).
    With ``e2 = de1 + k1 e1``:

    ``tau = sat((c/a) [qdd_d - W^T h - (1 + k1 k2) e1 - (k2 +/- k1) de1 - K_r ||h||^2 e2])``

    then ``W <- (1 - dt eta) W + dt lambda_A e2 h`` (forward Euler).
    """
    h = np.empty(centres.shape[1])
    for side in range(2):
        for joint in range(3):
            gain_out, k1, k2, k_r, adapt, decay, limit = law[joint]
            k1 *= gain_scale[joint, 0]
            k2 *= gain_scale[joint, 1]
            k_r *= gain_scale[joint, 2]
            x = (q[side, joint], qd[side, joint], q_ref[joint], qd_ref[joint])
            e1 = x[0] - x[2]
            de1 = x[1] - x[3]
            e2 = de1 + k1 * e1
            f_hat = 0.0
            h_sq = 0.0
            for r in range(h.size):
                distance_sq = 0.0
                for i in range(4):
                    d = (x[i] - centres[joint, r, i]) * input_factor[joint, i]
                    distance_sq += d * d
                h[r] = np.exp(neg_inv_2s2[joint] * distance_sq)
                f_hat += weights[side, joint, r] * h[r]
                h_sq += h[r] * h[r]
            rate_gain = k2 - k1 if printed_sign else k2 + k1
            u = gain_out * (
                qdd_ref[joint] - f_hat - (1.0 + k1 * k2) * e1 - rate_gain * de1 - k_r * h_sq * e2
            )
            torque[side, joint] = min(max(u, -limit), limit)
            f_hat_out[side, joint] = f_hat
            h_sq_out[side, joint] = h_sq
            for r in range(h.size):
                weights[side, joint, r] = decay * weights[side, joint, r] + adapt * e2 * h[r]
