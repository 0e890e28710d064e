"""The figures read back: the drawn data (one line per controller and seed, equal to the
run's samples), the axis labels and the phase bands, from the Figure that is saved."""

import numpy as np
import pytest
from matplotlib.container import ErrorbarContainer
from matplotlib.patches import Polygon, Rectangle

from sts_repro.joints import JOINTS
from sts_repro.reference.trajectory import PHASES
from sts_repro.report import figures, paper
from sts_repro.report.tables import label

from .test_reference import compose_reference
from .test_report import fake_run, paper_like_metrics, robustness_frame, training_curve

RIGHT = 0


@pytest.fixture(scope="module")
def runs():
    """Two benchmarks, the proposed controller with two seeds, a diverged LQR."""
    runs = [fake_run(c, scale=1 + i) for i, c in enumerate(("pid", "smc"))]
    runs += [fake_run("proposed", scale=0.3 + k, seed=k) for k in (0, 1)]
    runs.append(fake_run("lqr", diverged_at=250))
    return runs


def data_lines(ax):
    """The lines drawn from samples (more than one point): runs and references."""
    return [line for line in ax.get_lines() if len(np.atleast_1d(line.get_xdata())) > 1]


def phase_bands(ax):
    """``(start, end)`` of the shaded spans (axvspan: a Rectangle, or a Polygon)."""
    bands = []
    for patch in ax.patches:
        if isinstance(patch, Rectangle):
            bands.append((patch.get_x(), patch.get_x() + patch.get_width()))
        elif isinstance(patch, Polygon):
            x = patch.get_xy()[:, 0]
            bands.append((x.min(), x.max()))
    return sorted(bands)


def expected_bands(run):
    """Each contiguous phase of ``run``: from its first sample to the next phase's first."""
    cuts = np.flatnonzero(np.diff(run.phase)) + 1
    starts, ends = np.r_[0, cuts], np.r_[cuts, len(run.phase) - 1]
    return [(run.t[s], run.t[e]) for s, e in zip(starts, ends, strict=True)]


def assert_lines_are_runs(lines, runs, values):
    """One line per run, in order, each the run's time and ``values(run)``."""
    assert len(lines) == len(runs)
    for line, run in zip(lines, runs, strict=True):
        np.testing.assert_array_equal(line.get_xdata(), run.t)
        np.testing.assert_allclose(line.get_ydata(), values(run), rtol=1e-12)


def ordered(runs):
    """The runs in the figures' order (the paper's controllers, then seeds)."""
    return [r for members in figures.group_runs(runs).values() for r in members]


@pytest.mark.parametrize("joint", JOINTS)
def test_tracking_figure_draws_every_run_the_reference_and_the_phases(runs, joint):
    j = JOINTS.index(joint)
    fig = figures.tracking_plot(runs, joint)
    ax_q, ax_e = fig.axes
    in_order = ordered(runs)
    reference, *angle_lines = data_lines(ax_q)
    longest = max(runs, key=lambda r: len(r.t))
    assert reference.get_label() == "Reference"
    np.testing.assert_allclose(reference.get_ydata(), np.rad2deg(longest.q_ref[:, j]))
    assert_lines_are_runs(angle_lines, in_order, lambda r: np.rad2deg(r.q[:, RIGHT, j]))
    error_lines = [line for line in data_lines(ax_e) if len(line.get_xdata()) > 2]
    assert_lines_are_runs(error_lines, in_order, lambda r: np.rad2deg(r.error[:, RIGHT, j]))
    # A diverged run ends in an x at its last sample.
    crosses = [line for line in ax_q.get_lines() if line.get_marker() == "x"]
    assert len(crosses) == sum(r.diverged for r in runs) == 1
    assert ax_q.get_ylabel() == f"{joint} angle (deg)"
    assert ax_e.get_ylabel() == "tracking error (deg)"
    assert ax_e.get_xlabel() == "time (s)"
    # A legend entry per controller, the seeds counted, the divergence named.
    legend = [t.get_text() for t in ax_q.get_legend().get_texts()]
    assert legend[0] == "Reference" and f"{label('proposed')} (2 seeds)" in legend
    assert any(text.startswith(label("lqr")) and "diverged" in text for text in legend)
    assert len(legend) == 1 + len(figures.group_runs(runs))
    for ax in (ax_q, ax_e):
        np.testing.assert_allclose(phase_bands(ax), expected_bands(longest))
    names = [t.get_text() for t in ax_q.texts]
    assert names == [PHASES[p] for p in dict.fromkeys(longest.phase)]


def test_torque_figure_draws_every_run_at_every_joint(runs):
    fig = figures.torque_plot(runs)
    assert len(fig.axes) == len(JOINTS)
    for j, (ax, joint) in enumerate(zip(fig.axes, JOINTS, strict=True)):
        assert_lines_are_runs(data_lines(ax), ordered(runs), lambda r, j=j: r.torque[:, RIGHT, j])
        assert ax.get_ylabel() == f"{joint} torque (Nm)"
        assert len(phase_bands(ax)) == len(set(max(runs, key=lambda r: len(r.t)).phase))
    assert fig.axes[-1].get_xlabel() == "time (s)"


def test_radar_draws_each_completed_controller_and_names_the_diverged():
    metrics = paper_like_metrics(ladder=False)  # metrics.csv: the paper's five
    metrics.loc[(metrics["controller"] == "lqr"), "diverged"] = True
    fig = figures.rmse_radar_plot(metrics)
    (ax,) = fig.axes
    lines = {line.get_label(): line for line in ax.get_lines()}
    drawn = [c for c in paper.CONTROLLERS if c != "lqr"]
    assert sorted(lines) == sorted(label(c) for c in drawn)
    for controller in drawn:
        rows = metrics[(metrics["controller"] == controller) & metrics["seed"].isna()]
        rmse = rows.set_index("joint").loc[list(JOINTS), "rmse_deg"].to_numpy()
        np.testing.assert_allclose(lines[label(controller)].get_ydata(), np.r_[rmse, rmse[:1]])
    assert [t.get_text() for t in fig.texts] == [f"diverged, not drawn: {label('lqr')}"]


def test_training_figure_draws_reward_and_average_of_every_seed():
    curves = {0: training_curve(0), 1: training_curve(1)}
    fig = figures.training_plot(curves)
    assert len(fig.axes) == len(JOINTS)
    for ax, joint in zip(fig.axes, JOINTS, strict=True):
        lines = ax.get_lines()
        assert len(lines) == 2 * len(curves)  # per seed: episode reward, its average
        pairs = zip(lines[::2], lines[1::2], strict=True)
        for seed, (reward, average) in zip(curves, pairs, strict=True):
            rows = curves[seed][curves[seed]["joint"] == joint].sort_values("episode")
            np.testing.assert_array_equal(reward.get_xdata(), rows["episode"])
            np.testing.assert_array_equal(reward.get_ydata(), rows["reward"])
            np.testing.assert_array_equal(average.get_ydata(), rows["average_reward"])
            assert average.get_label() == f"seed {seed}: average reward"
        assert ax.get_ylabel() == f"{joint} reward"
    assert fig.axes[-1].get_xlabel() == "episode"


def test_sweep_figure_draws_the_mean_over_seeds_and_the_paper_values():
    robustness = robustness_frame(diverge_hip_12=True)
    fig = figures.sweep_plot(robustness)
    assert len(fig.axes) == len(JOINTS)
    for ax, disturbed in zip(fig.axes, JOINTS, strict=True):
        bars = {c.get_label(): c for c in ax.containers if isinstance(c, ErrorbarContainer)}
        assert sorted(bars) == sorted([label("pid"), label("proposed")])
        sel = robustness[
            (robustness["controller"] == "proposed")
            & (robustness["disturbed_joint"] == disturbed)
            & ~robustness["diverged"]
        ]
        mean = sel.groupby("magnitude_nm")["rmse_deg"].mean()
        line = bars[label("proposed")].lines[0]
        np.testing.assert_allclose(np.asarray(line.get_xdata(), float), mean.index.to_numpy(float))
        np.testing.assert_allclose(np.asarray(line.get_ydata(), float), mean.to_numpy(float))
        paper_line = next(line for line in ax.get_lines() if line.get_label() == "Proposed, paper")
        published = {m: v[disturbed] for m, v in paper.TABLE10.items() if v[disturbed] is not None}
        np.testing.assert_allclose(paper_line.get_ydata(), list(published.values()))
        assert ax.get_xlabel() == "disturbance magnitude (Nm)"
        assert ax.get_ylabel() == f"{disturbed} RMSE (deg)"
        assert ax.get_yscale() == "log"
    # At 12 Nm on the hip PID diverged, and one seed of the proposed: an x each, in the
    # controller's colour, at that magnitude.
    crosses = [
        line
        for line in fig.axes[0].get_lines()
        if line.get_marker() == "x" and len(line.get_xdata())
    ]
    assert [list(map(float, line.get_xdata())) for line in crosses] == [[12.0], [12.0]]
    assert [line.get_color() for line in crosses] == [
        figures.color("pid", 0),
        figures.color("proposed", 1),
    ]


def test_reference_figure_draws_every_joint_the_human_joints_seat_off_and_phases():
    from sts_repro.runs.subject import build_reference
    from sts_repro.stages.reference import reference_plot

    ref, meta = build_reference(compose_reference())
    seat_off = int(meta["seat_off_index"])
    fig = reference_plot(ref, seat_off, "title")
    ax_angle, ax_velocity = fig.axes
    present = [p for p in range(len(PHASES)) if np.any(ref.phase == p)]
    expected_phases = [
        (ref.t[np.flatnonzero(ref.phase == p)[0]], ref.t[np.flatnonzero(ref.phase == p)[-1]])
        for p in present
    ]
    for ax, values, quantity in (
        (ax_angle, np.column_stack([ref.q, ref.human_q]), "angle (deg)"),
        (ax_velocity, np.column_stack([ref.qd, ref.human_qd]), "velocity (deg/s)"),
    ):
        lines = ax.get_lines()
        labels = [line.get_label() for line in lines]
        human = ["trunk (lumbar), human", "shoulder, human", "elbow, human"]
        assert labels == [*JOINTS, *human, "seat-off"]
        for k, line in enumerate(lines[:6]):
            np.testing.assert_array_equal(line.get_xdata(), ref.t)
            np.testing.assert_allclose(line.get_ydata(), np.rad2deg(values[:, k]))
        assert list(lines[6].get_xdata()) == [ref.t[seat_off]] * 2
        assert ax.get_ylabel() == quantity
        np.testing.assert_allclose(phase_bands(ax), expected_phases)
    assert ax_velocity.get_xlabel() == "time (s)"
    assert [t.get_text() for t in ax_angle.texts if t.get_text() in PHASES] == [
        PHASES[p] for p in present
    ]


def test_schedule_figure_draws_the_seed_mean_and_range_of_each_gain():
    from dataclasses import replace

    runs = []
    for seed, level in enumerate((0.6, 1.0, 1.4)):
        run = fake_run("proposed", seed=seed)
        scale = np.full((len(run.t), 3, 3), level)
        scale[len(run.t) // 2 :, 0, 1] = 1.5  # the hip's k2 goes to its maximum half-way
        runs.append(replace(run, gain_scale=scale))
    fig = figures.schedule_plot([fake_run("pid"), *runs])  # a run without a schedule: ignored
    assert len(fig.axes) == len(JOINTS)
    stacked = np.stack([r.gain_scale for r in runs])
    for j, (ax, joint) in enumerate(zip(fig.axes, JOINTS, strict=True)):
        lines = [line for line in data_lines(ax) if line.get_label().endswith("(mean)")]
        assert [line.get_label() for line in lines] == [f"{g} (mean)" for g in figures.GAIN_NAMES]
        for g, line in enumerate(lines):
            np.testing.assert_allclose(line.get_ydata(), stacked[:, :, j, g].mean(axis=0))
        bands = [c for c in ax.collections if len(c.get_paths())]
        assert len(bands) == len(figures.GAIN_NAMES)
        assert ax.get_ylabel() == f"{joint} gain scale"
        assert len(phase_bands(ax)) == len(set(runs[0].phase))
    hip_k2 = data_lines(fig.axes[0])[1].get_ydata()
    assert hip_k2[-1] == pytest.approx(1.5) and hip_k2[0] == pytest.approx(1.0)
    with pytest.raises(figures.ReportInputError, match="gain schedule"):
        figures.schedule_plot([fake_run("pid")])
