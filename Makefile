# Two commands on a fresh Debian 12 machine: `make demo` and `make test`.
# Each installs what it needs once (stamp files), and nothing the second time.
SHELL := /bin/bash
VENV := .venv
PY := $(VENV)/bin/python
APT_PACKAGES := python3-dolfinx python3-gmsh python3-petsc4py python3-slepc4py \
	python3-mpi4py python3-h5py python3-pytest python3-pytest-xdist python3-matplotlib python3-meshio \
	python3-rich python3-numba python3-pil python3-venv libopenblas0-pthread openmpi-bin \
	calculix-ccx
# from PyPI, without their dependencies (Debian's numpy, scipy and matplotlib serve them): the
# Nastran reader of the FE import (pyNastran reads BDF and OP4 files beside numpy 1.24)
PYPI_PACKAGES := pyNastran==1.4.1 cpylog==1.6.0 docopt-ng==0.9.0 colorama==0.4.6
APT_STAMP := $(VENV)/.apt-installed
INSTALL_STAMP := $(VENV)/.installed

.PHONY: setup demo test test-slow test-mpi bench clean

setup: $(INSTALL_STAMP)

# apt as root, through sudo otherwise; without apt, the list of Debian packages to install.
# No recommended packages (documentation, the gmsh GUI, Sphinx); dpkg without fsync per file.
# numba (and scipy) first: the demo's solver kernels (~1 min of compile, cached in
# multibody/kernels/__pycache__) and the reduce stage's (preprocess/compile_ahead.py) compile while
# apt installs the rest (multibody/compile_ahead.py; `ffrf demo`'s scene).
SUDO := $(if $(filter 0,$(shell id -u)),,sudo)
APT_INSTALL := $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
	-o Dpkg::Options::=--force-unsafe-io
APT_FIRST := python3-numba python3-scipy libopenblas0-pthread
DEMO_SCENE := scenes/flexible_pendulum.toml
$(APT_STAMP): Makefile
	@if ! dpkg -s $(APT_PACKAGES) >/dev/null 2>&1; then \
		if ! command -v apt-get >/dev/null 2>&1; then \
			echo "ffrf needs Debian 12's packages: $(APT_PACKAGES)" >&2; \
			echo "apt-get is not on this machine: install their equivalents, then run make again" >&2; exit 1; \
		fi; \
		if [ -n "$(SUDO)" ] && ! command -v sudo >/dev/null 2>&1; then \
			echo "installing Debian's packages needs root: run 'make setup' as root, or install sudo;" >&2; \
			echo "as root: apt-get install --no-install-recommends $(APT_PACKAGES)" >&2; exit 1; \
		fi; \
		echo "installing Debian's FEniCSx stack (about a minute and a half)"; \
		$(SUDO) apt-get update -q && $(APT_INSTALL) $(APT_FIRST) || exit 1; \
		echo "compiling the demo's solver kernels in the background meanwhile"; \
		(export PYTHONPATH=.; nice -n 19 /usr/bin/python3 -m multibody.compile_ahead $(DEMO_SCENE); \
		 nice -n 19 /usr/bin/python3 -m preprocess.compile_ahead) >/dev/null 2>&1 & \
		$(APT_INSTALL) $(APT_PACKAGES); status=$$?; wait; exit $$status; \
	fi
	@mkdir -p $(VENV) && touch $@

$(INSTALL_STAMP): $(APT_STAMP) pyproject.toml constraints.txt Makefile
	@test -x $(PY) || /usr/bin/python3 -m venv --system-site-packages $(VENV)
	$(PY) -m pip install -q --no-build-isolation --no-deps -c constraints.txt --config-settings editable_mode=compat -e .
	$(PY) -m pip install -q --no-deps $(PYPI_PACKAGES)
	$(PY) -c "import numpy, scipy, h5py, numba, mpi4py, petsc4py, slepc4py, dolfinx, gmsh, matplotlib, meshio, ffrf"
	@touch $@

demo: $(INSTALL_STAMP)
	$(VENV)/bin/ffrf demo

# The tests run in one worker process per core (pytest-xdist, up to 4), each test file in one
# worker (its module fixtures built once); `TEST_WORKERS=0 make test` runs them in this process.
TEST_WORKERS ?= $(shell n=$$(nproc); echo $$(( n < 4 ? n : 4 )))
PYTEST := $(PY) -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

test: $(INSTALL_STAMP)
	$(PYTEST)

test-slow: $(INSTALL_STAMP)
	$(PYTEST) -m slow

bench: $(INSTALL_STAMP)
	$(PY) bench/preprocess_scaling.py

clean:
	rm -rf build results .pytest_cache
