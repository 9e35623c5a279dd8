# The README's two commands. Both set up .venv (and the Debian tools the tests
# drive) on a fresh machine, and only redo that when pyproject.toml changes.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
KERNELS := $(VENV)/.kernels
# sources of the numba kernels: their cached machine code is rebuilt when one changes
KERNEL_SRC := $(shell grep -rl --include='*.py' 'numba' aerial_ldp)
SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
# Debian tools the tests compare against or drive: GeographicLib's CartConvert
# (geodesy reference), Chromium (the HTML report is opened headless) and QGIS
# (the Processing plugin runs in qgis_process, and its desktop under Xvfb).
DEB_TOOLS := geographiclib-tools chromium qgis python3-qgis xvfb
QGIS_ZIP  ?= dist/aerial_ldp_qgis.zip

.PHONY: demo test sysdeps venv clean qgis-plugin

venv: $(KERNELS)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test,bench]'
	touch $(STAMP)

# compile the numba kernels now (cache=True: into aerial_ldp's __pycache__), so the
# first frame does not (docs/georef.md, "No cold start")
$(KERNELS): $(STAMP) $(KERNEL_SRC)
	$(BIN)/python -m aerial_ldp.georef.warmup
	touch $(KERNELS)

sysdeps:
	@if ! command -v CartConvert >/dev/null || ! command -v chromium >/dev/null || \
	    ! command -v qgis_process.bin >/dev/null || ! command -v xvfb-run >/dev/null; then \
	  echo "installing Debian packages: $(DEB_TOOLS)"; \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq $(DEB_TOOLS); \
	fi

demo: $(KERNELS)
	$(BIN)/python -m pipelines.demo $(DEMO_ARGS)

test: $(KERNELS) sysdeps
	$(BIN)/python -m pytest -n 2 $(PYTEST_ARGS)

qgis-plugin:
	$(PYTHON) qgis/build_zip.py $(QGIS_ZIP)

clean:
	rm -rf $(VENV) build *.egg-info
