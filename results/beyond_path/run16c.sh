#!/bin/bash
# issue 16, study 1: a reaction delay of half the horizon (delay=1), once the margin=-0.1 run is done; then the plot again
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs
M="--seeds 0 1 2 --random-km 10 --straight-km 1 --steps 4000 --lr 3e-4 --root beyond_path/monitor --figure docs/img/monitor_study_path.png"
while kill -0 9895 2>/dev/null; do sleep 10; done
echo "delay=1 start $(date)" >> $L/times.txt
.venv/bin/python tools/monitor_study.py $M --only delay=1 > $L/monitor_e.log 2>&1
echo "delay=1 done $(date)" >> $L/times.txt
while pgrep -f "monitor_study.py.*--plot" > /dev/null || pgrep -f "monitor_study.py.*--only miss" > /dev/null; do sleep 10; done
.venv/bin/python tools/monitor_study.py $M --plot > $L/monitor_plot2.log 2>&1
echo "plot2 done $(date)" >> $L/times.txt
