#!/bin/bash
# The contact study (docs/study.md). The amplitude x period sweep: one batch per period (the
# horizon, 40 s, and the growth, 160 mm, are the same at every period), run side by side so
# that an interrupted study covers every point on the same racks; P = 10 s with both methods,
# P = 20 s and 40 s the optimal method only (the heuristic has no period: its matched runs
# are those of P = 10 s). Then the default circumnutate and attach studies. study/times.txt:
# each batch's wall time.
cd /work/wt/contact-study
run() { local name=$1; shift; local start=$(date +%s)
  nice -n 10 .venv/bin/tendril batch --scenes iss-rack:0-99 --task circumnutate --quiet "$@"
  echo "$name: $(( $(date +%s) - start )) s" >> study/times.txt; }
sweep() { run "sweep P=$1" --methods $4 --workers $5 --sweep amplitude-mm=10,20,40,80 --period-s $1 \
  --loop-cycles $2 --growth-per-cycle-mm $3 --amplitude-growth-mm 0 --knots 100 --out study/sweep-p$1; }
sweep 10 4 40 optimal,heuristic 2 > study/sweep-p10.log 2>&1 &
sweep 20 2 80 optimal 1 > study/sweep-p20.log 2>&1 &
sweep 40 1 160 optimal 1 > study/sweep-p40.log 2>&1 &
wait
run circumnutate --methods optimal,heuristic --workers 2 --out study/circumnutate > study/circumnutate.log 2>&1
run attach --task attach --methods optimal,heuristic --workers 2 --out study/attach > study/attach.log 2>&1
