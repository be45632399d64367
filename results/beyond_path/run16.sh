#!/bin/bash
# issue 16's three studies rerun with path features (docs/beyond_the_paper.md), two processes side by side
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs; mkdir -p $L
M="--seeds 0 1 2 --random-km 10 --straight-km 1 --steps 4000 --lr 3e-4 --root beyond_path/monitor --figure docs/img/monitor_study_path.png"
echo "start $(date)" >> $L/times.txt
.venv/bin/python tools/monitor_study.py $M --only exact delay=2 miss=0.5 > $L/monitor_a.log 2>&1 &
A=$!
until [ -e data/beyond/truth_test_s2/meta/info.json ] && grep -q "exact_s0\|delay" $L/monitor_a.log 2>/dev/null; do sleep 10; done
.venv/bin/python tools/monitor_study.py $M --only false_alarms=5 margin=0.2 margin=-0.1 > $L/monitor_b.log 2>&1
wait $A
echo "monitor done $(date)" >> $L/times.txt
.venv/bin/python tools/monitor_study.py $M --plot > $L/monitor_plot.log 2>&1
.venv/bin/python tools/ensemble_study.py --seeds 0 1 2 --steps 4000 --lr 3e-4 --monitor-root beyond_path/monitor --root beyond_path/ensemble --threads 2 > $L/ensemble.log 2>&1
echo "ensemble done $(date)" >> $L/times.txt
.venv/bin/python tools/junction_study.py --seeds 0 1 2 --monitor-root beyond_path/monitor --out results/beyond_path/junctions --figure docs/img/junctions_path.png --threads 2 > $L/junctions.log 2>&1
echo "junctions done $(date)" >> $L/times.txt
