#!/bin/bash
# issue 16: after study 1's last runs, the ensemble study (2 km a drive); beside it, once delay=1 is done, the junction study
cd /work/main
export HF_HUB_OFFLINE=1
L=results/beyond_path/logs
(while kill -0 10947 2>/dev/null; do sleep 10; done
 .venv/bin/python tools/junction_study.py --seeds 0 1 2 --monitor-root beyond_path/monitor --out results/beyond_path/junctions --figure docs/img/junctions_path.png --threads 1 > $L/junctions.log 2>&1
 echo "junctions done $(date)" >> $L/times.txt) &
while kill -0 9894 2>/dev/null; do sleep 10; done
echo "monitor c done $(date)" >> $L/times.txt
.venv/bin/python tools/ensemble_study.py --seeds 0 1 2 --steps 4000 --lr 3e-4 --km 2 --monitor-root beyond_path/monitor --root beyond_path/ensemble --threads 2 > $L/ensemble.log 2>&1
echo "ensemble done $(date)" >> $L/times.txt
wait
