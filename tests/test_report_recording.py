"""The report's finding on the 10 s normalisation states the recording's own numbers."""

import pytest

from sts_repro.reference.recorded import recording_references
from sts_repro.report.recording import normalisation_section

from .conftest import SHARED_DATA, compose_config

RECORDING_MOT = SHARED_DATA / "STS1_first_rise.mot"


@pytest.mark.slow
@pytest.mark.skipif(not RECORDING_MOT.is_file(), reason=f"recording absent: {RECORDING_MOT}")
def test_the_finding_states_the_shared_recordings_balance_at_10_s():
    cfg = compose_config("report", f"recording.opensim.path={RECORDING_MOT}")
    assert cfg.recording.duration_s == 10.0  # the paper's normalisation
    text = normalisation_section(cfg.recording, cfg.plant)
    _, (rise,) = recording_references({"reference": cfg.recording, "plant": cfg.plant})
    row = rise.row()
    assert not row["balanceable"]  # the shared rise, stretched to 10 s
    assert f"outside the soles for {row['cop_outside_s']:.2f} s" in text
    assert f"at most {100 * row['cop_outside_max_m']:.1f} cm" in text
    assert f"{100 * row['com_behind_heel_m']:.1f} cm behind the heels" in text
    assert "not balanceable" in text and "property of the paper's method" in text


def test_a_missing_recording_is_stated_not_evaluated(tmp_path):
    cfg = compose_config("report", f"recording.opensim.path={tmp_path / 'none.mot'}")
    text = normalisation_section(cfg.recording, cfg.plant)
    assert f"Not evaluated: the recording `{tmp_path / 'none.mot'}` was not found." in text
