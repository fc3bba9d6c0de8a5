# Two commands do everything on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean firmware

$(BIN)/python:
	$(PY) -m venv $(VENV)
	@$(BIN)/pip install --quiet --upgrade pip > $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)

# pip's output (and setuptools' build warnings) go to .venv/install.log, shown only if it fails.
# An editable install leaves our own modules uncompiled (pip compiles only what it copies);
# compileall does it, so that a machine that writes no bytecode does not recompile every run.
$(STAMP): $(BIN)/python pyproject.toml
	@echo "installing tendril-planner and its dependencies into $(VENV) (a few minutes the first time; log: $(VENV)/install.log)"
	@$(BIN)/pip install --quiet -e '.[test]' > $(VENV)/install.log 2>&1 || (cat $(VENV)/install.log; exit 1)
	@$(BIN)/python -m compileall -q planner scenes tendril_model
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/tendril plan --scene builtin:iss-rack --task attach --method optimal --plots wait --out out/demo
	@echo "demo outputs: out/demo/ (open out/demo/report.html in a browser; the PNGs are there too)"

test: $(STAMP)
	$(BIN)/ruff check .
	$(MAKE) -C firmware test
	$(BIN)/python -m pytest -q

# the firmware core: host library and unit tests, the Cortex-M3 (Due) image with its size report,
# the unit tests on QEMU mps2-an385 (needs gcc-arm-none-eabi, libnewlib-arm-none-eabi, qemu-system-arm)
firmware:
	$(MAKE) -C firmware all

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	$(BIN)/python -m bench.run_all

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf out build *.egg-info firmware/build
