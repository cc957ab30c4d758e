#!/bin/sh
# usage: repro_lite.sh BINARY OUT — configs/repro.yaml with 400 training steps (validated every
# epoch) and 2 planning seeds, one job on one thread (two such runs side by side on 2 cores)
cd "$(dirname "$0")/../.." && exec "$1" --threads 1 run configs/repro.yaml --out "$2" --jobs 1 \
  --set sweep.base.train.steps=400 --set sweep.base.train.validate_every=1 --set planning.seeds=2
