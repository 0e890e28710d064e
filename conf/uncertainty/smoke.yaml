# `make smoke`'s study (pipelines/smoke.py): every axis of conf/uncertainty/default.yaml at
# one level (its least neutral but one), on one or two subjects, every controller; the
# population-trained scheduler at its one smoke seed. Checks that each axis runs, not what
# it finds.
defaults:
  - default
  - _self_

population:
  size: 2

controllers:
  - {name: pid, overrides: []}
  - {name: lqr, overrides: []}
  - {name: smc, overrides: []}
  - {name: smc_oracle, overrides: ['+controller@controllers.smc_oracle=smc_oracle']}
  - {name: mfac, overrides: []}
  - {name: proposed, overrides: []}
  - name: proposed_population
    overrides:
      - '+controller@controllers.proposed_population=proposed_population'
      - 'controllers.proposed_population.scheduler.seeds=[0]'

axes:
  population:
    subjects: 2
    levels:
      - {name: segments_20pct, overrides: [], segment_perturbation: 0.2}
  friction:
    subjects: 1
    levels:
      - {name: geared, overrides: [friction=geared]}
  sensing:
    subjects: 1
    levels:
      - {name: noisy, overrides: [sensing=noisy]}
  actuation:
    subjects: 1
    levels:
      - {name: delay_5ms, overrides: [actuation=delay_5ms]}
  human:
    subjects: 1
    levels:
      - {name: assist_25, overrides: [human=assist_25]}
  disturbance:
    subjects: null
    levels:
      - {name: hip_both_50nm, overrides: [disturbance.joint=hip, disturbance.magnitude_nm=50, 'disturbance.sides=[right,left]']}
