"""The compiled plant's segment masses, centres of mass and moments of inertia against
Winter's table computed by hand, and the population's sampling against its closed forms.

Winter (Biomechanics and Motor Control of Human Movement, Table 4.1) gives each segment's
mass as a fraction of body mass, its length as a fraction of stature, its centre of mass
as a fraction of its length from the proximal joint and its radius of gyration about the
centre of mass as a fraction of its length: ``I = m (k L)^2``. The builder models the
long axis as a solid cylinder of the segment's radius, ``m r^2 / 2`` (the plant's
README). The numbers below are the table's, not read from the config, so that a wrong
formula or a wrong key in the builder fails here.
"""

import re

import mujoco
import numpy as np
import pytest
from dm_control import mjcf
from omegaconf import OmegaConf

from sts_repro.model import PlantConfigError, build_model, human_segments
from sts_repro.model.anthropometry import Segment, upper_body
from sts_repro.model.population import (
    PERTURBED_SEGMENTS,
    PopulationConfigError,
    Subject,
    perturb_segments,
    sample_population,
)

from .conftest import CONF_DIR, POPULATION

TOTAL_KG, HEIGHT_M = 75.0, 1.75
EXO_KG = 0.3575 + 2 * (0.1823 + 0.0537 + 0.0682 + 0.4594 + 0.0682 + 0.3474 + 0.0682 + 0.3656)
"""The paper's Table 1 links: the backboard once, the others per leg."""
HUMAN_KG = TOTAL_KG - EXO_KG

# Winter Table 4.1: mass fraction, length / H, COM / length from proximal, k / length.
WINTER = {
    "hat": (0.678, 0.288, 0.626, 0.496),
    "thigh": (0.100, 0.245, 0.433, 0.323),
    "shank": (0.0465, 0.246, 0.433, 0.302),
    "foot": (0.0145, 0.152, 0.50, 0.475),
    "upper_arm": (0.028, 0.186, 0.436, 0.322),
    "forearm": (0.016, 0.146, 0.430, 0.303),
    "hand": (0.006, 0.108, 0.506, 0.297),
}
PELVIS = (0.142, 0.09, 0.895, 0.512)
"""Winter's pelvis mass and COM; its length (the lumbar joint) and gyration: de Leva."""
RADIUS_M = {"thigh": 0.07, "shank": 0.05, "trunk": 0.14, "arm": 0.04}
"""The segments' cylinder radii (``plant.geometry``)."""
ANKLE_HEIGHT, HEEL = 0.039, 0.20
"""Winter's ankle height / H; the heel behind the ankle / foot length."""


@pytest.fixture(scope="module")
def plant_cfg():
    """``conf/plant/default.yaml`` read as it is (Hydra's composition adds only its
    schema's types): a fork per mutant need not compose the whole config."""
    cfg = OmegaConf.load(CONF_DIR / "plant" / "default.yaml")
    del cfg["defaults"]
    return cfg


def winter(name, human_kg=HUMAN_KG, height_m=HEIGHT_M):
    """(mass, length, COM from proximal, transverse inertia about the COM) by hand."""
    mass_f, length_f, com_f, k_f = PELVIS if name == "pelvis" else WINTER[name]
    mass, length = mass_f * human_kg, length_f * height_m
    return mass, length, com_f * length, mass * (k_f * length) ** 2


def compiled(plant_cfg, posture="seated"):
    root = build_model(plant_cfg, plant_cfg.postures_deg.seated)
    physics = mjcf.Physics.from_mjcf_model(root)
    key = physics.model.name2id(posture, "key")
    physics.data.qpos[:] = physics.model.key_qpos[key]
    mujoco.mj_kinematics(physics.model.ptr, physics.data.ptr)
    mujoco.mj_comPos(physics.model.ptr, physics.data.ptr)
    return physics


def body(physics, name):
    model = physics.model
    i = model.name2id(name, "body")
    return model.body_mass[i], model.body_inertia[i].copy(), model.body_ipos[i].copy()


def check_leg_segment(nominal, segment, side):
    mass, length, com, transverse = winter(segment)
    got_mass, inertia, ipos = body(nominal, f"{segment}_{side}")
    assert got_mass == pytest.approx(mass, rel=1e-9)
    # Transverse: Winter's radius of gyration; longitudinal: a solid cylinder.
    assert inertia[:2] == pytest.approx([transverse, transverse], rel=1e-9)
    assert inertia[2] == pytest.approx(0.5 * mass * RADIUS_M[segment] ** 2, rel=1e-9)
    # The left leg's frames are at the distal joint (its tree climbs), the right's at the
    # proximal one.
    expected_z = length - com if side == "l" else -com
    assert ipos == pytest.approx([0.0, 0.0, expected_z], abs=1e-12)


def check_foot(nominal, side):
    mass, length, _, transverse = winter("foot")
    got_mass, inertia, ipos = body(nominal, f"foot_{side}")
    assert got_mass == pytest.approx(mass, rel=1e-9)
    assert inertia == pytest.approx([transverse] * 3, rel=1e-9)
    # Mid-foot, heel 0.20 of the foot behind the ankle; half the ankle height above the
    # sole (the left foot's frame is on the ground, the right's at the ankle).
    ankle_h = ANKLE_HEIGHT * HEIGHT_M
    z = ankle_h / 2 if side == "l" else -ankle_h / 2
    assert ipos == pytest.approx([length / 2 - HEEL * length, 0.0, z], abs=1e-12)


def check_arm(nominal, side):
    mass, length, com, transverse = winter("upper_arm")
    got_mass, inertia, ipos = body(nominal, f"upper_arm_{side}")
    assert got_mass == pytest.approx(mass, rel=1e-9)
    assert inertia == pytest.approx(
        [transverse, transverse, 0.5 * mass * RADIUS_M["arm"] ** 2], rel=1e-9
    )
    assert ipos == pytest.approx([0.0, 0.0, -com], abs=1e-12)
    # The forearm and the hand in line, one rigid body: parallel-axis theorem by hand.
    m_f, l_f, c_f, i_f = winter("forearm")
    m_h, _, c_h, i_h = winter("hand")
    m = m_f + m_h
    z_hand = l_f + c_h
    com = (m_f * c_f + m_h * z_hand) / m
    expected = i_f + m_f * (c_f - com) ** 2 + i_h + m_h * (z_hand - com) ** 2
    got_mass, inertia, ipos = body(nominal, f"forearm_{side}")
    assert got_mass == pytest.approx(m, rel=1e-9)
    assert inertia[:2] == pytest.approx([expected, expected], rel=1e-9)
    assert inertia[2] == pytest.approx(0.5 * m * RADIUS_M["arm"] ** 2, rel=1e-9)
    assert ipos == pytest.approx([0.0, 0.0, -com], abs=1e-12)


def check_pelvis(nominal):
    mass, length, com, transverse = winter("pelvis")
    got_mass, inertia, ipos = body(nominal, "pelvis")
    assert got_mass == pytest.approx(mass, rel=1e-9)
    assert inertia == pytest.approx(
        [transverse, transverse, 0.5 * mass * RADIUS_M["trunk"] ** 2], rel=1e-9
    )
    hip_half = 0.5 * 0.10 * HEIGHT_M
    assert ipos == pytest.approx([0.0, -hip_half, com], abs=1e-12)


HAT_BODIES = ("pelvis", "trunk", "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r")


def check_hat(nominal):
    # Upright with the arms hanging, the pelvis, the upper body and the arms together
    # are Winter's HAT: its mass, its COM 0.626 of its length above the hip, and its
    # sagittal moment of inertia m (0.496 L)^2 about that COM.
    model, data = nominal.model, nominal.data
    ids = [model.name2id(name, "body") for name in HAT_BODIES]
    masses = model.body_mass[ids]
    mass, length, com, transverse = winter("hat")
    assert masses.sum() == pytest.approx(mass, rel=1e-9)
    hip_z = data.xpos[model.name2id("hip_yoke_l", "body")][2]
    centre = masses @ data.xipos[ids] / masses.sum()
    assert centre[0] == pytest.approx(0.0, abs=1e-12)
    assert centre[2] - hip_z == pytest.approx(com, rel=1e-9)
    inertia_yy = 0.0
    for i, m in zip(ids, masses, strict=True):
        rot = data.ximat[i].reshape(3, 3)
        own = rot @ np.diag(model.body_inertia[i]) @ rot.T
        d = data.xipos[i] - centre
        inertia_yy += own[1, 1] + m * (d[0] ** 2 + d[2] ** 2)
    assert inertia_yy == pytest.approx(transverse, rel=1e-9)


def test_compiled_segments_are_winters(plant_cfg):
    # One compiled plant for every check (mutation testing runs this test per mutant).
    nominal = compiled(plant_cfg, "standing")
    for side in ("l", "r"):
        for segment in ("thigh", "shank"):
            check_leg_segment(nominal, segment, side)
        check_foot(nominal, side)
        check_arm(nominal, side)
    check_pelvis(nominal)
    check_hat(nominal)
    # 0.100 x 71.4165 kg, (0.323 x 0.245 x 1.75 m)^2: 0.1370 kg m^2; a 2-3x error fails.
    assert body(nominal, "thigh_l")[1][0] == pytest.approx(0.13697, rel=1e-4)


def test_upper_body_by_hand(segments_cfg):
    segments = human_segments(segments_cfg, HUMAN_KG, HEIGHT_M)
    upper = segments["upper_body"]
    m_hat, l_hat, z_hat, i_hat = winter("hat")
    m_p, l_p, z_p, i_p = winter("pelvis")
    m_u, l_u, c_u, i_u = winter("upper_arm")
    forearm = segments["forearm_hand"]
    z_u = l_hat - c_u
    z_f = l_hat - l_u - forearm.com_from_proximal_m
    parts = [
        (m_p, z_p, i_p),
        *[(m_u, z_u, i_u), (forearm.mass_kg, z_f, forearm.transverse_inertia_kgm2)] * 2,
    ]
    mass = m_hat - sum(m for m, _, _ in parts)
    z = (m_hat * z_hat - sum(m * zi for m, zi, _ in parts)) / mass
    inertia = i_hat - sum(i + m * (zi - z_hat) ** 2 for m, zi, i in parts) - mass * (z - z_hat) ** 2
    assert upper.mass_kg == pytest.approx(mass, rel=1e-12)
    assert upper.length_m == pytest.approx(l_hat - l_p, rel=1e-12)
    assert upper.com_from_proximal_m == pytest.approx(z - l_p, rel=1e-12)
    assert upper.transverse_inertia_kgm2 == pytest.approx(inertia, rel=1e-12)
    # The forearm and hand in line: their two lengths.
    assert forearm.length_m == pytest.approx((0.146 + 0.108) * HEIGHT_M, rel=1e-12)
    # The README's numbers: 31.1 kg, COM 0.240 m above the lumbar joint, 2.03 kg m^2.
    assert (upper.mass_kg, upper.com_from_proximal_m, upper.transverse_inertia_kgm2) == (
        pytest.approx(31.14, abs=0.01),
        pytest.approx(0.2404, abs=1e-4),
        pytest.approx(2.027, abs=1e-3),
    )


def test_other_subjects_scale_and_cap_the_inertias(plant_cfg):
    # At 1.40 m the pelvis's cylinder (radius 0.14 m) would exceed the sum of its two
    # transverse moments; the builder caps it there (a thin disc).
    cfg = OmegaConf.merge(plant_cfg, {"subject": {"height_m": 1.40}})
    physics = compiled(cfg)
    _, _, _, transverse = winter("pelvis", height_m=1.40)
    _, inertia, _ = body(physics, "pelvis")
    assert inertia == pytest.approx([transverse, transverse, 2 * transverse], rel=1e-9)
    # The thigh's cylinder stays below its cap.
    mass, _, _, _ = winter("thigh", height_m=1.40)
    assert body(physics, "thigh_l")[1][2] == pytest.approx(0.5 * mass * 0.07**2, rel=1e-9)
    # A heavier, taller subject: every mass by the human mass, every inertia by m L^2.
    cfg = OmegaConf.merge(plant_cfg, {"subject": {"mass_kg": 90.0, "height_m": 1.9}})
    physics = compiled(cfg)
    human = 90.0 - EXO_KG
    for name in ("thigh", "shank", "foot"):
        mass, _, _, transverse = winter(name, human, 1.9)
        got_mass, inertia, _ = body(physics, f"{name}_r")
        assert got_mass == pytest.approx(mass, rel=1e-9)
        assert inertia[0] == pytest.approx(transverse, rel=1e-9)
    assert physics.model.body_mass.sum() == pytest.approx(90.0, rel=1e-12)


@pytest.fixture(scope="module")
def segments_cfg(plant_cfg):
    return OmegaConf.to_container(plant_cfg.segments)


def _segments(base, **changes):
    cfg = {name: dict(fractions) for name, fractions in base.items()}
    for key, value in changes.items():
        name, field = key.split("__")
        cfg[name][field] = value
    return cfg


@pytest.mark.parametrize(
    "field", ["mass_fraction", "length_fraction", "com_fraction", "gyration_fraction"]
)
@pytest.mark.parametrize("value", [0.0, -0.1, float("nan")])
def test_non_positive_fraction_is_refused(segments_cfg, field, value):
    with pytest.raises(PlantConfigError, match=rf"plant\.segments\.shank\.{field} must be"):
        human_segments(_segments(segments_cfg, **{f"shank__{field}": value}), HUMAN_KG, HEIGHT_M)


@pytest.mark.parametrize(
    ("mass", "height", "key"),
    [(0.0, 1.75, "subject.mass_kg"), (70.0, -1.0, "subject.height_m")],
)
def test_non_positive_subject_is_refused(segments_cfg, mass, height, key):
    with pytest.raises(PlantConfigError, match=rf"plant\.{key}"):
        human_segments(segments_cfg, mass, height)


@pytest.mark.parametrize(
    ("segment", "fraction"), [("thigh", 0.106), ("shank", 0.0410), ("hat", 0.666)]
)
def test_mass_fractions_must_sum_to_one(segments_cfg, segment, fraction):
    # Within 1 % the body is accepted; off by more, refused (HAT + 2 x each leg segment).
    with pytest.raises(PlantConfigError, match="mass fractions sum to"):
        human_segments(
            _segments(segments_cfg, **{f"{segment}__mass_fraction": fraction}), HUMAN_KG, HEIGHT_M
        )
    ok = {"thigh": 0.104, "shank": 0.0440, "hat": 0.671}[segment]
    human_segments(_segments(segments_cfg, **{f"{segment}__mass_fraction": ok}), HUMAN_KG, HEIGHT_M)


LIGHTER = (
    "plant.segments.pelvis and the arms must be lighter than plant.segments.hat, the pelvis shorter"
)
NO_INERTIA = (
    "plant.segments.pelvis and the arms leave the HAT's upper body no positive "
    "inertia or put its centre of mass below the lumbar joint"
)


def test_the_upper_body_at_its_boundaries():
    # Parts exactly as heavy as the HAT: no upper body; 0.5 kg left: a body (whose
    # inertia is then not positive); a pelvis as long as the HAT: refused.
    hat = Segment(10.0, 1.0, 0.6, 1.0)
    parts = [(Segment(4.0, 0.2, 0.1, 0.01), 0.1), (Segment(3.0, 0.3, 0.1, 0.01), 0.8)] * 1
    parts.append((Segment(3.0, 0.3, 0.1, 0.01), 0.8))
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(LIGHTER)}$"):
        upper_body(hat, parts)
    lighter = [(Segment(3.5, 0.2, 0.1, 0.01), 0.1), *parts[1:]]
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(NO_INERTIA)}$"):
        upper_body(hat, lighter)
    long_pelvis = [(Segment(1.0, 1.0, 0.1, 0.01), 0.1)]
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(LIGHTER)}$"):
        upper_body(hat, long_pelvis)
    ok = upper_body(hat, [(Segment(1.0, 0.5, 0.1, 0.01), 0.1)])
    assert ok.length_m == pytest.approx(0.5) and ok.mass_kg == 9.0


def test_the_upper_body_inertia_and_centre_at_their_boundaries():
    # One part at the HAT's centre of mass (no parallel-axis term): the upper body's
    # inertia is the HAT's less the part's, exactly; its centre stays at 0.5.
    hat = Segment(10.0, 1.0, 0.5, 1.0)
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(NO_INERTIA)}$"):
        upper_body(hat, [(Segment(1.0, 0.2, 0.5, 1.0), 0.5)])  # inertia exactly 0
    half = upper_body(hat, [(Segment(1.0, 0.2, 0.5, 0.5), 0.5)])
    assert half.transverse_inertia_kgm2 == 0.5 and half.com_from_proximal_m == 0.3
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(NO_INERTIA)}$"):
        upper_body(hat, [(Segment(1.0, 0.5, 0.5, 0.5), 0.5)])  # centre at the lumbar joint


def test_pelvis_heavier_or_longer_than_the_hat_is_refused(segments_cfg):
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(LIGHTER)}$"):
        human_segments(_segments(segments_cfg, pelvis__mass_fraction=0.6), HUMAN_KG, HEIGHT_M)
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(LIGHTER)}$"):
        human_segments(_segments(segments_cfg, pelvis__length_fraction=0.3), HUMAN_KG, HEIGHT_M)
    with pytest.raises(PlantConfigError, match=rf"^{re.escape(NO_INERTIA)}$"):
        human_segments(_segments(segments_cfg, pelvis__gyration_fraction=4.0), HUMAN_KG, HEIGHT_M)


# ---------------------------------------------------------------------------- population

NHANES = {**POPULATION, "size": 4000}


def test_population_has_its_log_normal_moments():
    subjects = sample_population(NHANES)
    assert [s.subject_id for s in subjects[:3]] == ["s01", "s02", "s03"]
    assert len(subjects) == 4000
    logs = np.log([[s.height_m, s.body_mass_kg] for s in subjects])
    n = len(logs)
    # The sample mean within 4 standard errors, the sds within 5 %, r within 0.05.
    assert abs(logs[:, 0].mean() - 0.516) < 4 * 0.059 / np.sqrt(n)
    assert abs(logs[:, 1].mean() - 4.396) < 4 * 0.262 / np.sqrt(n)
    assert logs.std(axis=0) == pytest.approx([0.059, 0.262], rel=0.05)
    assert np.corrcoef(logs.T)[0, 1] == pytest.approx(0.46, abs=0.05)


def test_population_is_reproducible_from_its_seed():
    first = sample_population({**NHANES, "size": 5})
    assert first == sample_population({**NHANES, "size": 5})
    assert first != sample_population({**NHANES, "size": 5, "seed": 8})
    one = sample_population({**NHANES, "size": 1})
    assert len(one) == 1 and one[0] == first[0]


@pytest.mark.parametrize(
    ("key", "value", "message"),
    [
        ("size", 0, r"where\.size: must be at least 1, got 0"),
        ("log_height_sd", 0.0, r"where\.log_height_sd: must be positive"),
        ("log_mass_sd", -0.1, r"where\.log_mass_sd: must be positive"),
        ("log_mass_sd", 0.0, r"where\.log_mass_sd: must be positive, got 0\.0"),
        ("log_height_sd", -0.1, r"where\.log_height_sd: must be positive, got -0\.1"),
        ("log_correlation", 1.0, r"where\.log_correlation: must lie in \(-1, 1\)"),
        ("log_correlation", -1.0, r"where\.log_correlation: must lie in \(-1, 1\)"),
    ],
)
def test_bad_population_is_refused(key, value, message):
    with pytest.raises(PopulationConfigError, match=message):
        sample_population({**NHANES, key: value}, where="where")


def test_population_errors_name_the_config_key_by_default():
    with pytest.raises(PopulationConfigError, match=r"^uncertainty\.population\.size: must be"):
        sample_population({**NHANES, "size": 0})


def test_population_size_one_and_extreme_correlation_are_accepted():
    assert len(sample_population({**NHANES, "size": 1, "log_correlation": 0.99})) == 1
    assert len(sample_population({**NHANES, "size": 1, "log_correlation": -0.99})) == 1


def test_perturbed_segments_are_uniform_in_their_band():
    subjects = sample_population({**NHANES, "size": 400})
    perturbed = perturb_segments(subjects, 0.2, seed=3)
    assert [(s.subject_id, s.height_m, s.body_mass_kg) for s in perturbed] == [
        (s.subject_id, s.height_m, s.body_mass_kg) for s in subjects
    ]
    for attribute in ("mass_scale", "inertia_scale"):
        factors = np.array([list(getattr(s, attribute).values()) for s in perturbed])
        assert list(getattr(perturbed[0], attribute)) == list(PERTURBED_SEGMENTS)
        assert factors.min() >= 0.8 and factors.max() <= 1.2
        # Uniform on [0.8, 1.2]: mean 1, sd 0.4 / sqrt(12).
        assert factors.mean() == pytest.approx(1.0, abs=0.01)
        assert factors.std() == pytest.approx(0.4 / np.sqrt(12), rel=0.05)
    # Mass and inertia factors independent draws.
    masses = np.array([list(s.mass_scale.values()) for s in perturbed]).ravel()
    inertias = np.array([list(s.inertia_scale.values()) for s in perturbed]).ravel()
    assert abs(np.corrcoef(masses, inertias)[0, 1]) < 0.1
    assert perturb_segments(subjects[:2], 0.2, seed=3) == perturbed[:2]
    # One stream from the seed, in subject order: (mass, inertia) x segment per subject.
    stream = np.random.default_rng(3).uniform(0.8, 1.2, size=(3, 2, len(PERTURBED_SEGMENTS)))
    for subject, (mass, inertia) in zip(perturbed[:3], stream, strict=True):
        assert list(subject.mass_scale.values()) == mass.tolist()
        assert list(subject.inertia_scale.values()) == inertia.tolist()
    assert perturb_segments(subjects[:2], 0.2, seed=4) != perturbed[:2]
    assert perturb_segments(subjects[:1], 0.0, seed=3)[0].mass_scale["hat"] == 1.0


@pytest.mark.parametrize("fraction", [-0.01, 1.0])
def test_perturbation_outside_its_range_is_refused(fraction):
    with pytest.raises(PopulationConfigError, match=r"segment_perturbation: must lie in \[0, 1\)"):
        perturb_segments([], fraction, seed=0)


def test_plant_overrides_by_hand(plant_cfg):
    subject = Subject("s07", 1.62, 58.0)
    assert subject.plant_overrides(plant_cfg) == [
        f"plant.subject.mass_kg={58.0 + EXO_KG:.6g}",
        "plant.subject.height_m=1.62",
    ]
    scale = {"hat": 1.1, "pelvis": 0.9, "thigh": 0.8, "shank": 1.2, "foot": 1.0}
    inertia = {"hat": 0.81, "pelvis": 1.21, "thigh": 1.0, "shank": 1.44, "foot": 0.64}
    overrides = Subject("s07", 1.62, 58.0, scale, inertia).plant_overrides(plant_cfg)
    values = dict(o.split("=") for o in overrides)
    body = 0.678 * 1.1 + 2 * (0.100 * 0.8 + 0.0465 * 1.2 + 0.0145 * 1.0)
    assert float(values["plant.segments.hat.mass_fraction"]) == pytest.approx(
        0.678 * 1.1 / body, rel=1e-5
    )
    assert float(values["plant.segments.pelvis.mass_fraction"]) == pytest.approx(
        0.142 * 0.9 / body, rel=1e-5
    )
    assert float(values["plant.segments.shank.mass_fraction"]) == pytest.approx(
        0.0465 * 1.2 / body, rel=1e-5
    )
    # The radius of gyration by sqrt(u_I), so the inertia by u_I.
    assert float(values["plant.segments.hat.gyration_fraction"]) == pytest.approx(
        0.496 * 0.9, rel=1e-5
    )
    assert float(values["plant.segments.shank.gyration_fraction"]) == pytest.approx(
        0.302 * 1.2, rel=1e-5
    )
    assert len(overrides) == 2 + 5 + 5
