#!/bin/bash
# issue 16: the ensemble study at one torch thread (two threads collapsed beside the other study processes)
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs
echo "ensemble start $(date)" >> $L/times.txt
.venv/bin/python tools/ensemble_study.py --seeds 0 1 2 --steps 4000 --lr 3e-4 --km 2 --monitor-root beyond_path/monitor --root beyond_path/ensemble --threads 1 > $L/ensemble.log 2>&1
echo "ensemble done $(date)" >> $L/times.txt
