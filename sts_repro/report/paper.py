"""The paper's published values, transcribed from its LaTeX source.

Source: *Deep RL-Tuned Model-Free Adaptive Control for Lower-Limb Exoskeletons During
Sit-to-Stand Transitions* (``shared/paper/000_3e2811d70dceffba.txt``): Table 8
(``tab:perf_comparison``), Table 9 (``tab:td3_improvement``), Table 10
(``tab:robustness``), the abstract and the conclusion's four bullet points.

These numbers are the "paper" comparison columns of the report and nothing else: no
output of the pipeline is computed from them. ``None`` marks a cell the paper leaves
empty ("--" in Table 8, "NA" in Table 10).

The transcription is kept verbatim, including cells that contradict each other;
:func:`inconsistencies` lists those contradictions so the report can state them.
"""

from __future__ import annotations

from dataclasses import dataclass

from sts_repro.joints import JOINTS

#: Controllers of Table 8 in the paper's row order.
CONTROLLERS: tuple[str, ...] = ("pid", "lqr", "smc", "mfac", "proposed")
#: The four benchmark controllers the proposed one is compared with.
BENCHMARKS: tuple[str, ...] = ("pid", "lqr", "smc", "mfac")
#: Row labels as the paper prints them.
CONTROLLER_LABELS: dict[str, str] = {
    "pid": "PID",
    "lqr": "LQR",
    "smc": "SMC",
    "mfac": "MFAC",
    "proposed": "Proposed",
}
#: Table 8's joints, with the paper's "Average" row (the mean of the three joints).
TABLE8_JOINTS: tuple[str, ...] = (*JOINTS, "average")
#: Table 8's metric columns, named as in ``metrics.csv``.
TABLE8_METRICS: tuple[str, ...] = ("rmse_deg", "peak_error_deg", "rms_torque_nm", "peak_torque_nm")
#: Table 9's metric groups, named as in ``metrics.csv``.
TABLE9_METRICS: tuple[str, ...] = ("rmse_deg", "mae_deg", "peak_error_deg")
METRIC_LABELS: dict[str, str] = {
    "rmse_deg": "RMSE (deg)",
    "mae_deg": "MAE (deg)",
    "peak_error_deg": "Peak error (deg)",
    "rms_torque_nm": "RMS torque (Nm)",
    "peak_torque_nm": "Peak torque (Nm)",
}


def _row(rmse, peak, rms_torque, peak_torque) -> dict[str, float | None]:
    return {
        "rmse_deg": rmse,
        "peak_error_deg": peak,
        "rms_torque_nm": rms_torque,
        "peak_torque_nm": peak_torque,
    }


#: Table 8, ``{(controller, joint): {metric: value}}``; the Average rows have no torque.
TABLE8: dict[tuple[str, str], dict[str, float | None]] = {
    ("pid", "hip"): _row(0.354, 0.768, 92.189, 145.021),
    ("pid", "knee"): _row(0.123, 0.192, 15.802, 191.54),
    ("pid", "ankle"): _row(0.112, 0.113, 32.142, 90.435),
    ("pid", "average"): _row(0.196, 0.358, None, None),
    ("lqr", "hip"): _row(0.255, 0.390, 110.154, 151.043),
    ("lqr", "knee"): _row(0.094, 0.086, 34.864, 59.398),
    ("lqr", "ankle"): _row(0.108, 0.124, 18.117, 27.737),
    ("lqr", "average"): _row(0.152, 0.200, None, None),
    ("smc", "hip"): _row(0.244, 0.551, 26.206, 30.955),
    ("smc", "knee"): _row(0.081, 0.079, 11.355, 20.424),
    ("smc", "ankle"): _row(0.082, 0.030, 9.916, 10.037),
    ("smc", "average"): _row(0.136, 0.220, None, None),
    ("mfac", "hip"): _row(0.192, 0.393, 125.018, 171.463),
    ("mfac", "knee"): _row(0.096, 0.144, 42.920, 59.237),
    ("mfac", "ankle"): _row(0.224, 0.256, 14.678, 20.253),
    ("mfac", "average"): _row(0.171, 0.264, None, None),
    ("proposed", "hip"): _row(0.124, 0.557, 17.591, 28.0),
    ("proposed", "knee"): _row(0.064, 0.197, 5.984, 13.0),
    ("proposed", "ankle"): _row(0.047, 0.079, 2.981, 6.0),
    ("proposed", "average"): _row(0.078, 0.278, None, None),
}

#: Table 9, ``{row: {metric: {joint: value}}}`` with rows ``without_td3`` (RBF-MFAC, the
#: MFAC benchmark), ``with_td3`` (the proposed controller) and ``improvement_pct``.
TABLE9: dict[str, dict[str, dict[str, float]]] = {
    "without_td3": {
        "rmse_deg": {"hip": 0.192, "knee": 0.096, "ankle": 0.224},
        "mae_deg": {"hip": 0.158, "knee": 0.082, "ankle": 0.185},
        "peak_error_deg": {"hip": 0.393, "knee": 0.144, "ankle": 0.256},
    },
    "with_td3": {
        "rmse_deg": {"hip": 0.124, "knee": 0.064, "ankle": 0.047},
        "mae_deg": {"hip": 0.103, "knee": 0.071, "ankle": 0.046},
        "peak_error_deg": {"hip": 0.557, "knee": 0.197, "ankle": 0.079},
    },
    "improvement_pct": {
        "rmse_deg": {"hip": 35.42, "knee": 33.34, "ankle": 79.02},
        "mae_deg": {"hip": 34.81, "knee": 13.41, "ankle": 75.14},
        "peak_error_deg": {"hip": -41.73, "knee": -36.81, "ankle": 69.14},
    },
}

#: Table 10, the proposed controller's RMSE (deg) of the disturbed joint,
#: ``{magnitude_nm: {disturbed joint: value or None}}``; ``None`` is the paper's "NA"
#: (the ankle was not tested above 3 Nm).
TABLE10: dict[float, dict[str, float | None]] = {
    0.0: {"hip": 0.124, "knee": 0.084, "ankle": 0.047},
    3.0: {"hip": 0.143, "knee": 0.166, "ankle": 0.079},
    6.0: {"hip": 0.172, "knee": 0.312, "ankle": None},
    9.0: {"hip": 0.218, "knee": 0.524, "ankle": None},
    12.0: {"hip": 0.285, "knee": 0.789, "ankle": None},
}


@dataclass(frozen=True)
class HeadlineClaim:
    """One of the paper's four headline claims (abstract and conclusion).

    Attributes
    ----------
    key : short identifier used by :mod:`sts_repro.report.claims`.
    statement : the claim in the paper's words (condensed).
    numbers : the numbers the paper attaches to it.
    """

    key: str
    statement: str
    numbers: dict[str, float]


HEADLINE_CLAIMS: tuple[HeadlineClaim, ...] = (
    HeadlineClaim(
        key="lowest_rmse",
        statement=(
            "The proposed controller achieves the lowest average RMSE (0.078 deg) across "
            "all joints, improvements of 60.2, 48.7, 42.6 and 54.4 % over PID, LQR, SMC "
            "and MFAC."
        ),
        numbers={
            "average_rmse_deg": 0.078,
            "improvement_pct_pid": 60.2,
            "improvement_pct_lqr": 48.7,
            "improvement_pct_smc": 42.6,
            "improvement_pct_mfac": 54.4,
        },
    ),
    HeadlineClaim(
        key="td3_improvement",
        statement=(
            "The TD3 gain scheduler reduces RMSE by about 35, 33 and 79 % at the hip, knee "
            "and ankle compared with the standalone RBF-MFAC."
        ),
        numbers={
            "improvement_pct_hip": 35.0,
            "improvement_pct_knee": 33.0,
            "improvement_pct_ankle": 79.0,
        },
    ),
    HeadlineClaim(
        key="lowest_effort",
        statement=(
            "The proposed controller has the lowest actuator effort of all strategies: hip "
            "peak torque 28 Nm against 145 Nm for PID and 171 Nm for MFAC."
        ),
        numbers={
            "hip_peak_torque_nm_proposed": 28.0,
            "hip_peak_torque_nm_pid": 145.0,
            "hip_peak_torque_nm_mfac": 171.0,
        },
    ),
    HeadlineClaim(
        key="robustness",
        statement=(
            "Under external torque disturbances up to 12 Nm at the hip and knee the proposed "
            "controller keeps stable tracking, RMSE below 0.3 deg (hip) and 0.8 deg (knee)."
        ),
        numbers={"max_magnitude_nm": 12.0, "hip_rmse_bound_deg": 0.3, "knee_rmse_bound_deg": 0.8},
    ),
)


def inconsistencies() -> list[str]:
    """Contradictions inside the paper's own tables, found from the values above.

    A peak error below the RMSE over the same samples is impossible (``max |e| >=
    sqrt(mean e^2)``), and Tables 8, 9 and 10 report the same undisturbed runs.
    """
    notes = []
    for (controller, joint), row in TABLE8.items():
        rmse, peak = row["rmse_deg"], row["peak_error_deg"]
        if joint != "average" and peak < rmse:
            notes.append(
                f"Table 8, {CONTROLLER_LABELS[controller]} {joint}: peak error {peak:g} deg "
                f"is below the RMSE {rmse:g} deg, which no error signal allows."
            )
    for joint in JOINTS:
        t8 = TABLE8[("proposed", joint)]["rmse_deg"]
        t10 = TABLE10[0.0][joint]
        if t10 is not None and t10 != t8:
            notes.append(
                f"Proposed {joint} RMSE without disturbance: {t8:g} deg in Table 8, "
                f"{t10:g} deg in Table 10 (0 Nm)."
            )
        for row, controller in (("without_td3", "mfac"), ("with_td3", "proposed")):
            for metric in ("rmse_deg", "peak_error_deg"):
                t9 = TABLE9[row][metric][joint]
                t8 = TABLE8[(controller, joint)][metric]
                if t9 != t8:
                    notes.append(
                        f"{CONTROLLER_LABELS[controller]} {joint} {METRIC_LABELS[metric]}: "
                        f"{t8:g} in Table 8, {t9:g} in Table 9."
                    )
    return notes
