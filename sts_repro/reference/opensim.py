"""Reading sit-to-stand joint angles from an OpenSim inverse-kinematics ``.mot`` file.

An OpenSim motion ("Coordinates") file is a text header ending with a line
``endheader``, holding ``key=value`` lines among which ``inDegrees=yes|no``; then one
line of column names (tab or space separated, one of them ``time``), then one row of
numbers per sample. The columns used here are ``hip_flexion_<s>``, ``knee_angle_<s>``
and ``ankle_angle_<s>`` for the side suffix ``s`` (``r`` or ``l``), or the mean of both
sides, and the trunk's ``pelvis_tilt`` and ``lumbar_extension``. OpenSim's models
(e.g. Rajagopal 2016, LaiArnold 2017) have hip flexion, knee flexion and ankle
dorsiflexion positive, as the plant here, so the sign map ``q_model = sign * q_opensim``
defaults to the identity; gait2392's knee_angle is negative in flexion (set
``signs.knee: -1`` for it).

The trunk. OpenSim's sagittal coordinates all turn about the frame's +z axis (to the
subject's right), so a positive angle tips a body's up-axis backwards: ``pelvis_tilt``
is the pelvis to the ground, positive posterior; ``lumbar_extension`` the torso to the
pelvis, positive extension. The torso leans forward of vertical by
``-(pelvis_tilt + lumbar_extension)``. The plant's pelvis is not free: on flat feet
fixed to the ground it leans forward by ``hip + ankle - knee``, which differs from the
recorded ``-pelvis_tilt`` because the recorded foot is not flat (its pitch,
``pelvis_tilt + hip - knee + ankle``, spans -5 to +5 deg over the shared recording).
The trunk column is therefore the plant's lumbar flexion that gives the torso the
recorded angle to the world (what sets where its mass is):

.. math:: \\theta_{trunk} = -(\\mathrm{pelvis\\_tilt} + \\mathrm{lumbar\\_extension})
          - (q_{hip} + q_{ankle} - q_{knee})

with the leg angles in the model's signs. A recording without ``pelvis_tilt`` or
``lumbar_extension`` is refused with a one-line error naming the column.

The arms. ``arm_flex_<s>`` is the upper arm's flexion on the torso (positive: the arm
forward, as the plant's shoulder hinge), ``elbow_flex_<s>`` the elbow's (positive:
flexion, as the plant's elbow hinge), both zero with the arm hanging straight along the
torso (Rajagopal 2016's and LaiUhlrich2022's definitions), taken from ``side`` (the
mean of both for ``mean``). ``arms="recorded"`` (the default) needs them and refuses a
recording without one with a one-line error naming it; ``arms="along_torso"``, the
user's explicit choice, holds the arms hanging along the torso throughout.

The seated phase (:func:`hold_seated_legs`). While seated, the plant's thighs rest on
the seat under the hip joints and its feet are flat on the floor, so the hip joint
stays where it is only if knee and ankle do: with ``seated="hold"`` (the default) they
are held at their first-sample angles up to the recording's seat-off (the hip peak) and
released to the recorded angles along a minimum-jerk blend over
``seated_release_fraction`` of the cycle after it, the trunk column following so that
the torso keeps its recorded angle to the world; ``seated="recorded"`` keeps the
recorded knee and ankle, whose seated drift lifts the plant's hips off the seat.

The rises are detected on the low-passed angles (:mod:`~sts_repro.reference.rises`):
``rise`` chooses the first (``auto``), the ``k``-th or ``all``; ``window`` overrides
them with a hand-chosen window, which must start seated. Every problem raises
:class:`~sts_repro.reference.io.ReferenceDataError` with a one-line message naming the
file and what is wrong.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sts_repro.joints import JOINTS, SIDE_SUFFIX
from sts_repro.reference.io import ReferenceDataError
from sts_repro.reference.mot import MotFile, check_finite, read_mot
from sts_repro.reference.processing import (
    ProcessedKinematics,
    ProcessingSettings,
    lowpass_zero_phase,
    resample_window,
    uniform_rate_hz,
)
from sts_repro.reference.rises import (
    Rise,
    RiseDetection,
    detect_rises,
    refuse_unseated_start,
)

# OpenSim coordinate names of the three joint types, before the side suffix.
OPENSIM_COORDINATES: dict[str, str] = {
    "hip": "hip_flexion",
    "knee": "knee_angle",
    "ankle": "ankle_angle",
}
# The coordinates the trunk angle is made of (no side suffix).
OPENSIM_TRUNK_COORDINATES: tuple[str, str] = ("pelvis_tilt", "lumbar_extension")
# The arms' coordinates (shoulder, elbow flexion), before the side suffix.
OPENSIM_ARM_COORDINATES: tuple[str, str] = ("arm_flex", "elbow_flex")
SEATED_RULES: tuple[str, ...] = ("hold", "recorded")
ARM_SOURCES: tuple[str, ...] = ("recorded", "along_torso")


def load_mot_kinematics(
    path: str | Path,
    side: str = "right",
    in_degrees: bool | None = None,
    signs: Sequence[float] = (1.0, 1.0, 1.0),
    arms: str = "recorded",
) -> tuple[np.ndarray, np.ndarray]:
    """Time, hip, knee, ankle, trunk, shoulder and elbow angles of a ``.mot`` file, in the
    model's signs.

    Parameters
    ----------
    path : the ``.mot`` file.
    side : ``"right"``, ``"left"`` or ``"mean"`` (average of both sides).
    in_degrees : override of the header's ``inDegrees``; None reads the header (and a
        header without it is an error).
    signs : ``(3,)`` factors applied per leg joint: ``q_model = signs * q_opensim``.
    arms : ``"recorded"`` (``arm_flex`` and ``elbow_flex`` of the side) or
        ``"along_torso"`` (zero), see the module docstring.

    Returns
    -------
    t : (M,) s.
    q : (M, 6) rad, columns :data:`~sts_repro.reference.trajectory.REFERENCE_JOINTS`
        (hip, knee, ankle, then the trunk, shoulder and elbow of the module docstring).
    """
    mot = read_mot(path)
    if in_degrees is None:
        in_degrees = mot.in_degrees
        if in_degrees is None:
            raise ReferenceDataError(
                f"{mot.path}: header has no inDegrees line; set reference.opensim.in_degrees"
            )
    if side == "mean":
        suffixes = ("r", "l")
    elif side in SIDE_SUFFIX:
        suffixes = (SIDE_SUFFIX[side],)
    else:
        raise ReferenceDataError(f"reference.opensim.side={side!r}: expected right, left or mean")
    signs_arr = np.asarray(signs, dtype=float)
    if signs_arr.shape != (3,) or not np.all(np.isin(signs_arr, (-1.0, 1.0))):
        raise ReferenceDataError(f"reference.opensim.signs must be three of +1/-1, got {signs}")
    legs = np.zeros((mot.data.shape[0], 3))
    for j, joint in enumerate(JOINTS):
        for suffix in suffixes:
            name = f"{OPENSIM_COORDINATES[joint]}_{suffix}"
            legs[:, j] += _finite_column(mot, name) / len(suffixes)
    legs *= signs_arr
    for name in OPENSIM_TRUNK_COORDINATES:
        if name not in mot.columns:
            raise ReferenceDataError(
                f"{mot.path}: missing column {name!r} (the plant's trunk follows "
                "pelvis_tilt + lumbar_extension)"
            )
    tilt, lumbar = (_finite_column(mot, name) for name in OPENSIM_TRUNK_COORDINATES)
    hip, knee, ankle = legs.T
    trunk = -(tilt + lumbar) - (hip + ankle - knee)
    arm_angles = np.zeros((mot.data.shape[0], 2))
    if arms == "recorded":
        for j, coordinate in enumerate(OPENSIM_ARM_COORDINATES):
            for suffix in suffixes:
                name = f"{coordinate}_{suffix}"
                if name not in mot.columns:
                    raise ReferenceDataError(
                        f"{mot.path}: missing column {name!r} (the plant's arms follow "
                        "arm_flex and elbow_flex; reference.opensim.arms=along_torso holds "
                        "them along the torso instead)"
                    )
                arm_angles[:, j] += _finite_column(mot, name) / len(suffixes)
    elif arms != "along_torso":
        raise ReferenceDataError(
            f"reference.opensim.arms={arms!r}: expected recorded or along_torso"
        )
    q = np.column_stack([legs, trunk, arm_angles])
    if in_degrees:
        q = np.deg2rad(q)
    return mot.column("time").copy(), q


def _finite_column(mot: MotFile, name: str) -> np.ndarray:
    values = mot.column(name)
    check_finite(mot, name, values)
    return values


@dataclass(frozen=True)
class OpenSimSettings:
    """The ``reference.opensim`` config node."""

    path: Path
    side: str = "right"
    in_degrees: bool | None = None
    signs: tuple[float, float, float] = (1.0, 1.0, 1.0)
    start_s: float | None = None
    end_s: float | None = None
    detection: RiseDetection = field(default_factory=RiseDetection)
    arms: str = "recorded"
    seated: str = "hold"
    seated_release_fraction: float = 0.1
    rise: str = "auto"  # auto | all | a 1-based rise number

    @property
    def every_rise(self) -> bool:
        """``rise=all`` without a hand-chosen window: one reference per rise."""
        return self.start_s is None and self.end_s is None and rise_number(self.rise) is None

    @classmethod
    def from_config(cls, cfg: Mapping) -> OpenSimSettings:
        """From the ``reference.opensim`` node (:class:`sts_repro.config.OpenSimConfig`)."""
        window = cfg["window"]
        return cls(
            path=Path(str(cfg["path"])),
            side=cfg["side"],
            in_degrees=cfg["in_degrees"],
            signs=tuple(cfg["signs"][j] for j in JOINTS),
            start_s=window["start_s"],
            end_s=window["end_s"],
            detection=RiseDetection(**cfg["detect"]),
            arms=cfg["arms"],
            seated=cfg["seated"],
            seated_release_fraction=float(cfg["seated_release_fraction"]),
            rise=str(cfg["rise"]),
        )


@dataclass(frozen=True)
class Recording:
    """A recording read and low-passed at its own rate, and the rises found in it."""

    t: np.ndarray  # (M,) s
    q: np.ndarray  # (M, 6) rad, as read (REFERENCE_JOINTS order)
    q_filtered: np.ndarray  # (M, 6) rad, after the reference's low-pass
    rises: tuple[Rise, ...]  # empty when none was found and the window is given whole
    why_no_rise: str = ""  # the detection's message when ``rises`` is empty


def read_recording(settings: OpenSimSettings, processing: ProcessingSettings) -> Recording:
    """Read the file of ``settings``, low-pass it (:mod:`~sts_repro.reference.processing`)
    and find its rises (:func:`~sts_repro.reference.rises.detect_rises`)."""
    where = str(settings.path)
    _check_settings(settings)
    t, q = load_mot_kinematics(
        settings.path, settings.side, settings.in_degrees, settings.signs, settings.arms
    )
    rate = uniform_rate_hz(t, where)
    q_filtered = lowpass_zero_phase(q, rate, processing.cutoff_hz, processing.filter_order, where)
    try:
        rises = tuple(detect_rises(t, q_filtered, settings.detection, where))
    except ReferenceDataError as error:
        if settings.start_s is None or settings.end_s is None:
            raise
        return Recording(t, q, q_filtered, (), str(error))
    return Recording(t, q, q_filtered, rises)


def _check_settings(settings: OpenSimSettings) -> None:
    if settings.seated not in SEATED_RULES:
        raise ReferenceDataError(
            f"reference.opensim.seated={settings.seated!r}: expected one of "
            f"{', '.join(SEATED_RULES)}"
        )
    if not 0 < settings.seated_release_fraction < 1:
        raise ReferenceDataError(
            "reference.opensim.seated_release_fraction must lie in (0, 1), got "
            f"{settings.seated_release_fraction}"
        )
    rise_number(settings.rise)


def rise_number(rise: str | int) -> int | None:
    """The 1-based rise of ``reference.opensim.rise``: ``auto`` is 1, ``all`` is None."""
    text = str(rise).strip().lower()
    if text == "auto":
        return 1
    if text == "all":
        return None
    if text.isdigit() and int(text) >= 1:
        return int(text)
    raise ReferenceDataError(
        f"reference.opensim.rise={rise!r}: expected auto, all or a rise number from 1"
    )


def chosen_windows(
    settings: OpenSimSettings, recording: Recording
) -> list[tuple[int | None, tuple[float, float]]]:
    """``(rise number, (start_s, end_s))`` of each reference to build: the window of
    ``reference.opensim.window`` (number None; a bound left null is the first rise's),
    else rise ``k`` of ``reference.opensim.rise``, or every rise for ``all``."""
    where = str(settings.path)
    rises = recording.rises
    if settings.start_s is not None or settings.end_s is not None:
        start = rises[0].start_s if settings.start_s is None else float(settings.start_s)
        end = rises[0].end_s if settings.end_s is None else float(settings.end_s)
        refuse_unseated_start(recording.t, recording.q_filtered, start, settings.detection, where)
        return [(None, (start, end))]
    number = rise_number(settings.rise)
    if number is None:
        return [(r.number, r.window_s) for r in rises]
    if number > len(rises):
        raise ReferenceDataError(
            f"reference.opensim.rise={number}: {where} has {len(rises)} rise(s)"
        )
    return [(number, rises[number - 1].window_s)]


def window_kinematics(
    settings: OpenSimSettings,
    processing: ProcessingSettings,
    recording: Recording,
    window_s: tuple[float, float],
) -> ProcessedKinematics:
    """The window of ``recording`` normalized and resampled
    (:func:`~sts_repro.reference.processing.resample_window`), the seated legs held
    (:func:`hold_seated_legs`) unless ``seated="recorded"``."""
    kin = resample_window(
        recording.t,
        recording.q_filtered,
        window_s[0],
        window_s[1],
        processing.duration_s,
        processing.rate_hz,
        str(settings.path),
    )
    if settings.seated == "hold":
        kin = hold_seated_legs(
            kin, settings.seated_release_fraction, settings.detection.seated_knee_min_deg
        )
    return kin


def opensim_kinematics(
    settings: OpenSimSettings, processing: ProcessingSettings
) -> tuple[ProcessedKinematics, tuple[float, float]]:
    """The kinematics of the one reference ``settings`` choose (``rise`` ``auto`` or
    ``k``, or the ``window``) and its window in raw seconds."""
    recording = read_recording(settings, processing)
    chosen = chosen_windows(settings, recording)
    if len(chosen) != 1:
        raise ReferenceDataError("reference.opensim.rise=all builds one reference per rise")
    window = chosen[0][1]
    return window_kinematics(settings, processing, recording, window), window


def hold_seated_legs(
    kin: ProcessedKinematics, release_fraction: float, seated_knee_min_deg: float = 0.0
) -> ProcessedKinematics:
    """Knee and ankle held at their first sample while seated, released after seat-off.

    With ``i_so = argmax q_hip`` (the seat-off of
    :func:`~sts_repro.reference.rises.detect_rises` and of the phases), ``s(t)`` the
    minimum-jerk blend ``10 x^3 - 15 x^4 + 6 x^5`` of
    ``x = (t - t_so) / (release_fraction T)`` clipped to [0, 1], and ``r`` the recorded
    knee or ankle, the reference's is

    .. math:: q(t) = q_0 + s(t) (r(t) - q_0)

    (``q_0 = r(0)``): ``q_0`` up to seat-off, the recording from the release's end, with
    continuous velocity and acceleration (``s' = s'' = 0`` at both ends). The trunk
    column changes by ``-(dq_ankle - dq_knee)`` with them, so that the torso keeps its
    recorded angle to the world (module docstring). Hip and arms are untouched. A first
    knee below ``seated_knee_min_deg`` is refused: holding it would keep a standing
    knee under a flexing hip.
    """
    knee_deg = float(np.rad2deg(kin.q[0, 1]))
    if knee_deg < seated_knee_min_deg:
        raise ReferenceDataError(
            f"the seated hold would hold a standing knee ({knee_deg:.1f} deg, seated needs "
            f">= {seated_knee_min_deg:g} deg)"
        )
    t, q, qd, qdd = kin.t, kin.q.copy(), kin.qd.copy(), kin.qdd.copy()
    i_so = int(np.argmax(q[:, 0]))
    span = release_fraction * (t[-1] - t[0])
    x = np.clip((t - t[i_so]) / span, 0.0, 1.0)
    inside = (x > 0.0) & (x < 1.0)
    blend = x**3 * (10.0 - 15.0 * x + 6.0 * x**2)
    rate = np.where(inside, 30.0 * x**2 * (1.0 - x) ** 2 / span, 0.0)
    curve = np.where(inside, 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x) / span**2, 0.0)
    change = np.zeros((len(t), 3))  # new - recorded, for knee and ankle: (q, qd, qdd)
    for j, sign in ((1, 1.0), (2, -1.0)):  # the trunk takes +d knee - d ankle
        r, rd, rdd = kin.q[:, j], kin.qd[:, j], kin.qdd[:, j]
        offset = r - r[0]
        new = (r[0] + blend * offset, blend * rd + rate * offset)
        new_dd = blend * rdd + 2.0 * rate * rd + curve * offset
        for arr, value, k in ((q, new[0], 0), (qd, new[1], 1), (qdd, new_dd, 2)):
            change[:, k] += sign * (value - arr[:, j])
            arr[:, j] = value
    q[:, 3] += change[:, 0]
    qd[:, 3] += change[:, 1]
    qdd[:, 3] += change[:, 2]
    return ProcessedKinematics(t, q, qd, qdd)
