# The two commands of the README: `make paper` and `make test`. Both set up what they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
FW_BUILD := build/fw
FW_SAN_BUILD := build/fw-san

.PHONY: setup system-deps venv firmware paper test test-c test-py test-hil lint clean

setup: system-deps venv firmware

system-deps:
	@scripts/install-system-deps.sh

venv: $(VENV)/.installed
$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	@touch $@

firmware: system-deps
	@cmake -S firmware_c -B $(FW_BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	@cmake --build $(FW_BUILD) -j2 >/dev/null
	@echo "firmware: $(FW_BUILD)/forcehil-fw"

# The paper suite end to end over real SocketCAN (host vcan, or the VM where there is none).
paper: setup
	$(PY) -m hil.cli suite paper --out runs/paper

test: setup lint test-c test-py test-hil

lint:
	$(PY) -m ruff check .
	$(PY) -m protocols.codegen --check

test-c: system-deps
	cmake -S firmware_c -B $(FW_BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build $(FW_BUILD) -j2 >/dev/null
	ctest --test-dir $(FW_BUILD) --output-on-failure
	cmake -S firmware_c -B $(FW_SAN_BUILD) -DCMAKE_BUILD_TYPE=Debug -DFORCEHIL_SANITIZE=ON >/dev/null
	cmake --build $(FW_SAN_BUILD) -j2 >/dev/null
	ctest --test-dir $(FW_SAN_BUILD) --output-on-failure

test-py: venv
	$(PY) -m pytest -q -m "not hil" tests

# HIL tests need vcan: natively where the kernel has it, else inside the VM.
test-hil: venv firmware
	$(PY) -m hil.vcan prepare
	$(PY) -m hil.predictions scenarios
	$(PY) -m hil.vcan exec --interfaces 4 -- $(PY) -m pytest -q -m hil -p no:cacheprovider tests

clean:
	rm -rf build runs $(VENV)
