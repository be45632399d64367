#!/bin/bash
# issue 16: once the ensemble study has seed 0, seeds 1 and 2 in two processes side by side (one thread each), then the plot
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs
A="--steps 4000 --lr 3e-4 --km 2 --monitor-root beyond_path/monitor --root beyond_path/ensemble --threads 1"
until [ -e results/beyond_path/ensemble/s0.json ]; do sleep 5; done
pkill -f "ensemble_study.py --seeds 0 1 2"
sleep 5
echo "ensemble s0 done, split $(date)" >> $L/times.txt
.venv/bin/python tools/ensemble_study.py --seeds 1 $A > $L/ensemble_s1.log 2>&1 &
.venv/bin/python tools/ensemble_study.py --seeds 2 $A > $L/ensemble_s2.log 2>&1
wait
echo "ensemble s1 s2 done $(date)" >> $L/times.txt
.venv/bin/python tools/ensemble_study.py --seeds 0 1 2 $A --plot > $L/ensemble_plot.log 2>&1
echo "ensemble plot done $(date)" >> $L/times.txt
