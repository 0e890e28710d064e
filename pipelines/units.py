"""`make units`: every benchmark controller with its error signals in degrees and in radians.

The paper does not say in which unit its gains act: the same gains read in degrees are
57.3 times stiffer than read in radians. This measures both on the plant and writes
``<evaluation_dir>/units.md`` and ``units.csv`` for docs/reproduction-notes.md.
Overrides as for `make evaluate`.
"""

import hydra
import pandas as pd
from omegaconf import DictConfig

from pipelines._stage import run_stage
from sts_repro.artifacts import write_csv, write_text
from sts_repro.evaluation.metrics import rollout_metrics
from sts_repro.joints import JOINTS
from sts_repro.report.tables import markdown_table
from sts_repro.runs.controller import run_controller
from sts_repro.runs.subject import load_stage_reference

UNITS = ("deg", "rad")
HEADER = (
    "controller",
    "error unit",
    "RMSE hip / knee / ankle (deg)",
    "RMS torque hip / knee / ankle (Nm)",
    "diverged",
)


def run(cfg: DictConfig) -> dict:
    reference = load_stage_reference(cfg)
    rows = []
    for name, controller_cfg in cfg.controllers.items():
        if controller_cfg.get("scheduler") is not None:
            continue  # the TD3 policy was trained with one unit
        for unit in UNITS:
            node = controller_cfg.copy()
            node.error_unit = unit
            (rollout,) = run_controller(cfg, node, reference)
            for row in rollout_metrics(rollout):
                rows.append({"error_unit": unit, **row, "controller": name})
    frame = pd.DataFrame(rows).drop(columns="seed")  # no controller here has seeds
    out_dir = cfg.paths.evaluation_dir
    write_csv(f"{out_dir}/units.csv", frame)
    table = []
    for (name, unit), group in frame.groupby(["controller", "error_unit"], sort=False):
        joints = group.set_index("joint")
        rmse = " / ".join(f"{joints.loc[j, 'rmse_deg']:.3f}" for j in JOINTS)
        torque = " / ".join(f"{joints.loc[j, 'rms_torque_nm']:.1f}" for j in JOINTS)
        when = joints["diverged_time_s"].iloc[0]
        diverged = f"yes, at {when:.2f} s" if joints["diverged"].iloc[0] else "no"
        table.append([name, unit, rmse, torque, diverged])
    markdown = markdown_table(HEADER, table, left=2, text=(len(HEADER) - 1,))
    write_text(f"{out_dir}/units.md", markdown)
    print(markdown)
    return {"units": frame}


@hydra.main(config_path="../conf", config_name="evaluate", version_base=None)
def main(cfg: DictConfig) -> None:
    run_stage("units", run, cfg, f"{cfg.paths.evaluation_dir}/units_timing")


if __name__ == "__main__":
    main()
