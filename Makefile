# sts_repro: every stage is `python -m pipelines.<stage>` with Hydra overrides in ARGS.
#   make reproduce                      # reference -> train -> tune -> evaluate -> sweep -> uncertainty -> report
#   make smoke                          # every stage at a tiny budget into artifacts/smoke/
#   make evaluate ARGS="controller=pid controller.kp.hip=250"
PYTHON_BOOT ?= python3.11
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
ARGS ?=
RRD ?= artifacts/rerun/evaluate.rrd
WEB ?= 0
WEB_PORT ?= 9090
GRPC_PORT ?= 9876
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: reproduce smoke reference train train-population tune evaluate sweep uncertainty report bench units view test mutation lint clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON_BOOT) >/dev/null 2>&1 || { echo "error: $(PYTHON_BOOT) not found (set PYTHON_BOOT=...)"; exit 1; }
	test -x $(PY) || $(PYTHON_BOOT) -m venv $(VENV)
	$(PY) -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

reference: $(STAMP)
	$(PY) -m pipelines.reference $(ARGS)

train: $(STAMP)
	$(PY) -m pipelines.train $(ARGS)

train-population: $(STAMP)
	$(PY) -m pipelines.train_population $(ARGS)

tune: $(STAMP)
	$(PY) -m pipelines.tune $(ARGS)

evaluate: $(STAMP)
	$(PY) -m pipelines.evaluate $(ARGS)

sweep: $(STAMP)
	$(PY) -m pipelines.sweep --multirun $(ARGS)

uncertainty: $(STAMP)
	$(PY) -m pipelines.uncertainty --multirun $(ARGS)

report: $(STAMP)
	$(PY) -m pipelines.report $(ARGS)

units: $(STAMP)
	$(PY) -m pipelines.units $(ARGS)

bench: $(STAMP)
	$(PY) -m pipelines.bench $(ARGS)

reproduce: $(STAMP)
	$(PY) -m pipelines.reproduce $(ARGS)

smoke: $(STAMP)
	$(PY) -m pipelines.smoke $(ARGS)

# WEB=1: rerun's web viewer over HTTP (WEB_PORT) with the recording on its gRPC server
# (GRPC_PORT), for a headless server: over SSH forward both ports
# (ssh -L 9090:localhost:9090 -L 9876:localhost:9876 <host>) and open the URL locally.
view: $(STAMP)
ifeq ($(WEB),1)
	@echo "rerun web viewer on $(RRD): open http://localhost:$(WEB_PORT)/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A$(GRPC_PORT)%2Fproxy (Ctrl-C stops it)"
	$(VENV)/bin/rerun --serve-web --web-viewer-port $(WEB_PORT) --port $(GRPC_PORT) $(RRD)
else
	$(VENV)/bin/rerun $(RRD)
endif

# Random order (pytest-randomly prints its seed in the header; replay an order with
# ARGS="--randomly-seed=<seed>") on two workers (pytest-xdist).
test: $(STAMP)
	$(PY) -m pytest -p randomly -n 2 $(ARGS)

# mutmut 3 on the decision code, one target at a time (pipelines/mutation.py); not part of
# `make test`. Writes artifacts/mutation/summary.md; ARGS="claims" runs one target.
mutation: $(STAMP)
	$(PY) -m pipelines.mutation $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	find artifacts -mindepth 1 ! -name README.md -exec rm -rf {} +
	rm -rf outputs multirun .pytest_cache .ruff_cache
