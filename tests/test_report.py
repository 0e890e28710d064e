"""The report: Tables 8-10 beside the paper's, figures, claim verdicts, REPORT.md."""

import subprocess
import sys

import numpy as np
import pandas as pd
import pytest
from hydra import compose, initialize_config_dir

from sts_repro.artifacts import write_csv, write_json
from sts_repro.evaluation.rollout import Rollout
from sts_repro.joints import JOINTS
from sts_repro.reference.io import save_reference
from sts_repro.report import claims, figures, paper, tables
from sts_repro.stages.report import MissingArtifactError, run
from tests.conftest import CONF_DIR, ROOT, constant_reference

CONTROLLERS = ("pid", "lqr", "smc", "mfac", "proposed")


def metric_row(
    controller, joint, rmse, peak, rms_tau, peak_tau, mae=None, diverged=False, t=None, seed=None
):
    return {
        "controller": controller,
        "seed": seed,
        "joint": joint,
        "rmse_deg": rmse,
        "mae_deg": 0.8 * rmse if mae is None else mae,
        "peak_error_deg": peak,
        "rms_torque_nm": rms_tau,
        "peak_torque_nm": peak_tau,
        "diverged": diverged,
        "diverged_time_s": t if diverged else np.nan,
    }


def with_average(rows):
    out = []
    for key in dict.fromkeys((r["controller"], r["seed"]) for r in rows):
        mine = [r for r in rows if (r["controller"], r["seed"]) == key]
        avg = {k: float(np.mean([r[k] for r in mine])) for k in tables.METRICS_COLUMNS[2:-1]}
        out += mine + [{**mine[0], "joint": "average", **avg, "diverged": mine[0]["diverged"]}]
    return out


def ladder_rows(tuned_scale=1.5, rbf_scale=0.9, max_scale=0.8):
    """The ablation rows of C2 (``rbf_mfac``, ``rbf_mfac_max``: the paper's MFAC times a
    scale; ``rbf_mfac_tuned``: the paper's proposed times ``tuned_scale``), with averages."""
    rows = []
    for controller, base, scale in (
        ("rbf_mfac", "mfac", rbf_scale),
        ("rbf_mfac_max", "mfac", max_scale),
        ("rbf_mfac_tuned", "proposed", tuned_scale),
    ):
        for joint in JOINTS:
            p = paper.TABLE8[(base, joint)]
            args = (p["rmse_deg"], p["peak_error_deg"], p["rms_torque_nm"], p["peak_torque_nm"])
            rows.append(metric_row(controller, joint, *(scale * a for a in args)))
    return with_average(rows)


def paper_like_metrics(seed_scales=(0.98, 1.02), ladder=True):
    """Our metrics equal to the paper's Table 8 (proposed: two seeds around it), with the
    ablation ladder of C2 (the best constant 1.5 times the proposed RMSE) if ``ladder``."""
    rows = []
    for controller in CONTROLLERS:
        for joint in JOINTS:
            p = paper.TABLE8[(controller, joint)]
            args = (p["rmse_deg"], p["peak_error_deg"], p["rms_torque_nm"], p["peak_torque_nm"])
            mae = paper.TABLE9["without_td3"]["mae_deg"][joint] if controller == "mfac" else None
            if controller != "proposed":
                rows.append(metric_row(controller, joint, *args, mae=mae))
                continue
            for k, scale in enumerate(seed_scales):
                rows.append(metric_row("proposed", joint, *(scale * a for a in args), seed=k))
    rows = with_average(rows)
    seeds = pd.DataFrame([r for r in rows if r["seed"] is not None])
    for _, group in seeds.groupby("joint", sort=False):
        mean = {k: float(group[k].mean()) for k in tables.METRICS_COLUMNS[2:-1]}
        rows.append({**group.iloc[0].to_dict(), "seed": None, **mean})
    if ladder:
        rows += ladder_rows()
    return pd.DataFrame(rows).astype({"seed": "Int64"})


def robustness_frame(hip_rmse=(0.12, 0.14, 0.17, 0.22, 0.28), diverge_hip_12=False):
    rows = []
    magnitudes = (0.0, 3.0, 6.0, 9.0, 12.0)
    for seed, offset in (("0", -0.005), ("1", 0.005)):
        for disturbed in JOINTS:
            for m, hip in zip(magnitudes, hip_rmse, strict=True):
                rmse = {"hip": hip, "knee": 0.08 + 0.055 * m, "ankle": 0.05 + 0.01 * m}[disturbed]
                diverged = diverge_hip_12 and seed == "1" and disturbed == "hip" and m == 12.0
                rows.append(
                    {
                        "controller": "proposed",
                        "seed": seed,
                        "disturbed_joint": disturbed,
                        "magnitude_nm": m,
                        "joint": disturbed,
                        "rmse_deg": rmse + offset,
                        "peak_error_deg": 3 * rmse,
                        "diverged": diverged,
                        "diverged_time_s": 5.3 if diverged else np.nan,
                    }
                )
    for m in magnitudes:
        for disturbed in JOINTS:
            diverged = m == 12.0 and disturbed == "hip"
            rows.append(
                {
                    "controller": "pid",
                    "seed": "",
                    "disturbed_joint": disturbed,
                    "magnitude_nm": m,
                    "joint": disturbed,
                    "rmse_deg": 0.3 + 0.1 * m,
                    "peak_error_deg": 1.0,
                    "diverged": diverged,
                    "diverged_time_s": 5.5 if diverged else np.nan,
                }
            )
    return pd.DataFrame(rows)


def fake_run(controller, n=400, scale=1.0, diverged_at=None, seed=None):
    """A short evaluation run at 1 kHz."""
    t = np.arange(n) * 1e-3
    q_ref = np.stack([np.sin(t), -np.sin(t), 0.1 * np.sin(t)], axis=1)
    error = scale * 1e-3 * np.sin(20 * t)[:, None, None] * np.ones((1, 2, 3))
    q = q_ref[:, None, :] + error
    end = n if diverged_at is None else diverged_at
    return Rollout(
        controller=controller,
        t=t[:end],
        q=q[:end],
        q_ref=q_ref[:end],
        torque=scale * 10 * np.cos(t)[:end, None, None] * np.ones((1, 2, 3)),
        qpos=np.zeros((end, 4)),
        phase=np.minimum(t[:end] * 12, 4).astype(int),
        gain_scale=None,
        diverged=diverged_at is not None,
        diverged_time_s=None if diverged_at is None else float(t[end - 1]),
        seed=seed,
    )


def training_curve(seed):
    rng = np.random.default_rng(seed)
    rows = []
    for joint in JOINTS:
        reward = -100 * np.exp(-np.arange(10) / 3) + rng.normal(0, 2, 10)
        average = pd.Series(reward).rolling(3, min_periods=1).mean()
        rows += [
            {"episode": e + 1, "joint": joint, "reward": r, "average_reward": a}
            for e, (r, a) in enumerate(zip(reward, average, strict=True))
        ]
    return pd.DataFrame(rows)


def compose_report(artifacts_dir, *overrides):
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
        return compose(
            config_name="report", overrides=[f"paths.artifacts_dir={artifacts_dir}", *overrides]
        )


def write_fixture_artifacts(root):
    artifacts = root / "artifacts"
    evaluation = artifacts / "evaluation"
    write_csv(evaluation / "metrics.csv", paper_like_metrics())
    runs = [fake_run(c, scale=2.0 + i) for i, c in enumerate(("pid", "lqr", "smc", "mfac"))]
    runs += [fake_run("proposed", scale=0.5 + k, seed=k) for k in (0, 1)]
    for rollout in runs:
        rollout.to_npz(evaluation / f"{rollout.run_name}.npz")
    write_csv(artifacts / "sweep" / "robustness.csv", robustness_frame())
    # A 10 s reference held at the default seated posture (the torque floor's input).
    seated = np.deg2rad([62.2, 90.0, 20.0])
    held = constant_reference(seated, duration_s=10.0, dt_s=0.01, trunk_rad=np.deg2rad(24.4))
    save_reference(artifacts / "reference" / "reference.npz", held, {"seat_off_index": 380})
    for seed in (0, 1):
        write_csv(
            artifacts / "training" / f"seed_{seed}" / "training_curve.csv", training_curve(seed)
        )
    write_json(
        artifacts / "evaluation" / "timing.json",
        {
            "stage": "evaluate",
            "wall_time_s": 42.5,
            "config": {"seed": 0, "x": 1},
            "packages": {"numpy": "0"},
        },
    )
    return artifacts


# ----------------------------------------------------------------------------- tables


def test_table8_ratio_and_diverged_cells():
    metrics = paper_like_metrics()
    lqr_hip = (metrics["controller"] == "lqr") & (metrics["joint"] == "hip")
    metrics.loc[lqr_hip, "rmse_deg"] = 2 * paper.TABLE8[("lqr", "hip")]["rmse_deg"]
    pid = metrics["controller"] == "pid"
    metrics.loc[pid, "diverged"] = True
    metrics.loc[pid, "diverged_time_s"] = 4.5
    markdown, latex = tables.table8(metrics)
    lines = {
        tuple(c.strip() for c in line.strip("|").split("|")[:2]): line
        for line in markdown.splitlines()
    }
    lqr_cells = [c.strip() for c in lines[("LQR", "Hip")].strip("|").split("|")]
    assert lqr_cells[2:5] == ["0.510", "0.255", "2.00"]
    pid_cells = [c.strip() for c in lines[("PID", "Knee")].strip("|").split("|")]
    ours_and_ratio = [c for i, c in enumerate(pid_cells[2:]) if i % 3 != 1]
    assert all("diverged at t = 4.50 s" in c for c in ours_and_ratio)
    assert "nan" not in markdown.lower() and "nan" not in latex.lower()
    # the proposed row carries the spread over its two seeds
    assert "±" in lines[("Proposed", "Hip")]
    assert "\\toprule" in latex and "$t = 4.50$~s" in latex and "2.00" in latex


def test_table8_keeps_paper_rows_of_controllers_not_run():
    metrics = paper_like_metrics()
    metrics = metrics[~metrics["controller"].str.startswith("proposed")]
    markdown, _ = tables.table8(metrics)
    row = next(line for line in markdown.splitlines() if line.startswith("| Proposed | Hip"))
    assert "not run" in row and "0.124" in row


def test_metrics_missing_column_is_named():
    metrics = paper_like_metrics().drop(columns=["peak_torque_nm"])
    with pytest.raises(tables.ReportInputError, match="peak_torque_nm"):
        tables.table8(metrics)


def test_table9_mean_and_std_over_seeds(tmp_path):
    rows = [metric_row("mfac", j, 0.2, 0.4, 10, 20, mae=0.1) for j in JOINTS]
    for k, rmse in enumerate((0.1, 0.14)):
        rows += [metric_row("proposed", j, rmse, 0.5, 5, 10, mae=0.05, seed=k) for j in JOINTS]
    frame, markdown = tables.table9(pd.DataFrame(rows))
    hip = frame[(frame["metric"] == "rmse_deg") & (frame["joint"] == "hip")].iloc[0]
    assert hip["improvement_pct_mean"] == pytest.approx(40.0)
    assert hip["improvement_pct_std"] == pytest.approx(np.std([50.0, 30.0], ddof=1))
    assert hip["proposed_mean"] == pytest.approx(0.12) and hip["n_seeds"] == 2
    assert hip["paper_improvement_pct"] == paper.TABLE9["improvement_pct"]["rmse_deg"]["hip"]
    peak = frame[(frame["metric"] == "peak_error_deg") & (frame["joint"] == "knee")].iloc[0]
    assert peak["improvement_pct_mean"] == pytest.approx(-25.0)
    # 95 % CI half-width over 2 seeds: t(0.975, 1) = 12.706 times s / sqrt(2).
    assert "40.0 ± 127.1" in markdown
    written = tables.write_table9(pd.DataFrame(rows), tmp_path)
    assert [p.name for p in written] == ["td3_improvement.csv", "td3_improvement.md"]
    assert len(pd.read_csv(written[0])) == 9


def test_table9_without_proposed_rows_says_so():
    rows = [metric_row("mfac", j, 0.2, 0.4, 10, 20) for j in JOINTS]
    with pytest.raises(tables.ReportInputError, match="proposed"):
        tables.table9(pd.DataFrame(rows))


def test_table10_na_cells_and_diverged():
    markdown = tables.table10(robustness_frame(diverge_hip_12=True))
    hip = markdown.split("*Disturbance at the hip*")[1].split("*Disturbance at the knee*")[0]
    row12 = next(line for line in hip.splitlines() if line.startswith("| 12 |"))
    cells = [c.strip() for c in row12.strip("|").split("|")]
    assert cells == ["12", "diverged", "0.275 (1 seed, no CI) (1/2 diverged)", "0.285"]
    ankle = markdown.split("*Disturbance at the ankle*")[1]
    row6 = next(line for line in ankle.splitlines() if line.startswith("| 6 |"))
    assert row6.rstrip().endswith("NA (paper) |")
    row0 = next(line for line in hip.splitlines() if line.startswith("| 0 |"))
    assert "0.120 ± 0.064" in row0  # t(0.975, 1) s / sqrt(2), s = 0.00707


# ---------------------------------------------------------------------------- figures


def test_figures_are_written(tmp_path):
    runs = [fake_run(c, scale=1 + i) for i, c in enumerate(("pid", "smc"))]
    runs += [fake_run("proposed", scale=0.3 + k, seed=k) for k in (0, 1)]
    runs.append(fake_run("lqr", diverged_at=250))
    written = figures.evaluation_figures(runs, tmp_path / "eval")
    written["fig14"] = figures.training_figure(
        {0: training_curve(0), 1: training_curve(1)}, tmp_path / "f14"
    )
    written["sweep"] = figures.sweep_figure(
        robustness_frame(diverge_hip_12=True), tmp_path / "sweep"
    )
    assert len(written) == 7
    for paths in written.values():
        assert sorted(p.suffix for p in paths) == [".pdf", ".png"]
        for path in paths:
            assert path.stat().st_size > 1000
        png = next(p for p in paths if p.suffix == ".png")
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(tmp_path.rglob("*.tmp"))


def test_radar_from_runs_matches_metric_definition():
    run = fake_run("pid", scale=2.0)
    frame = figures.metrics_from_runs([run])
    hip = frame[frame["joint"] == "hip"].iloc[0]
    expected = np.sqrt(np.mean(np.rad2deg(run.error)[1:, :, 0] ** 2))
    assert hip["rmse_deg"] == pytest.approx(expected)


# ----------------------------------------------------------------------------- claims


def test_claims_reproduced_when_ours_equals_the_paper():
    verdicts = claims.evaluate_claims(paper_like_metrics(), robustness_frame())
    by_key = {v.key: v for v in verdicts}
    assert by_key["lowest_rmse"].verdict == claims.REPRODUCED
    assert by_key["td3_improvement"].verdict == claims.REPRODUCED
    assert by_key["robustness"].verdict == claims.REPRODUCED
    # The paper's own Table 8: SMC's hip peak torque (30.955 Nm) is close to the proposed
    # 28 Nm but above it, so "lowest effort" holds on the paper's numbers.
    assert by_key["lowest_effort"].verdict == claims.REPRODUCED
    assert "60.2" in by_key["lowest_rmse"].evidence


def test_claim_not_reproduced_when_a_benchmark_beats_the_proposed():
    metrics = paper_like_metrics()
    smc_avg = (metrics["controller"] == "smc") & (metrics["joint"] == "average")
    metrics.loc[smc_avg, "rmse_deg"] = 0.05
    verdict = claims.claim_lowest_rmse(metrics, claims.Tolerance())
    assert verdict.verdict == claims.NOT_REPRODUCED
    assert "SMC 0.050 deg" in verdict.evidence


def test_claim_partly_when_ordering_holds_but_numbers_differ():
    metrics = paper_like_metrics()
    pid_avg = (metrics["controller"] == "pid") & (metrics["joint"] == "average")
    metrics.loc[pid_avg, "rmse_deg"] = 10.0  # 99 % improvement against the paper's 60.2 %
    assert claims.claim_lowest_rmse(metrics, claims.Tolerance()).verdict == claims.PARTLY
    wide = claims.Tolerance(improvement_pp=50.0)
    assert claims.claim_lowest_rmse(metrics, wide).verdict == claims.REPRODUCED


def test_effort_claim_core_and_full_ordering():
    metrics = paper_like_metrics()
    smc_knee = (metrics["controller"] == "smc") & (metrics["joint"] == "knee")
    metrics.loc[smc_knee, "rms_torque_nm"] = 1.0
    verdict = claims.claim_lowest_effort(metrics, claims.Tolerance())
    assert verdict.verdict == claims.PARTLY and "RMS knee by SMC" in verdict.evidence
    proposed_hip = metrics["controller"].str.startswith("proposed") & (metrics["joint"] == "hip")
    metrics.loc[proposed_hip, "peak_torque_nm"] = 150.0  # above PID's 145 Nm
    assert claims.claim_lowest_effort(metrics, claims.Tolerance()).verdict == claims.NOT_REPRODUCED


def test_td3_claim_partly_when_one_joint_gets_worse():
    metrics = paper_like_metrics()
    ankle = metrics["controller"].str.startswith("proposed") & (metrics["joint"] == "ankle")
    metrics.loc[ankle, "rmse_deg"] = 0.5
    verdict = claims.claim_td3_improvement(metrics, claims.Tolerance())
    assert verdict.verdict == claims.PARTLY
    assert "lowered at hip, knee" in verdict.evidence


def test_robustness_claim_not_reproduced_on_divergence_and_partly_above_bound():
    assert claims.claim_robustness(robustness_frame(diverge_hip_12=True)).verdict == (
        claims.NOT_REPRODUCED
    )
    high = robustness_frame(hip_rmse=(0.2, 0.25, 0.3, 0.35, 0.4))
    verdict = claims.claim_robustness(high)
    assert verdict.verdict == claims.PARTLY and "exceeded" in verdict.evidence


def test_missing_artifacts_make_claims_not_evaluated():
    verdicts = claims.evaluate_claims(
        None, None, robustness_source="artifacts/sweep/robustness.csv"
    )
    assert all(v.verdict == claims.NOT_EVALUATED for v in verdicts)
    assert "artifacts/sweep/robustness.csv" in verdicts[3].evidence
    no_seeds = paper_like_metrics()
    no_seeds = no_seeds[~no_seeds["controller"].str.startswith("proposed")]
    verdict = claims.claim_td3_improvement(no_seeds, claims.Tolerance())
    assert verdict.verdict == claims.NOT_EVALUATED and "proposed" in verdict.evidence


def test_paper_inconsistencies_are_found():
    notes = paper.inconsistencies()
    assert any("SMC ankle" in n and "peak error 0.03" in n for n in notes)
    assert any("0.064 deg in Table 8, 0.084 deg in Table 10" in n for n in notes)


# ------------------------------------------------------------------------------ stage


def test_report_builds_from_fixture_artifacts(tmp_path):
    artifacts = write_fixture_artifacts(tmp_path)
    result = run(compose_report(artifacts))
    report = (artifacts / "report" / "REPORT.md").read_text()
    assert result["report"] == artifacts / "report" / "REPORT.md"
    for heading in ("Table 8", "Table 9", "Table 10", "verdicts", "Package versions", "Seeds"):
        assert heading in report
    assert "**reproduced**" in report and "0.124" in report
    assert "42.5" in report and "evaluation/timing.json" in report
    assert "x: 1" in report  # the recorded config of the evaluate stage
    assert "hydra-core" in report and "torchrl" in report
    assert "Missing optional artifacts" not in report
    assert "Smoke run" not in report
    assert "Required (inverse dynamics)" in report and "physics requires hip RMS" in report
    assert "The unit reading" in report and "Nm/rad" in report
    links = [
        line.split("](")[1].split(")")[0] for line in report.splitlines() if line.startswith("![")
    ]
    assert len(links) == 7
    for link in links:
        assert (artifacts / "report" / link).stat().st_size > 0
    assert (artifacts / "evaluation" / "td3_improvement.csv").exists()
    assert (artifacts / "report" / "table8.tex").exists()


def test_smoke_report_says_so_in_its_first_lines(tmp_path):
    artifacts = tmp_path / "artifacts"
    write_csv(artifacts / "evaluation" / "metrics.csv", paper_like_metrics())
    run(compose_report(artifacts, "report.smoke=true"))
    first_lines = (artifacts / "report" / "REPORT.md").read_text().splitlines()[:4]
    assert any(line.startswith("**Smoke run** (`make smoke`)") for line in first_lines)


def test_report_states_missing_optional_artifacts(tmp_path):
    artifacts = tmp_path / "artifacts"
    write_csv(artifacts / "evaluation" / "metrics.csv", paper_like_metrics())
    run(compose_report(artifacts))
    report = (artifacts / "report" / "REPORT.md").read_text()
    assert f"Not evaluated: missing artifact `{artifacts}/sweep/robustness.csv`" in report
    assert "Fig. 14 not drawn" in report and "Figs. 9-12 not drawn" in report
    assert "not evaluated" in report


def test_missing_metrics_is_named_and_no_report_written(tmp_path):
    artifacts = tmp_path / "artifacts"
    with pytest.raises(MissingArtifactError, match=r"evaluation/metrics\.csv"):
        run(compose_report(artifacts))
    assert not (artifacts / "report" / "REPORT.md").exists()


def test_pipeline_exits_nonzero_with_one_line_error(tmp_path):
    artifacts = tmp_path / "artifacts"
    proc = subprocess.run(
        [sys.executable, "-m", "pipelines.report", f"paths.artifacts_dir={artifacts}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "metrics.csv" in lines[0]
    assert not (artifacts / "report" / "REPORT.md").exists()


def test_c2_a_joint_where_a_seed_diverged_is_not_lowered():
    metrics = paper_like_metrics()
    metrics.loc[(metrics["controller"] == "proposed") & (metrics["seed"] == 0), "diverged"] = True
    verdict = claims.claim_td3_improvement(metrics, claims.Tolerance())
    assert verdict.verdict == claims.NOT_REPRODUCED
    assert "diverged" in verdict.evidence


def test_c2_c3_a_diverged_baseline_is_never_a_match():
    metrics = paper_like_metrics()
    metrics.loc[metrics["controller"] == "mfac", "diverged"] = True
    assert claims.claim_td3_improvement(metrics, claims.Tolerance()).verdict == claims.PARTLY
    metrics = paper_like_metrics()
    metrics.loc[metrics["controller"] == "pid", "diverged"] = True
    c3 = claims.claim_lowest_effort(metrics, claims.Tolerance())
    assert c3.verdict != claims.REPRODUCED
