# Set-up, main job and tests. `make demo` and `make test` are the README's two commands.
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3

.PHONY: setup demo test weights darklighter-acceptance clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# the CPU wheel, from this machine's disk; a bare `torch` would pull a multi-GB CUDA build
	$(PY) -m pip install --quiet --no-compile torch==2.13.0
	# PYTHONWARNINGS: setuptools' build backend prints an "Editable installation: be careful with folders"
	# notice for every editable install of a flat layout (each editable mode has one); errors still show
	PYTHONWARNINGS=ignore $(PY) -m pip install --quiet --no-compile -e ".[test,ray]"
	# the bytecode once, on every core (pip compiles it on one: 51 of the 85 s this took on 2 cores); a
	# file that does not compile (torch ships a Python 3.12 test helper) is left, as pip leaves it
	$(PY) -m compileall -q -j 0 $$($(PY) -c "import sysconfig; print(sysconfig.get_paths()['purelib'])") \
		>/dev/null 2>&1 || true
	touch $@

demo: setup
	$(VENV)/bin/toolkit demo

# Our DarkLighter and Zero-DCE weights, trained the same way: every 8th day frame of synthdark's
# seed-1 render (not the seed-0 benchmark) plus ../shared/data/lime_lowlight, as synthesized
# exposure stacks, one thread each (the two run side by side); 350 steps as in the model cards. The
# files are written under the names the enhancers do NOT load by default (see the README: they miss
# the acceptance on synthdark for CSRT); the cards record the command with the original name.
TRAIN_FRAMES ?= $(HOME)/.cache/toolkit/train/synthdark_seed1_day
DL_STEPS ?= 350
ZERODCE_STEPS ?= 350
weights: setup
	$(PY) -c "from datasets.synthdark import training_frames; training_frames('$(TRAIN_FRAMES)')"
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(VENV)/bin/toolkit train darklighter --images $(TRAIN_FRAMES) \
		../shared/data/lime_lowlight --synthesize-exposures --steps $(DL_STEPS) --checkpoint-every 50 \
		--out enhancers/darklighter/weights/darklighter_synthdark_s350.pth --resume & dl=$$!; \
	OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 $(VENV)/bin/toolkit train zerodce --images $(TRAIN_FRAMES) \
		../shared/data/lime_lowlight --synthesize-exposures --steps $(ZERODCE_STEPS) --checkpoint-every 50 \
		--out enhancers/zerodce/weights/zerodce_synthdark_s350.pth --resume & zd=$$!; \
	wait $$dl && wait $$zd

# DarkLighter weights against the authors' (README, "Our own weights"): CSRT (frame) and NanoTrack
# (patch) with no enhancement, the authors' weights and WEIGHTS on darkened uav123_mini and synthdark
# seeds 0 (the benchmark), 2 and 3 (held out), then `toolkit compare` per tracker, pooled over the
# 52 sequences, into $(ACCEPTANCE)/csrt and $(ACCEPTANCE)/nanotrack. Resumable; ~1 h on 2 cores.
# BENCHES picks a subset, e.g. BENCHES=uav (the real-video benchmark alone, a few minutes).
WEIGHTS ?= enhancers/darklighter/weights/darklighter_synthdark_s350.pth
AUTHORS ?= ../shared/reference/darklighter/official_Epoch193.pth
ACCEPTANCE ?= runs/acceptance
WORKERS ?= 2
BENCHES ?= uav 0 2 3
TOOLKIT ?= $(VENV)/bin/toolkit
darklighter-acceptance: setup
	$(TOOLKIT) darken --dataset uavdark135 --root ../shared/data/uav123_mini \
		--out $(ACCEPTANCE)/uav123_mini_dark --no-progress
	set -e; T="$(TOOLKIT)"; A=$(ACCEPTANCE); \
	for bench in $(BENCHES); do \
		if [ $$bench = uav ]; then D="--dataset uavdark135 --root $$A/uav123_mini_dark"; R=$$A/uav; S=$$R/uavdark135; \
		else D="--dataset synthdark --dataset-seed $$bench"; R=$$A/seed$$bench; S=$$R/synthdark; fi; \
		for tm in csrt:frame nanotrack:patch; do t=$${tm%%:*}; m=$${tm#*:}; \
			$$T run $$D --results $$R --tracker $$t --mode $$m --enhancer identity --workers $(WORKERS) --no-progress; \
			$$T run $$D --results $$R --tracker $$t --mode $$m --enhancer darklighter --enhancer-weights $(AUTHORS) \
				--name $${t}_authors --workers $(WORKERS) --no-progress; \
			$$T run $$D --results $$R --tracker $$t --mode $$m --enhancer darklighter --enhancer-weights $(WEIGHTS) \
				--name $${t}_ours --workers $(WORKERS) --no-progress; \
		done; \
		$$T eval $$D --results $$S --runs csrt_identity,csrt_authors,csrt_ours,nanotrack_identity,nanotrack_authors,nanotrack_ours \
			> /dev/null; \
		reports="$$reports $$S/report.json"; \
	done; \
	for t in csrt nanotrack; do $$T compare $$reports --runs $${t}_ours --reference $${t}_authors --out $$A/$$t; done

# pytest-xdist: one worker per core of a 2-core machine; a module stays on one worker (its fixtures
# are module-scoped: the quick demo, the Ray cluster). TEST_WORKERS=0 runs in this process.
TEST_WORKERS ?= 2
test: setup
	$(PY) -m pytest -q $(if $(filter 0,$(TEST_WORKERS)),,-n $(TEST_WORKERS) --dist loadfile)

clean:
	rm -rf $(VENV) runs
