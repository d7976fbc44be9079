# The two commands of the README: `make paper` and `make test`. Both set up what they need.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
FW_BUILD := build/fw
FW_SAN_BUILD := build/fw-san
FW_CLANG_BUILD := build/fw-clang
FUZZ_BUILD := build/fuzz
MCU_BUILD := build/mcu
MCU_PORT := firmware_c/port/stm32g474
FUZZ_SECONDS ?= 600

.PHONY: test-lab setup system-deps venv firmware paper test test-c test-py test-hil lint clean \
	static fuzz-build fuzz-smoke fuzz bench mcu test-mcu mcu-tick design-figures test-wheel docs

setup: system-deps venv firmware

system-deps:
	@scripts/install-system-deps.sh

venv: $(VENV)/.installed
$(VENV)/.installed: pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	@touch $@

firmware: system-deps
	@cmake -S firmware_c -B $(FW_BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	@cmake --build $(FW_BUILD) -j2 >/dev/null
	@echo "firmware: $(FW_BUILD)/forcehil-fw"

# The paper suite end to end over real SocketCAN (host vcan, or the VM where there is none).
paper: setup
	$(PY) -m hil.cli suite paper --out runs/paper

# every stage in turn, each one's time printed (scripts/timed-make.sh)
TEST_STAGES := setup lint docs static test-c test-mcu fuzz-smoke test-py test-wheel test-hil
test:
	@scripts/timed-make.sh "$(MAKE)" $(TEST_STAGES)

lint:
	$(PY) -m ruff check .
	$(PY) -m protocols.codegen --check

test-c: system-deps
	cmake -S firmware_c -B $(FW_BUILD) -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build $(FW_BUILD) -j2 >/dev/null
	ctest --test-dir $(FW_BUILD) --output-on-failure -j2
	cmake -S firmware_c -B $(FW_SAN_BUILD) -DCMAKE_BUILD_TYPE=Debug -DFORCEHIL_SANITIZE=ON >/dev/null
	cmake --build $(FW_SAN_BUILD) -j2 >/dev/null
	ctest --test-dir $(FW_SAN_BUILD) --output-on-failure -j2
	cmake -S firmware_c -B $(FW_CLANG_BUILD) -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=Debug >/dev/null
	cmake --build $(FW_CLANG_BUILD) -j2 >/dev/null
	ctest --test-dir $(FW_CLANG_BUILD) --output-on-failure -j2

# The STM32G474 port (firmware_c/port/stm32g474): bootloader and application images with
# their size and stack budgets (the build fails above them); its tests under QEMU.
mcu: system-deps venv
	cmake -S $(MCU_PORT) -B $(MCU_BUILD) -DCMAKE_BUILD_TYPE=Release \
	  -DCMAKE_TOOLCHAIN_FILE=$(CURDIR)/$(MCU_PORT)/toolchain-arm-none-eabi.cmake \
	  -DFORCEHIL_PRODUCTION=OFF -DFH_PYTHON=$(CURDIR)/$(PY) >/dev/null
	cmake --build $(MCU_BUILD) -j2

test-mcu: mcu
	ctest --test-dir $(MCU_BUILD) --output-on-failure -j2

# The tick budget: instructions of one control tick on the Cortex-M4 under QEMU (one
# virtual ns per instruction), and the cycle estimate at 170 MHz against 55.6 and 100 us
mcu-tick: mcu
	qemu-system-arm -M mps2-an386 -cpu cortex-m4 -nographic -monitor none -serial none \
	  -semihosting-config enable=on,target=native -icount shift=0 \
	  -kernel $(MCU_BUILD)/test/tick_bench

# cppcheck on the hand-written firmware sources (generated code and tests excluded)
static: system-deps
	cppcheck --quiet --error-exitcode=1 --std=c99 --enable=warning,portability,performance \
	  --inline-suppr --suppress=missingIncludeSystem \
	  -I firmware_c/common -I firmware_c/core -I firmware_c/proto -I firmware_c/proto/gen \
	  -I firmware_c/port -I firmware_c/app -I firmware_c/boot \
	  -i firmware_c/proto/gen -i firmware_c/fuzz \
	  firmware_c/common firmware_c/core firmware_c/proto firmware_c/app firmware_c/boot \
	  firmware_c/port

# libFuzzer harnesses (firmware_c/fuzz/): fuzz-smoke ~20 s each (CI), fuzz FUZZ_SECONDS each
fuzz-build: system-deps
	cmake -S firmware_c -B $(FUZZ_BUILD) -DCMAKE_C_COMPILER=clang -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DFORCEHIL_FUZZ=ON >/dev/null
	cmake --build $(FUZZ_BUILD) -j2 --target fuzz_drive_frames fuzz_isotp fuzz_uds \
	  fuzz_image_header >/dev/null

fuzz-smoke: fuzz-build
	firmware_c/fuzz/run.sh $(FUZZ_BUILD) 20 2

fuzz: fuzz-build
	firmware_c/fuzz/run.sh $(FUZZ_BUILD) $(FUZZ_SECONDS) 2

test-py: venv
	$(PY) -m pytest -q -rs -m "not hil" tests

# The manual (mkdocs.yml): a broken link or anchor fails the build
docs: venv
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build  # not -q: it hides the warnings strict fails on

# The built wheel in a fresh venv, outside the repository: a SIL run of a shipped
# scenario, its trace verified, the example project's tests (examples/pytest-project)
test-wheel: venv
	PYTHON=$(PY) scripts/check-wheel.sh

# labgrid places in the VM: a coordinator, two exporters, Table 1 across both places
test-lab: venv firmware
	$(PY) -m hil.vcan prepare
	$(PY) -m hil.predictions scenarios
	$(PY) -m hil.vcan exec --interfaces 4 -- $(PY) -m pytest -q -rs -m lab -p no:cacheprovider tests

# HIL tests run in the VM (where the kernel has vcan too: the two emulated SJA1000 controllers,
# can0 and can1 beside the vcans, are QEMU's; tests/hil/test_emulated_controllers.py); the 20
# slowest are printed at the end, so that CI's log says where its time went.
test-hil: venv firmware
	$(PY) -m hil.vcan prepare
	$(PY) -m hil.predictions scenarios
	$(PY) -m hil.flash.fwbuild 1.0.0 2.0.0 3.0.0 >/dev/null  # flash test images, built here, not under TCG
	$(PY) -m hil.vcan exec --interfaces 4 --can-controllers 2 -- $(PY) -m pytest -q -rs --durations 20 -m "hil and not lab" -p no:cacheprovider tests

# The performance figures (bench/): prints them, writes bench/results.json. `firmware`
# builds what they run: the firmware, the SIL and lockstep libraries, lockstep_peer.
bench: setup
	$(PY) -m bench

clean:
	rm -rf build runs $(VENV)

# The figures of docs/design.md, drawn by `hil design` itself
design-figures: venv firmware
	$(PY) -m hil.cli design scenarios/design/table2.toml --out build/design_table2
	cp build/design_table2/stability_map.png build/design_table2/margins.png \
	  build/design_table2/envelopes.png docs/design/
