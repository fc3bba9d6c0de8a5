# Two commands do everything on a fresh machine: `make demo` and `make test`.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench lint clean

$(BIN)/python:
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet -e '.[test]'
	# an editable install leaves our own modules uncompiled (pip compiles only what it copies);
	# compile them now, so that a machine that writes no bytecode does not recompile every run
	$(BIN)/python -m compileall -q planner scenes tendril_model
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/tendril plan --scene builtin:iss-rack --task attach --method optimal --plots wait --out out/demo
	@echo "demo outputs: out/demo/ (open out/demo/report.html in a browser; the PNGs are there too)"

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	$(BIN)/python -m bench.run_all

lint: $(STAMP)
	$(BIN)/ruff check .

clean:
	rm -rf out build *.egg-info
