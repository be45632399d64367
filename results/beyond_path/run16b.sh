#!/bin/bash
# issue 16: the three seed-2 runs study 1 lacked, then the plot, the ensemble and the junction studies
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs; mkdir -p $L
M="--seeds 0 1 2 --random-km 10 --straight-km 1 --steps 4000 --lr 3e-4 --root beyond_path/monitor --figure docs/img/monitor_study_path.png"
echo "start b $(date)" >> $L/times.txt
.venv/bin/python tools/monitor_study.py $M --only miss=0.5 margin=0.2 > $L/monitor_c.log 2>&1 &
A=$!
.venv/bin/python tools/monitor_study.py $M --only margin=-0.1 > $L/monitor_d.log 2>&1
wait $A
echo "monitor done $(date)" >> $L/times.txt
.venv/bin/python tools/monitor_study.py $M --plot > $L/monitor_plot.log 2>&1
.venv/bin/python tools/ensemble_study.py --seeds 0 1 2 --steps 4000 --lr 3e-4 --monitor-root beyond_path/monitor --root beyond_path/ensemble --threads 2 > $L/ensemble.log 2>&1
echo "ensemble done $(date)" >> $L/times.txt
.venv/bin/python tools/junction_study.py --seeds 0 1 2 --monitor-root beyond_path/monitor --out results/beyond_path/junctions --figure docs/img/junctions_path.png --threads 2 > $L/junctions.log 2>&1
echo "junctions done $(date)" >> $L/times.txt
