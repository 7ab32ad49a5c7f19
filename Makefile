VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
PEERS_VENV ?= .venv-peers
PEERS_PY := $(PEERS_VENV)/bin/python
PEERS_STAMP := $(PEERS_VENV)/.installed

.PHONY: run run-style test test-slow bench bench-peers reproduce reproduce-styles install clean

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

# The paper's files of results/, each stamped with its own command.
reproduce: $(STAMP)
	$(VENV)/bin/apprentice reproduce table1 --jobs 2
	$(VENV)/bin/apprentice reproduce table2 --jobs 2
	$(VENV)/bin/apprentice reproduce fig5 --jobs 2
	$(VENV)/bin/apprentice reproduce fig7 --diagnose --jobs 2
	$(VENV)/bin/apprentice reproduce mujoco
	$(VENV)/bin/apprentice reproduce mujoco --seeds 10 --max-trajectories 10 --episodes 20 --unvisited-cost 1 --out results/mujoco-unvisited-1
	$(VENV)/bin/apprentice reproduce mujoco --seeds 10 --max-trajectories 10 --episodes 20 --unvisited-cost 0 --out results/mujoco-unvisited-0

# The driving-style files of results/ (issue 17; many hours on 2 cores), each stamped
# with its own command; results/styles-discussion.md reads them.
reproduce-styles: $(STAMP)
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 5 --n 1 3 10 --methods bootstrapped-mmp mmp lpal bootstrapped-lpal --jobs 2 --out results/styles-racetrack
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 5 --n 1 3 10 --methods bootstrapped-mmp mmp lpal bootstrapped-lpal --jobs 1 --unvisited-cost 0 --out results/styles-racetrack-unvisited-0
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods bootstrapped-mmp mmp --jobs 2 --out results/styles-racetrack-grid
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods bootstrapped-mmp mmp --jobs 3 --unvisited-cost 0 --out results/styles-racetrack-grid-unvisited-0
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods bootstrapped-maxent-irl maxent-irl --jobs 2 --out results/styles-maxent-racetrack
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 3 --n 1 5 10 --methods lpal bootstrapped-lpal knn lpal+knn knn-euclidean lpal+knn-euclidean soft-local-homomorphism lpal+soft-local-homomorphism maximum-entropy lpal+maximum-entropy regression lpal+regression complete-policy lpal+complete-policy --jobs 2 --out results/styles-generalisers
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods knn knn-euclidean soft-local-homomorphism maximum-entropy complete-policy --jobs 2 --out results/styles-generalisers-grid
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods lpal bootstrapped-lpal lpal+knn lpal+knn-euclidean lpal+soft-local-homomorphism lpal+maximum-entropy lpal+complete-policy --jobs 3 --out results/styles-lpal-grid
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --methods regression lpal+regression --jobs 3 --out results/styles-regression-grid
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --styles cautious keep-right --seeds 5 --n 1 --demo-length 40 --methods bootstrapped-mmp mmp --jobs 2 --out results/styles-racetrack-40
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --styles cautious keep-right --seeds 5 --n 1 --demo-length 40 --methods bootstrapped-mmp mmp --jobs 2 --unvisited-cost 0 --out results/styles-racetrack-40-unvisited-0
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 1 --methods bootstrapped-mmp mmp --episodes 20 --jobs 2 --out results/styles-mujoco
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 1 --methods bootstrapped-mmp mmp --episodes 20 --jobs 1 --unvisited-cost 0 --out results/styles-mujoco-unvisited-0
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 1 --methods bootstrapped-maxent-irl maxent-irl --episodes 20 --jobs 1 --out results/styles-maxent-mujoco
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 5 10 --methods bootstrapped-maxent-irl maxent-irl bootstrapped-mmp mmp --episodes 20 --jobs 1 --unvisited-cost 0 --out results/styles-mujoco-n5-10
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 2 3 4 5 --methods bootstrapped-maxent-irl maxent-irl bootstrapped-mmp mmp --episodes 20 --jobs 3 --unvisited-cost 0 --out results/styles-mujoco-n2-5
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 6 7 --methods bootstrapped-maxent-irl maxent-irl bootstrapped-mmp mmp --episodes 20 --jobs 3 --unvisited-cost 0 --out results/styles-mujoco-n6-7
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 8 --methods bootstrapped-maxent-irl maxent-irl bootstrapped-mmp mmp --episodes 20 --jobs 3 --unvisited-cost 0 --out results/styles-mujoco-n8
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 10 --methods bootstrapped-maxent-irl maxent-irl bootstrapped-mmp mmp --episodes 20 --jobs 3 --unvisited-cost 0 --out results/styles-mujoco-n10
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 2 3 4 5 6 7 8 9 10 --methods bootstrapped-mmp mmp --episodes 20 --jobs 2 --out results/styles-mujoco-mmp-grid
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 9 --methods bootstrapped-maxent-irl maxent-irl --episodes 20 --jobs 2 --out results/styles-maxent-mujoco-n9
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 20 --n 1 --methods bootstrapped-mmp mmp --unvisited-cost 1 --episodes 20 --jobs 3 --out results/styles-mujoco-unvisited-1
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 1 --methods bootstrapped-mmp mmp --unvisited-cost auto --episodes 20 --jobs 3 --out results/styles-mujoco-unvisited-auto
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 5 --methods bootstrapped-mmp mmp --unvisited-cost 1 --episodes 20 --jobs 3 --out results/styles-mujoco-n5-unvisited-1
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 10 --methods bootstrapped-mmp mmp --unvisited-cost 1 --episodes 20 --jobs 3 --out results/styles-mujoco-n10-unvisited-1
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --n 1 5 10 --methods bootstrapped-mmp mmp --unvisited-cost 1 --jobs 3 --out results/styles-racetrack-unvisited-1
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-mmp mmp --unvisited-cost 1 --episodes 20 --demonstrator servo --jobs 3 --out results/styles-servo-unvisited-1
	$(VENV)/bin/apprentice reproduce styles --settings racetrack --seeds 10 --n 1 5 10 --methods bootstrapped-mmp mmp --unvisited-cost auto --jobs 3 --out results/styles-racetrack-unvisited-auto
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 10 --n 1 --methods lpal bootstrapped-lpal knn lpal+knn knn-euclidean lpal+knn-euclidean soft-local-homomorphism lpal+soft-local-homomorphism maximum-entropy lpal+maximum-entropy regression lpal+regression complete-policy lpal+complete-policy --episodes 20 --jobs 3 --out results/styles-mujoco-generalisers
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-mmp mmp --episodes 20 --demonstrator servo --jobs 2 --out results/styles-servo
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-mmp mmp --episodes 20 --demonstrator servo --jobs 1 --unvisited-cost 0 --out results/styles-servo-unvisited-0
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-maxent-irl maxent-irl --episodes 20 --demonstrator servo --jobs 1 --out results/styles-maxent-servo
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-mmp mmp --episodes 20 --jobs 2
	$(VENV)/bin/apprentice reproduce styles --settings mujoco --seeds 3 --n 1 5 --methods bootstrapped-mmp mmp --episodes 20 --jobs 3 --unvisited-cost 0 --out results/styles-unvisited-0
	$(PY) -m experiments.styles.pooled results/styles-generalisers/styles.csv results/styles-racetrack-grid/styles.csv results/styles-maxent-racetrack/styles.csv --seeds 0 1 2 --n 1 5 10 --output results/styles-pooled-racetrack.md
	$(PY) -m experiments.styles.pooled results/styles-generalisers-grid/styles.csv results/styles-regression-grid/styles.csv results/styles-lpal-grid/styles.csv results/styles-racetrack-grid/styles.csv results/styles-maxent-racetrack/styles.csv --n 1 2 5 10 --paired --output results/styles-pooled-racetrack-grid.md
	$(PY) -m experiments.styles.pooled results/styles-generalisers-grid/styles.csv results/styles-regression-grid/styles.csv results/styles-lpal-grid/styles.csv results/styles-racetrack-grid/styles.csv results/styles-maxent-racetrack/styles.csv --figure results/styles-pooled-racetrack-grid.png > /dev/null
	$(PY) -m experiments.styles.pooled results/styles-mujoco-generalisers/styles.csv results/styles-mujoco/styles.csv results/styles-maxent-mujoco/styles.csv --n 1 --output results/styles-pooled-mujoco.md
	$(PY) -m experiments.styles.pooled results/styles-mujoco/styles.csv results/styles-mujoco-mmp-grid/styles.csv results/styles-maxent-mujoco/styles.csv results/styles-maxent-mujoco-n9/styles.csv results/styles-mujoco-n2-5/styles.csv results/styles-mujoco-n6-7/styles.csv results/styles-mujoco-n8/styles.csv results/styles-mujoco-n10/styles.csv --paired --figure results/styles-pooled-mujoco-grid.png --output results/styles-pooled-mujoco-grid.md
	$(PY) -m experiments.styles.pooled results/styles-mujoco-unvisited-0/styles.csv results/styles-maxent-mujoco/styles.csv results/styles-mujoco-n2-5/styles.csv results/styles-mujoco-n6-7/styles.csv results/styles-mujoco-n8/styles.csv results/styles-mujoco-n10/styles.csv --paired --figure results/styles-pooled-mujoco-grid-unvisited-0.png --output results/styles-pooled-mujoco-grid-unvisited-0.md
	$(PY) -m experiments.styles.feature_calibration --seeds 10 --output results/styles-feature-calibration.md
	$(PY) -m experiments.styles.lpal_choice --seeds 3 --output results/styles-lpal-choice.md
	$(PY) -m experiments.styles.aliases --seeds 10 --jobs 2 --race --unvisited-cost 0 --output results/styles-aliases.md
	$(PY) -m experiments.styles.basins --seeds 3 --jobs 2 --unvisited-cost 0 --output results/styles-basins.md
	$(PY) -m experiments.styles.model_gap --seeds 3 --n 1 10 --unvisited-cost 0 --output results/styles-model-gap.md
	$(PY) -m experiments.styles.ties --seeds 3 --output results/styles-ties.md
	$(PY) -m experiments.styles.option_ablation --baseline results/styles-mujoco-unvisited-0/styles.csv results/styles-mujoco-n2-5/styles.csv results/styles-mujoco-n10/styles.csv results/styles-racetrack-grid-unvisited-0/styles.csv --baseline-option "--unvisited-cost 0" --variant results/styles-mujoco-unvisited-1/styles.csv results/styles-mujoco-n5-unvisited-1/styles.csv results/styles-mujoco-n10-unvisited-1/styles.csv results/styles-racetrack-unvisited-1/styles.csv --option "--unvisited-cost 1" --output results/styles-unvisited-1.md
	$(PY) -m experiments.styles.option_ablation --baseline results/styles-mujoco-unvisited-0/styles.csv results/styles-racetrack-grid-unvisited-0/styles.csv --baseline-option "--unvisited-cost 0" --variant results/styles-mujoco-unvisited-auto/styles.csv results/styles-racetrack-unvisited-auto/styles.csv --option "--unvisited-cost auto" --output results/styles-unvisited-auto.md
	$(PY) -m experiments.styles.option_ablation --baseline results/styles-servo-unvisited-0/styles.csv --baseline-option "--unvisited-cost 0" --variant results/styles-servo-unvisited-1/styles.csv --option "--unvisited-cost 1" --output results/styles-unvisited-1-servo.md
	$(PY) -m experiments.styles.unvisited_probe --output results/styles-unvisited-probe.md
	$(PY) -m experiments.styles.unvisited_probe --cases racer:9:1 --output results/styles-unvisited-probe-racer9.md
	$(PY) -m experiments.styles.segment_ablation --seeds 3 --length 20 --styles cautious keep-right racer --output results/styles-segment-ablation.md

clean:
	rm -rf $(VENV) $(PEERS_VENV) build *.egg-info .pytest_cache
