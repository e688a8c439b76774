#!/usr/bin/env bash
# Regenerates every synthetic scene in sample_frames/ (the real photograph is copied, not
# made). Each command is also recorded in its scene's scene.toml under [meta] command.
set -euo pipefail
cd "$(dirname "$0")"
PET="--E 4.76e9 --rho 1390 --nu 0.3 --width-m 0.06 --length-m 0.30"
# gap sweeps of PET shims (paper Fig. 2), ending at the slip gap of mu = 0.28
foldvision synth sweep_pet_025um --kind fold --sweep-mu 0.28 $PET --h-um 25  --frames 8 --size 400x720 --mm-per-px 0.15 --thickness-px 0.8 --noise-pct 1 --tilt-deg 1.0  --seed 25
foldvision synth sweep_pet_040um --kind fold --sweep-mu 0.28 $PET --h-um 40  --frames 8 --size 400x720 --mm-per-px 0.20 --thickness-px 1.0 --noise-pct 2 --tilt-deg -2.0 --seed 40 --fibres 3
foldvision synth sweep_pet_075um --kind fold --sweep-mu 0.28 $PET --h-um 75  --frames 8 --size 400x720 --mm-per-px 0.30 --thickness-px 1.6 --noise-pct 1 --tilt-deg 0.5  --seed 75 --polarity bright
foldvision synth sweep_pet_125um --kind fold --sweep-mu 0.28 $PET --h-um 125 --frames 8 --size 400x720 --mm-per-px 0.45 --thickness-px 2.4 --noise-pct 3 --tilt-deg 3.0  --seed 125 --dust 4
# unfolding clips of elastomer sheets (paper Fig. 4), peak tip speed 2.92 sqrt(g l_eg)
VPS="--E 884e3 --rho 1150 --nu 0.5 --width-m 0.06"
foldvision synth unfold_l08mm --kind unfold $VPS --h-um 240  --fps 1069 --C 2.92 --frames 80 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.0976 --noise-pct 0.6 --full-well 2e5 --seed 8
foldvision synth unfold_l22mm --kind unfold $VPS --h-um 1106 --fps 1397 --C 2.92 --frames 80 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.268  --noise-pct 0.6 --full-well 2e5 --seed 22 --jitter-s 2e-6
foldvision synth unfold_l34mm --kind unfold $VPS --h-um 2125 --fps 1069 --C 2.92 --frames 80 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.415  --noise-pct 0.6 --full-well 2e5 --seed 34
