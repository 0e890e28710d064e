"""Low-level joint controllers and the factory that builds them from config.

Every controller implements :class:`sts_repro.controllers.base.Controller` for the six
actuated joints at once: the same law and gains on the left and right joint of a type,
each joint controlled independently, as in the paper. The controllers are

========================================  ==========================================
``_target_``                              law
========================================  ==========================================
``sts_repro.controllers.pid.PID``         PID with conditional-integration anti-windup
``sts_repro.controllers.lqr.LQR``         per-joint LQR on the model's inertia
``sts_repro.controllers.smc.SMC``         boundary-layer sliding mode, computed torque
``sts_repro.controllers.rbf_mfac.RBFMFAC``  RBF model-free adaptive backstepping
========================================  ==========================================

A controller config (``conf/controller/*.yaml``, typed by its schema in
:mod:`sts_repro.config`) names its class in ``_target_``, has a ``name``, an
``error_unit`` (``deg`` or ``rad``: the unit of the error signals the gains act on) and
one mapping per gain with one value per joint type, e.g.
``kp: {hip: 300, knee: 150, ankle: 100}``, so that a single override changes a single
gain (``controller.kp.hip=250``). :func:`build_controller` turns such a config into a
controller; the schema has already refused unknown keys and non-numbers, the controllers
check what it cannot say (signs, choices among names).

Any other importable class that implements the protocol may be named by ``_target_``
(a user's module on ``PYTHONPATH``, an installed package): a config is trusted code, as
in any Hydra project. Such a class is built by Hydra's ``instantiate`` from the config's
keys, with ``model=`` the nominal model (:func:`controller_model`, never the plant) when
its constructor takes a ``model``, or by its own ``from_config(params, physics)`` when it
has one, and is checked once on a first tick (:func:`check_protocol`).
"""

from __future__ import annotations

import contextlib
import inspect
import logging
import math
from collections.abc import Iterator, Mapping
from typing import Any

import hydra.utils
import mujoco
import numpy as np
from hydra.errors import InstantiationException
from omegaconf import DictConfig, OmegaConf

from sts_repro.controllers.base import Controller
from sts_repro.joints import JOINTS

__all__ = [
    "CONTROLLER_TARGETS",
    "ControllerConfigError",
    "build_controller",
    "check_protocol",
    "controller_model",
    "keyframe_posture",
    "preserved_state",
    "error_unit_scale",
    "per_joint",
    "positive_scalar",
]

CONTROLLER_TARGETS: dict[str, str] = {
    "sts_repro.controllers.pid.PID": "pid",
    "sts_repro.controllers.lqr.LQR": "lqr",
    "sts_repro.controllers.smc.SMC": "smc",
    "sts_repro.controllers.rbf_mfac.RBFMFAC": "rbf_mfac",
}
"""The project's own classes, mapped to the controller family they implement; they are
built by their ``from_config`` and tested by the suite, so :func:`check_protocol` skips them."""

_DEFAULT_TARGET_BY_NAME: dict[str, str] = {
    "pid": "sts_repro.controllers.pid.PID",
    "lqr": "sts_repro.controllers.lqr.LQR",
    "smc": "sts_repro.controllers.smc.SMC",
    "mfac": "sts_repro.controllers.rbf_mfac.RBFMFAC",
    "rbf_mfac": "sts_repro.controllers.rbf_mfac.RBFMFAC",
    "proposed": "sts_repro.controllers.rbf_mfac.RBFMFAC",
}
"""Used only when a config has a ``name`` but no ``_target_``."""

_ERROR_UNIT_SCALE: dict[str, float] = {"rad": 1.0, "deg": 180.0 / math.pi}


class ControllerConfigError(ValueError):
    """A controller config names an unknown class or holds an invalid value."""


def error_unit_scale(error_unit: str) -> float:
    """Factor that converts radians (and rad/s, rad/s^2) into ``error_unit``."""
    try:
        return _ERROR_UNIT_SCALE[error_unit]
    except KeyError:
        raise ControllerConfigError(
            f"controller.error_unit={error_unit!r}: expected one of "
            f"{', '.join(sorted(_ERROR_UNIT_SCALE))}"
        ) from None


def per_joint(value: Any, key: str, constraint: str | None = None) -> np.ndarray:
    """Convert a ``{hip: .., knee: .., ankle: ..}`` mapping into a ``(3,)`` float array.

    Parameters
    ----------
    value : mapping with exactly the keys of :data:`sts_repro.joints.JOINTS` (a typed
        config node, or the untyped ``design_posture``), or a length-3 sequence in that order.
    key : config key, used in error messages (``controller.<key>.<joint>``).
    constraint : ``"positive"`` (> 0), ``"nonnegative"`` (>= 0) or ``None``.
    """
    if isinstance(value, Mapping):
        names = [str(k) for k in value]
        unknown = sorted(set(names) - set(JOINTS))
        missing = [j for j in JOINTS if j not in names]
        if unknown:
            raise ControllerConfigError(
                f"controller.{key}: unknown joint {unknown[0]!r}; expected {', '.join(JOINTS)}"
            )
        if missing:
            raise ControllerConfigError(f"controller.{key}: missing joint {missing[0]!r}")
        items = [(f"{key}.{j}", value[j]) for j in JOINTS]
    else:
        try:
            seq = list(value)
        except TypeError:
            raise ControllerConfigError(
                f"controller.{key}: expected a mapping {{hip, knee, ankle}}, got {value!r}"
            ) from None
        if len(seq) != len(JOINTS):
            raise ControllerConfigError(
                f"controller.{key}: expected {len(JOINTS)} values (hip, knee, ankle), "
                f"got {len(seq)}"
            )
        items = [(f"{key}.{j}", v) for j, v in zip(JOINTS, seq, strict=True)]
    out = np.empty(len(JOINTS))
    for i, (name, v) in enumerate(items):
        try:
            x = float(v)
        except (TypeError, ValueError):
            raise ControllerConfigError(f"controller.{name}={v!r} is not a number") from None
        if not math.isfinite(x):
            raise ControllerConfigError(f"controller.{name}={x:g} is not finite")
        if constraint == "positive" and not x > 0.0:
            raise ControllerConfigError(f"controller.{name}={x:g} must be > 0")
        if constraint == "nonnegative" and not x >= 0.0:
            raise ControllerConfigError(f"controller.{name}={x:g} must be >= 0")
        out[i] = x
    return out


@contextlib.contextmanager
def preserved_state(physics: Any) -> Iterator[Any]:
    """Restore the physics' integration state (time, ``qpos``, ``qvel``, warm start,
    controls) on exit, so that a controller can evaluate its model at a design posture
    without moving the plant."""
    sig = mujoco.mjtState.mjSTATE_INTEGRATION
    saved = physics.get_state(sig)
    try:
        yield physics
    finally:
        physics.set_state(saved, sig)
        physics.forward()


def reset_to_named_keyframe(physics: Any, name: str, key: str) -> None:
    """``physics.reset_to_keyframe(name)`` with a one-line config error for a bad name."""
    try:
        physics.reset_to_keyframe(name)
    except Exception as err:  # dm_control raises its own Error for an unknown name
        raise ControllerConfigError(
            f"controller.{key}={name!r}: the plant has no such keyframe"
        ) from err


def keyframe_posture(physics: Any, name: str, key: str = "keyframe") -> np.ndarray:
    """The ``(3,)`` symmetric joint angles (rad, right leg) of a plant keyframe."""
    with preserved_state(physics):
        reset_to_named_keyframe(physics, name, key)
        return np.asarray(physics.joint_angles(), dtype=float)[0].copy()


MODEL_SOURCES: tuple[str, ...] = ("plant",)
"""``controller.model_source`` values: ``plant`` (an oracle's model); absent or null, the
``controller_model`` group's (the nominal subject by default)."""


def controller_model(params: Mapping[str, Any], physics: Any) -> Any:
    """The model a model-based controller designs on and evaluates.

    ``physics.controller_model``, the ``controller_model`` group's (the nominal subject's
    own MuJoCo model, :meth:`sts_repro.task.SitToStandPhysics.nominal_model`), unless the
    controller's config says ``model_source: plant`` (``smc_oracle``, an upper bound) or
    the plant has none (a plant built without the group, a test's toy plant): then the
    plant itself.
    """
    source = params.get("model_source")
    if source is not None and source not in MODEL_SOURCES:
        raise ControllerConfigError(
            f"controller.model_source={source!r}: expected null or one of "
            f"{', '.join(MODEL_SOURCES)}"
        )
    model = getattr(physics, "controller_model", None)
    return physics if source == "plant" or model is None else model


def positive_scalar(value: float, key: str) -> float:
    """``value`` as a float, refused unless finite and > 0 (``key`` names it)."""
    x = float(value)
    if not (math.isfinite(x) and x > 0.0):
        raise ControllerConfigError(f"controller.{key}={x:g} must be a finite number > 0")
    return x


def build_controller(cfg: Mapping[str, Any], physics: Any) -> Controller:
    """Build the controller a ``controller`` config node describes.

    Parameters
    ----------
    cfg : a ``controller`` node with ``_target_`` (an importable class; if absent,
        ``name`` selects a default class of :data:`CONTROLLER_TARGETS`) and ``name``. The
        project's classes read their schema's keys (:mod:`sts_repro.config`); a
        ``scheduler`` (the proposed controller's TD3 layer above it) is not read here.
    physics : the plant. Every project controller takes its torque limits from
        ``physics.torque_limits_nm()``; LQR and SMC read their model of it
        (:func:`controller_model`: ``set_posture``, ``closed_loop_dynamics``).

    A class with ``from_config(params, physics)`` is built by it; any other by
    ``hydra.utils.instantiate`` with the config's keys as its constructor's arguments
    (``model_source`` aside) and, when the constructor takes ``model``,
    ``model=controller_model(cfg, physics)``: the nominal model, never the plant. A
    class outside :data:`CONTROLLER_TARGETS` is then checked by :func:`check_protocol`.

    Raises
    ------
    ControllerConfigError
        One line naming the unknown target or name, the class and what it lacks, or the
        invalid value.
    """
    target = cfg.get("_target_")
    name = cfg.get("name")
    if target is None:
        if name not in _DEFAULT_TARGET_BY_NAME:
            raise ControllerConfigError(
                f"controller.name={name!r} is unknown and no _target_ is given; known names: "
                f"{', '.join(sorted(_DEFAULT_TARGET_BY_NAME))}"
            )
        target = _DEFAULT_TARGET_BY_NAME[name]
    if not name:
        raise ControllerConfigError(f"controller.name={name!r} must be a non-empty string")
    cls = controller_class(str(target))
    if hasattr(cls, "from_config"):
        controller = cls.from_config(cfg, physics)
    else:
        controller = _instantiate(cls, str(target), cfg, physics)
    if target not in CONTROLLER_TARGETS:
        check_protocol(controller, str(target), physics)
    return controller


def controller_class(target: str) -> type:
    """The class ``target`` names (``module.Class``), imported by Hydra's ``get_class``;
    refused in one line unless it has ``torque`` and ``reset``."""
    # get_class logs the failure on top of raising it; the one-line error below says it.
    hydra_log = logging.getLogger("hydra.utils")
    level = hydra_log.level
    hydra_log.setLevel(logging.CRITICAL)
    try:
        cls = hydra.utils.get_class(target)
    except (ImportError, ValueError) as error:
        reason = str(error).splitlines()[-1] if isinstance(error, ImportError) else str(error)
        raise ControllerConfigError(f"controller._target_={target!r}: {reason}") from None
    finally:
        hydra_log.setLevel(level)
    for method in ("torque", "reset"):
        if not callable(getattr(cls, method, None)):
            raise ControllerConfigError(
                f"controller._target_={target!r}: class {cls.__qualname__} has no {method}() "
                "method (sts_repro.controllers.base.Controller)"
            )
    return cls


def _instantiate(cls: type, target: str, cfg: Mapping[str, Any], physics: Any) -> Controller:
    """``hydra.utils.instantiate`` of ``cfg`` (without ``model_source``), with the nominal
    model as ``model`` when ``cls`` takes one."""
    plain = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
    params = {k: v for k, v in plain.items() if k != "model_source"}
    extra = {}
    if "model" in inspect.signature(cls).parameters:
        extra["model"] = controller_model(cfg, physics)
    try:
        return hydra.utils.instantiate(params, _convert_="all", **extra)
    except InstantiationException as error:
        reason = " ".join(str(error).split())
        raise ControllerConfigError(f"controller._target_={target!r}: {reason}") from None


def check_protocol(controller: Any, target: str, physics: Any) -> None:
    """Refuse, in one line naming the class, a built controller that breaks the protocol
    (:class:`~sts_repro.controllers.base.Controller`): no non-empty string ``name``, or a
    first tick whose torque is not a finite ``(2, 3)`` array.

    The tick is the plant's current state tracking itself at rest (``q_ref`` its right
    leg's angles, zero reference rates) at time 0, the state every stage builds its
    controllers on; ``reset()`` then clears what it left, so the episode starts afresh.
    """
    where = f"controller._target_={target!r}: class {type(controller).__qualname__}"
    name = getattr(controller, "name", None)
    if not isinstance(name, str) or not name:
        raise ControllerConfigError(f"{where} has no name (a non-empty str attribute)")
    try:
        q = np.asarray(physics.joint_angles(), dtype=float)
        qd = np.zeros_like(q)
    except AttributeError:  # a test's toy plant without joint state
        q, qd = np.zeros((2, 3)), np.zeros((2, 3))
    rest = np.zeros(3)
    torque = np.asarray(controller.torque(0.0, q, qd, q[0].copy(), rest, rest), dtype=float)
    if torque.shape != (2, 3):
        raise ControllerConfigError(
            f"{where}: torque() returned shape {torque.shape} on the first tick, expected (2, 3)"
        )
    if not np.isfinite(torque).all():
        raise ControllerConfigError(
            f"{where}: torque() returned a non-finite value on the first tick"
        )
    controller.reset()
