# The two commands of a fresh machine:
#   make rig    simulate, record and compare on the default steel preset (about 15 s)
#   make test   mypy, then the test suite (about 5 minutes)
# Both create .venv (pinned ROS 2 Kilted wheels from PyPI, see requirements.txt) on first use.

PY ?= python3.11
VENV ?= .venv
export AMENT_PREFIX_PATH := $(abspath $(VENV))
export PATH := $(abspath $(VENV))/bin:$(PATH)
export MPLBACKEND := Agg

.PHONY: rig test bench install clean

$(VENV)/.deps: requirements.txt constraints.txt
	@command -v $(PY) >/dev/null || { echo "need $(PY) (ROS 2 Kilted wheels are built for CPython 3.11)"; exit 1; }
	$(PY) -m venv $(VENV)
	$(VENV)/bin/pip install -q --upgrade pip
	$(VENV)/bin/pip install -q -r requirements.txt -c constraints.txt
	touch $@

$(VENV)/.installed: $(VENV)/.deps setup.py setup.cfg package.xml $(shell find fourbar_rig config launch scripts -type f 2>/dev/null)
	rm -rf build *.egg-info   # a stale build/lib would put removed modules into the wheel
	$(VENV)/bin/pip uninstall -q -y fourbar_rig 2>/dev/null || true
	$(VENV)/bin/pip install -q --no-deps .
	$(VENV)/bin/python setup.py -q build_ext --inplace   # the C kernels for the source tree
	rm -rf build *.egg-info
	touch $@

install: $(VENV)/.installed

rig: install
	$(VENV)/bin/fourbar-rig rig

test: install
	$(VENV)/bin/mypy --config-file setup.cfg
	$(VENV)/bin/python -m pytest -q -p no:cacheprovider test

bench: install
	$(VENV)/bin/python bench/run_all.py $(BENCH_ARGS)

clean:
	rm -rf $(VENV) build *.egg-info
