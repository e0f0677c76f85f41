# jumplab: set-up, demo, tests, benchmarks. Every target installs what it needs first.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
KERNEL := $(VENV)/.kernel-compiled
STUDY  ?= sample_data/study.toml
OUT    ?= out

JOBS   ?= 2
# One target per stage: each runs the study up to that stage. The orchestrator's content-hash
# cache makes them incremental: after a change only the stale stages rerun.
STAGE_TARGETS := ingest align com sync events landings torque report_session \
                 stiffness clusters domain classify control torques report

.PHONY: install demo test lint bench clean study $(STAGE_TARGETS)

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	@touch $(STAMP)

# The stable-domain kernel (numba) is compiled here, once per installation, into a cache folder
# inside $(VENV) (pipeline.model.batch.kernel_cache_dir), so that no run pays for compiling;
# redone only when the kernel's source changes.
$(KERNEL): $(STAMP) pipeline/model/batch.py pipeline/model/controllers.py
	$(BIN)/python -c 'from pipeline.model.batch import warm_cache; warm_cache()'
	@touch $(KERNEL)

install: $(STAMP) $(KERNEL)

# The whole pipeline on the sample study; prints where the reports are.
demo: install
	$(BIN)/jumplab study $(STUDY) --out $(OUT) --jobs $(JOBS)
	@echo "demo: processed $(STUDY); every stage's tables and figures are under $(OUT)/;" \
	  "the study and session reports are the PDFs named above"

$(STAGE_TARGETS): install
	$(BIN)/jumplab study $(STUDY) --out $(OUT) --jobs $(JOBS) --until $@

study: install
	$(BIN)/jumplab study $(STUDY) --out $(OUT) --jobs $(JOBS)

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -q -n 2

bench: install
	$(BIN)/python -m bench

clean:
	rm -rf $(OUT) .pytest_cache .ruff_cache
