# pfmocap — set-up, tests and benchmarks.  `make test` from a fresh clone does everything.
PYTHON ?= python3
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: install install-bench install-blender test test-all fuzz demo-real bench bench-smc bench-kinematics bench-retarget bench-body bench-render bench-likelihood bench-compile bench-init bench-frame bench-scaling bench-speed bench-batch bench-opensim bench-tracking bench-real-frame bench-real-footage bench-demo-tracking demo lint clean

install: $(STAMP)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $(STAMP)

$(VENV)/.bench-installed: $(STAMP)
	$(PY) -m pip install --quiet -e '.[test,bench]'
	touch $@

install-bench: $(VENV)/.bench-installed

# Blender's Python for the .blend export and its test: bpy (PyPI, Python 3.11) wants
# numpy < 2, so it lives in its own venv; where it cannot be installed the test skips
BLENDER_VENV ?= .venv-blender
BLENDER_STAMP := $(BLENDER_VENV)/.installed

$(BLENDER_STAMP):
	( $(PYTHON) -m venv $(BLENDER_VENV) && \
	  $(BLENDER_VENV)/bin/python -m pip install --quiet 'bpy==5.0.1' && touch $@ ) || \
	  echo "warning: bpy could not be installed; the .blend test will skip"

install-blender: $(BLENDER_STAMP)

# two workers, one a core, a test file each (its module fixtures built once): from a fresh
# clone 14.0 min against 19.2 in one process (2026-12-20), numba's first compile included
TEST_WORKERS ?= 2

test: install install-blender
	PFMOCAP_BLENDER_PYTHON=$$( [ -f $(BLENDER_STAMP) ] && echo $(CURDIR)/$(BLENDER_VENV)/bin/python ) \
		$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile

demo: install  # the whole system on shipped data, in a few minutes: see demo/report.html
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(VENV)/bin/pfmocap demo --out demo --overwrite

demo-real: install  # the same on shipped real footage (Pose2Sim's demo): see demo-real/report.html
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(VENV)/bin/pfmocap demo --real --out demo-real --overwrite

test-all: install install-blender
	PFMOCAP_BLENDER_PYTHON=$$( [ -f $(BLENDER_STAMP) ] && echo $(CURDIR)/$(BLENDER_VENV)/bin/python ) \
		$(PY) -m pytest -n $(TEST_WORKERS) --dist loadfile -m ''

fuzz: install  # the long round: 10,000 damaged inputs to each of the 17 readers (~8 min)
	rm -f .fuzz.log
	PFMOCAP_FUZZ_LOG=$(CURDIR)/.fuzz.log PFMOCAP_FUZZ_INPUTS=$${PFMOCAP_FUZZ_INPUTS:-10000} \
		$(PY) -m pytest tests/fuzz -m fuzz -q -n $(TEST_WORKERS) -p no:cacheprovider; \
		status=$$?; sort -k8 .fuzz.log; \
		awk '{n += $$1; f += $$7} END {print n " inputs in all, " f " failures"}' .fuzz.log; \
		exit $$status

bench: bench-smc bench-kinematics bench-retarget bench-body bench-render bench-likelihood

bench-smc: install-bench
	$(PY) benchmarks/bench_smc.py

bench-kinematics: install
	$(PY) benchmarks/bench_kinematics.py

bench-retarget: install
	$(PY) benchmarks/bench_retarget.py

bench-body: install
	$(PY) benchmarks/bench_body.py

bench-render: install
	$(PY) benchmarks/bench_render.py

bench-likelihood: install
	$(PY) benchmarks/bench_likelihood.py

bench-compile: install  # numba's compile time per kernel: a short demo cold against warm, ~3 min
	$(PY) benchmarks/bench_compile.py

bench-init: install  # the initialiser alone on the 7 benchmark clips' first frames, clean and realistic: ~12 min
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(PY) benchmarks/bench_init.py

bench-frame: install  # where a tracked frame's time goes and what each step buys in mm: ~35 min
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(PY) benchmarks/bench_frame.py

bench-scaling: install  # seconds a frame against particles, cameras, image size (scaling.png): ~10 min
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(PY) benchmarks/bench_scaling.py --plot scaling.png

# the README's speed figures, one after another (~30 min): kernels, compile, init, scaling
bench-speed: bench-likelihood bench-compile bench-scaling
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(PY) benchmarks/bench_init.py --noise realistic

bench-batch: install  # pfmocap batch: one after another against a 2-worker LocalCluster, ~10 min
	$(PY) benchmarks/bench_batch.py

bench-opensim: install  # pfmocap opensim on tracked synthetic takes against the truth, ~5 min
	$(PY) benchmarks/bench_opensim.py

bench-real-frame: install
	$(PY) benchmarks/bench_real_frame.py --out /tmp/real_frame_overlay.png
	$(PY) benchmarks/bench_real_frame.py --model pca --out /tmp/real_frame_overlay_pca.png
	$(PY) benchmarks/bench_real_frame.py --keypoints --out /tmp/real_frame_overlay_keypoints.png
	$(PY) benchmarks/bench_real_frame.py --keypoints --model pca \
		--out /tmp/real_frame_overlay_pca_keypoints.png

bench-demo-tracking: install  # the demo's 100 frames tracked and checked, each cue: ~25 min
	$(PY) benchmarks/bench_demo_tracking.py

bench-real-footage: install  # speed at 1080 × 1920 on the demo footage, with and without extra levels: ~15 min
	NUMBA_NUM_THREADS=$${NUMBA_NUM_THREADS:-2} $(PY) benchmarks/bench_real_footage.py --compare

bench-tracking: install  # long: about an hour at its defaults (5 s of each clip at 60 Hz)
	$(PY) benchmarks/bench_tracking.py

lint: install
	$(VENV)/bin/ruff check src tests benchmarks

clean:
	rm -rf $(VENV) $(BLENDER_VENV) build src/*.egg-info .pytest_cache
	find . -name __pycache__ -type d -prune -exec rm -rf {} +
