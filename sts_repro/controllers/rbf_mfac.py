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

**Units.** ``e1``, ``e2``, ``F`` and ``qdd_d`` are in ``error_unit`` (degrees by default,
DESIGN.md "Units"); ``tau`` is in Nm, so ``a`` is in ``error_unit``/s^2 per Nm. Every
term of ``a tau`` is linear in the unit, so degrees are the radian law with ``a`` divided
by 180/pi: the loop gains are 57 times stiffer. The RBF inputs are in ``rbf_input_unit``
(default: the error unit, the same signals as the errors); :func:`rest_centres` says
what the unit does to the network. The weight law is integrated by forward Euler at
``dt_s`` after the tick's torque is computed.

**Gain scaling (TD3).** :meth:`RBFMFAC.set_gain_scale` multiplies ``k1, k2, K_r`` per joint
type by factors in ``[0.5, 1.5]`` (Sec. 3.4) until changed; :meth:`RBFMFAC.reset`
restores 1.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from sts_repro.controllers import (
    ControllerConfigError,
    check_keys,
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


def centres_from_config(centres_deg: Mapping[str, Any]) -> np.ndarray:
    """``(3, 5, 4)`` centres in rad and rad/s from a config mapping in degrees.

    ``centres_deg`` maps each joint type to 5 entries, each an angle ``p`` (the centre
    ``[p, 0, p, 0]``: at rest at ``p``) or a full ``[q, qd, q_d, qd_d]`` in deg and deg/s.
    """
    where = "controller.rbf.centres_deg"
    if not isinstance(centres_deg, Mapping):
        raise ControllerConfigError(f"{where}: expected a mapping {{hip, knee, ankle}}")
    missing = [j for j in JOINTS if j not in centres_deg]
    unknown = sorted(set(map(str, centres_deg)) - set(JOINTS))
    if missing or unknown:
        what = f"missing joint {missing[0]!r}" if missing else f"unknown joint {unknown[0]!r}"
        raise ControllerConfigError(f"{where}: {what}")
    out = np.zeros((len(JOINTS), N_NEURONS, N_INPUTS))
    for i, joint in enumerate(JOINTS):
        key = f"{where}.{joint}"
        try:
            rows = list(centres_deg[joint])
        except TypeError:
            raise ControllerConfigError(f"{key}: expected a list of {N_NEURONS} centres") from None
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

    Attributes
    ----------
    weights : (2, 3, 5) current ``W``.
    e1, e2, f_hat, h_sq : (2, 3) last tick's ``e1``, ``e2``, ``F_hat`` (``error_unit``)
        and ``||h||^2``.
    gain_scale : (3, 3) current scale, rows joints, columns ``[k1, k2, K_r]``.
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

        # The loop runs in radians. Every term of a*tau is linear in the unit, so working in
        # ``error_unit`` is the same law with a/c in place of a and W/c in place of W.
        self._gain_out = self._c / self.a  # Nm per rad/s^2
        # ||c x - c C||^2 / (2 sigma^2) with x, C in rad: fold the input unit into the width.
        self._neg_inv_2s2 = -0.5 * (self._cx / self.width) ** 2

        # Hot path: every constant is stored at the full shape it meets, because a numpy
        # ufunc on these tiny arrays costs about twice as much when it broadcasts a (3,)
        # gain or a Python scalar as when the shapes already match.
        shape, neurons = (2, 3), (2, 3, N_NEURONS)
        self._neg_width = np.full(neurons, self._neg_inv_2s2)
        self._decay = np.ascontiguousarray(
            np.broadcast_to((1.0 - self.dt_s * self.eta)[:, None], neurons)
        )
        self._adapt = np.ascontiguousarray(np.broadcast_to(self.dt_s * self.lambda_a, shape))
        self._lim = np.ascontiguousarray(np.broadcast_to(self.torque_limits_nm, shape))
        self._neg_lim = -self._lim
        # RBF inputs x = [q, qd, q_d, qd_d] (rad), component-first, and the centres tiled
        # over the sides: (4, 2, 3, 5).
        self._x = np.empty((N_INPUTS, *shape))
        self._xs = tuple(self._x[k] for k in range(N_INPUTS))
        self._x_state, self._x_ref = self._x[:2], self._x[2:]  # [q, qd], [q_d, qd_d]
        self._xv = self._x[..., None]
        self._centres_t = np.ascontiguousarray(
            np.broadcast_to(centres.transpose(2, 0, 1)[:, None], (N_INPUTS, *neurons))
        )
        self._d = np.empty((N_INPUTS, *neurons))
        # Weights W and activations h side by side, so that one dot product over the
        # neurons gives both F_hat = W^T h and ||h||^2 = h^T h.
        self._wh_pair = np.empty((2, *neurons))
        self._w = self._wh_pair[0]  # weights of F in rad/s^2
        self._h = self._wh_pair[1]
        self._wh = np.empty(neurons)
        # The law's signals, stacked so that the torque is one dot product with a
        # coefficient stack (see _apply_gain_scale):
        #   z = [e1, de1, ||h||^2 e2, F_hat, ||h||^2, qdd_d]  (rad, rad/s, rad/s^2)
        self._z = np.zeros((6, *shape))
        self._e1, self._de1, self._robust, self._f, self.h_sq, self._qdd = self._z
        self._fh = self._z[3:5]
        self._errors = self._z[:2]
        self._coef = np.zeros((6, *shape))
        self._e2 = np.zeros(shape)
        self._tmp = np.empty(shape)
        self._tmp_v = self._tmp[..., None]

        np.divide(self._w0, self._c, out=self._w)
        self.gain_scale = np.ones((3, 3))
        # Gains as rows [k1; k2; K_r] (3 gains x 3 joints), scaled together; k1, k2, k_r
        # are views of those rows.
        self._k_nominal = np.stack([self.k1_nominal, self.k2_nominal, self.k_r_nominal])
        self._k = self._k_nominal.copy()
        self.k1, self.k2, self.k_r = self._k
        self._k1 = np.empty(shape)
        # Per joint type [1 + k1 k2; k2 +/- k1; K_r], and -c/a to scale them into coef.
        self._k_law = np.empty((3, 3))
        self._k_e1, self._k_de1, self._k_law_r = self._k_law
        self._k_law_v = self._k_law[:, None, :]
        self._ones = np.ones(3)
        self._neg_gain_out = -self._gain_out
        self._coef[3] = -self._gain_out
        self._coef[5] = self._gain_out
        self._coef_gains = self._coef[:3]
        self._scale_t = self.gain_scale.T
        self._apply_gain_scale()

    # -- last tick's signals, in error_unit -------------------------------------------
    @property
    def e1(self) -> np.ndarray:
        """(2, 3) ``e1 = q - q_d`` of the last tick, ``error_unit``."""
        return self._c * self._e1

    @property
    def e2(self) -> np.ndarray:
        """(2, 3) ``e2 = qd - beta`` of the last tick, ``error_unit``/s."""
        return self._c * self._e2

    @property
    def f_hat(self) -> np.ndarray:
        """(2, 3) RBF estimate of ``F`` of the last tick, ``error_unit``/s^2."""
        return self._c * self._f

    @property
    def weights(self) -> np.ndarray:
        """(2, 3, 5) current RBF weights, ``error_unit``/s^2."""
        return self._c * self._w

    @classmethod
    def from_config(cls, params: Mapping[str, Any], physics: Any) -> RBFMFAC:
        """Build from ``conf/controller/mfac.yaml`` or ``rbf_mfac.yaml``."""
        allowed = {"name", "error_unit", "dt_s", "printed_sign", "rbf", *_GAIN_KEYS}
        check_keys(params, allowed, "RBFMFAC")
        constraint = {"a": "positive", "k1": "positive", "k2": "positive"}
        gains = {}
        for key in _GAIN_KEYS:
            if key not in params:
                raise ControllerConfigError(
                    f"controller.{key}: missing (RBFMFAC needs {', '.join(_GAIN_KEYS)})"
                )
            gains[key] = per_joint(params[key], key, constraint.get(key, "nonnegative"))
        rbf = dict(params.get("rbf") or {})
        rbf_allowed = {"width", "input_unit", "centres_deg", "init_weight_std", "seed"}
        unknown = sorted(set(rbf) - rbf_allowed)
        if unknown:
            raise ControllerConfigError(
                f"controller.rbf.{unknown[0]}: not an RBF parameter; expected "
                f"{', '.join(sorted(rbf_allowed))}"
            )
        printed = params.get("printed_sign", False)
        if not isinstance(printed, bool):
            raise ControllerConfigError(
                f"controller.printed_sign={printed!r} must be true or false"
            )
        std = rbf.get("init_weight_std", 0.01)
        if not (isinstance(std, int | float) and np.isfinite(std) and std >= 0):
            raise ControllerConfigError(f"controller.rbf.init_weight_std={std!r} must be >= 0")
        seed = rbf.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool):
            raise ControllerConfigError(f"controller.rbf.seed={seed!r} must be an integer")
        centres_deg = rbf.get("centres_deg")
        input_unit = rbf.get("input_unit")
        if input_unit is not None:
            error_unit_scale(input_unit)  # validates
        return cls(
            **gains,
            torque_limits_nm=per_joint(physics.torque_limits_nm(), "torque_limits_nm", "positive"),
            centres_rad=(
                rest_centres(physics) if centres_deg is None else centres_from_config(centres_deg)
            ),
            width=positive_scalar(rbf.get("width", 2.236), "rbf.width"),
            error_unit=params.get("error_unit", "deg"),
            rbf_input_unit=input_unit,
            printed_sign=printed,
            init_weight_std=float(std),
            seed=seed,
            dt_s=positive_scalar(params.get("dt_s", 0.001), "dt_s"),
            name=params.get("name", "rbf_mfac"),
        )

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
        values = s.ravel().tolist()
        if values == self._scale_values:  # called every agent step, often unchanged
            return
        lo, hi = GAIN_SCALE_RANGE
        # NaN fails the comparison too.
        if not all(lo - 1e-9 <= x <= hi + 1e-9 for x in values):
            raise ValueError(
                f"gain scale must lie in [{lo}, {hi}], got {s.min():.6g}..{s.max():.6g}"
            )
        self.gain_scale[...] = s
        self._apply_gain_scale()

    def _apply_gain_scale(self) -> None:
        self._scale_values = self.gain_scale.ravel().tolist()
        k1, k2, k_e1, k_de1 = self.k1, self.k2, self._k_e1, self._k_de1
        np.multiply(self._k_nominal, self._scale_t, out=self._k)  # rows k1, k2, K_r
        # With e2 = de1 + k1 e1: -(+)k1 de1 - e1 - k2 e2 = -(1 + k1 k2) e1 - (k2 +(-) k1) de1.
        np.multiply(k1, k2, out=k_e1)
        k_e1 += self._ones
        if self.printed_sign:
            np.subtract(k2, k1, out=k_de1)
        else:
            np.add(k2, k1, out=k_de1)
        self._k_law_r[...] = self.k_r
        self._k1[...] = k1
        # tau = (c/a) [qdd_d - F_hat - (1 + k1 k2) e1 - (k2 +/- k1) de1 - K_r ||h||^2 e2]
        #     = coef . z  with z = [e1, de1, ||h||^2 e2, F_hat, ||h||^2, qdd_d]; the rows of
        # coef that depend on the gains are the first three (the rest is set once).
        np.multiply(self._k_law_v, self._neg_gain_out, out=self._coef_gains)

    # -- Controller protocol -----------------------------------------------------------
    def reset(self) -> None:
        """Restore the initial weights and unit gain scale."""
        np.divide(self._w0, self._c, out=self._w)
        self.gain_scale.fill(1.0)
        self._apply_gain_scale()
        self._z.fill(0.0)
        self._e2.fill(0.0)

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
        x0, x1, x2, x3 = self._xs
        x0[...] = q
        x1[...] = qd
        x2[...] = q_ref
        x3[...] = qd_ref
        self._qdd[...] = qdd_ref
        e1, de1, e2 = self._e1, self._de1, self._e2
        np.subtract(self._x_state, self._x_ref, out=self._errors)  # [e1, de1]
        np.multiply(self._k1, e1, out=e2)
        e2 += de1  # e2 = qd - beta = de1 + k1 e1

        # RBF activations h (2, 3, 5) of x (rbf_input_unit via the width).
        d, h = self._d, self._h
        np.subtract(self._xv, self._centres_t, out=d)
        np.vecdot(d, d, axis=0, out=h)
        h *= self._neg_width
        np.exp(h, out=h)
        # [F_hat, ||h||^2] = [W, h] . h over the neurons; then the robust term's signal.
        np.vecdot(self._wh_pair, h, out=self._fh)
        np.multiply(self.h_sq, e2, out=self._robust)

        # tau = sat((c/a) [qdd_d - F_hat - (1 + k1 k2) e1 - (k2 +/- k1) de1 - K_r ||h||^2 e2])
        u = np.vecdot(self._coef, self._z, axis=0)
        np.minimum(u, self._lim, out=u)
        np.maximum(u, self._neg_lim, out=u)

        # W <- W + dt (lambda_A e2 h - eta W)
        w, wh, tmp = self._w, self._wh, self._tmp
        w *= self._decay
        np.multiply(e2, self._adapt, out=tmp)
        np.multiply(h, self._tmp_v, out=wh)
        w += wh
        return u
