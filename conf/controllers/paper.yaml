# The paper's five controllers (Table 8), each from its conf/controller file.
defaults:
  - /controller@pid: pid
  - /controller@lqr: lqr
  - /controller@smc: smc
  - /controller@mfac: mfac
  - /controller@proposed: proposed
