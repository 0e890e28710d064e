# The uncertainty study (`make uncertainty`, sts_repro/stages/uncertainty.py): every axis
# is a list of levels, every level a name and a list of Hydra overrides applied to the
# closed loop's config (conf/uncertainty.yaml, which is the evaluation's). A cell is one
# rollout: axis x level x controller x subject (x TD3 seed).
defaults:
  - /schema/uncertainty@_here_   # the keys and their types: sts_repro/config/uncertainty.py
  - /population@population: nhanes
  - _self_

axis: null           # the job's axis, a key of `axes` (the multirun sweeps it)
controller: null     # the job's controller, a name in `controllers` (the multirun sweeps it)
out_dir: ${paths.artifacts_dir}/uncertainty
series_rate_hz: 100.0   # rate of the time series each cell's .npz keeps (metrics use every tick)

# The adult population: conf/population/nhanes.yaml (30 subjects, seed 2026).

# A run fails when it diverges (evaluation.error_bound_deg) or a joint's RMSE exceeds this.
failure:
  rmse_bound_deg: 2.0

# The verdict per axis (sts_repro/report/uncertainty.py): `proposed` beats a baseline at a
# level when it fails less often, or as often with a lower median RMSE and a median torque
# step (mean |delta tau| per tick) no larger; the thesis holds on the axis when it beats
# every baseline at no fewer than `level_fraction` of the axis's levels.
verdict:
  proposed: proposed
  baselines: [smc, lqr]
  level_fraction: 0.5
  # The scheduler trained over a population (`make train-population`) against `proposed`,
  # by the same rule (null: not compared).
  randomised: proposed_population

# The controllers: the paper's five, SMC with the plant's own model as a labelled upper
# bound, the proposed one over its TD3 seeds (controllers.proposed.scheduler.seeds), and
# the proposed one trained over a population (`make train-population`, its own seeds).
# A controller not in `controllers` is added by its overrides.
controllers:
  - {name: pid, overrides: []}
  - {name: lqr, overrides: []}
  - {name: smc, overrides: []}
  - {name: smc_oracle, overrides: ['+controller@controllers.smc_oracle=smc_oracle']}
  - {name: mfac, overrides: []}
  - {name: proposed, overrides: []}
  - {name: proposed_population, overrides: ['+controller@controllers.proposed_population=proposed_population']}

# subjects: null = the nominal subject (plant.subject) only; n = the first n of the
# sampled population. A level's `segment_perturbation` (a fraction) perturbs each
# subject's segment masses and inertias.
axes:
  population:
    subjects: 30
    levels:
      - {name: sampled, overrides: []}
      - {name: segments_20pct, overrides: [], segment_perturbation: 0.2}
  # The closed loop's uncertainty models: each level is an option of its config group
  # (conf/friction/, conf/sensing/, conf/actuation/, conf/human/; their values and sources
  # are in those files).
  friction:
    subjects: 3
    levels:
      - {name: none, overrides: [friction=none]}
      - {name: quasi_direct, overrides: [friction=quasi_direct]}
      - {name: geared, overrides: [friction=geared]}
      - {name: harmonic_drive, overrides: [friction=harmonic_drive]}
  sensing:
    subjects: 3
    levels:
      - {name: ideal, overrides: [sensing=ideal]}
      - {name: encoder_4096, overrides: [sensing=encoder_4096]}
      - {name: encoder_1024, overrides: [sensing=encoder_1024]}
      - {name: noisy, overrides: [sensing=noisy]}
  actuation:
    subjects: 3
    levels:
      - {name: ideal, overrides: [actuation=ideal]}
      - {name: delay_2ms, overrides: [actuation=delay_2ms]}
      - {name: delay_5ms, overrides: [actuation=delay_5ms]}
      - {name: delay_10ms, overrides: [actuation=delay_10ms]}
      - {name: bandwidth_60hz, overrides: [actuation=bandwidth_60hz]}
      - {name: bandwidth_20hz, overrides: [actuation=bandwidth_20hz]}
  human:
    subjects: 3
    levels:
      - {name: passive, overrides: [human=passive]}
      - {name: assist_25, overrides: [human=assist_25]}
      - {name: assist_50, overrides: [human=assist_50]}
  # Disturbances to failure: a constant torque from t = disturbance.start_s for
  # disturbance.duration_s on one joint, one leg or both, on a ladder from the top of the
  # paper's 0-12 N m grid (`make sweep`, Table 10) up to the joint's torque limit.
  disturbance:
    subjects: null
    levels:
      - {name: hip_right_12nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=12, 'disturbance.sides=[right]']}
      - {name: hip_right_25nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=25, 'disturbance.sides=[right]']}
      - {name: hip_right_50nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=50, 'disturbance.sides=[right]']}
      - {name: hip_right_100nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=100, 'disturbance.sides=[right]']}
      - {name: hip_right_200nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=200, 'disturbance.sides=[right]']}
      - {name: hip_both_12nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=12, 'disturbance.sides=[right,left]']}
      - {name: hip_both_25nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=25, 'disturbance.sides=[right,left]']}
      - {name: hip_both_50nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=50, 'disturbance.sides=[right,left]']}
      - {name: hip_both_100nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=100, 'disturbance.sides=[right,left]']}
      - {name: hip_both_200nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=200, 'disturbance.sides=[right,left]']}
      - {name: knee_right_12nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=12, 'disturbance.sides=[right]']}
      - {name: knee_right_25nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=25, 'disturbance.sides=[right]']}
      - {name: knee_right_50nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=50, 'disturbance.sides=[right]']}
      - {name: knee_right_100nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=100, 'disturbance.sides=[right]']}
      - {name: knee_right_200nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=200, 'disturbance.sides=[right]']}
      - {name: knee_both_12nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=12, 'disturbance.sides=[right,left]']}
      - {name: knee_both_25nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=25, 'disturbance.sides=[right,left]']}
      - {name: knee_both_50nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=50, 'disturbance.sides=[right,left]']}
      - {name: knee_both_100nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=100, 'disturbance.sides=[right,left]']}
      - {name: knee_both_200nm, overrides: [disturbance.joint=knee, disturbance.magnitude_nm=200, 'disturbance.sides=[right,left]']}
      - {name: ankle_right_12nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=12, 'disturbance.sides=[right]']}
      - {name: ankle_right_25nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=25, 'disturbance.sides=[right]']}
      - {name: ankle_right_50nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=50, 'disturbance.sides=[right]']}
      - {name: ankle_right_100nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=100, 'disturbance.sides=[right]']}
      - {name: ankle_right_120nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=120, 'disturbance.sides=[right]']}
      - {name: ankle_both_12nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=12, 'disturbance.sides=[right,left]']}
      - {name: ankle_both_25nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=25, 'disturbance.sides=[right,left]']}
      - {name: ankle_both_50nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=50, 'disturbance.sides=[right,left]']}
      - {name: ankle_both_100nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=100, 'disturbance.sides=[right,left]']}
      - {name: ankle_both_120nm, overrides: [disturbance.joint=ankle, disturbance.magnitude_nm=120, 'disturbance.sides=[right,left]']}
