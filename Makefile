# Set-up, main job and tests. `make demo` and `make test` are the README's two commands.
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3

.PHONY: setup demo test weights clean

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# the CPU wheel, from this machine's disk; a bare `torch` would pull a multi-GB CUDA build
	$(PY) -m pip install --quiet torch==2.13.0
	$(PY) -m pip install --quiet -e ".[test,ray]"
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

test: setup
	$(PY) -m pytest -q

clean:
	rm -rf $(VENV) runs
