VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PEERS_VENV ?= .venv-peers
PEERS_PY := $(PEERS_VENV)/bin/python
PEERS_STAMP := $(PEERS_VENV)/.installed

.PHONY: run run-style test test-slow bench bench-peers reproduce install clean

$(PY):
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

$(STAMP): pyproject.toml | $(PY)
	$(PY) -m pip install --quiet -e '.[test,ray]'
	touch $(STAMP)

install: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/apprentice race

run-style: $(STAMP)
	$(VENV)/bin/apprentice race --style cautious

test: $(STAMP)
	$(PY) -m pytest -q

test-slow: $(STAMP)
	$(PY) -m pytest -q -m slow

bench: $(STAMP)
	$(PY) -m experiments.bench

# The peer (imitation's MCE-IRL) in its own venv: torch first, alone, pinned to the CPU
# build on disk, so that imitation's bare `torch` requirement installs nothing more.
$(PEERS_STAMP): experiments/peers/requirements.txt
	python3 -m venv $(PEERS_VENV)
	$(PEERS_PY) -m pip install --quiet torch==2.13.0
	$(PEERS_PY) -m pip install --quiet -r experiments/peers/requirements.txt
	touch $(PEERS_STAMP)

# Single-threaded BLAS/torch on both sides, so that CPU seconds compare like with like.
ONE_THREAD := OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

# PEER_JOBS copies of the peer runner share its jobs through claim files (one core each).
PEER_JOBS ?= 2

bench-peers: $(STAMP) $(PEERS_STAMP)
	$(ONE_THREAD) $(PY) -m experiments.peers.export
	$(ONE_THREAD) $(PEERS_PY) experiments/peers/run_imitation.py --probe 20
	pids=""; for i in $$(seq $(PEER_JOBS)); do \
	  $(ONE_THREAD) $(PEERS_PY) experiments/peers/run_imitation.py & pids="$$pids $$!"; \
	done; for p in $$pids; do wait $$p || exit 1; done
	$(ONE_THREAD) $(PY) -m experiments.peers.compare

# Every committed file of results/, each stamped with its own command.
reproduce: $(STAMP)
	$(VENV)/bin/apprentice reproduce table1 --jobs 2
	$(VENV)/bin/apprentice reproduce table2 --jobs 2
	$(VENV)/bin/apprentice reproduce fig5 --jobs 2
	$(VENV)/bin/apprentice reproduce fig7 --diagnose --jobs 2
	$(VENV)/bin/apprentice reproduce mujoco

clean:
	rm -rf $(VENV) $(PEERS_VENV) build *.egg-info .pytest_cache
