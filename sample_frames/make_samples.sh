#!/usr/bin/env bash
# Regenerates every synthetic scene in sample_frames/ (the real photograph is copied, not
# made). Each command is also recorded in its scene's scene.toml under [meta] command.
set -euo pipefail
cd "$(dirname "$0")"
PET="--E 4.76e9 --rho 1390 --nu 0.3 --width-m 0.06"
# gap sweeps of PET shims (paper Fig. 2), ending at the slip gap of mu = 0.28
foldvision synth sweep_pet_025um --kind fold --sweep-mu 0.28 --length-m 0.30 $PET --h-um 25  --frames 8 --size 400x720 --mm-per-px 0.15 --thickness-px 0.8 --noise-pct 1 --tilt-deg 1.0  --seed 25
foldvision synth sweep_pet_040um --kind fold --sweep-mu 0.28 --length-m 0.30 $PET --h-um 40  --frames 8 --size 400x720 --mm-per-px 0.20 --thickness-px 1.0 --noise-pct 2 --tilt-deg -2.0 --seed 40 --fibres 3
foldvision synth sweep_pet_075um --kind fold --sweep-mu 0.28 --length-m 0.30 $PET --h-um 75  --frames 8 --size 400x720 --mm-per-px 0.30 --thickness-px 1.6 --noise-pct 1 --tilt-deg 0.5  --seed 75 --polarity bright
foldvision synth sweep_pet_125um --kind fold --sweep-mu 0.28 --length-m 0.30 $PET --h-um 125 --frames 8 --size 400x720 --mm-per-px 0.45 --thickness-px 2.4 --noise-pct 3 --tilt-deg 3.0  --seed 125 --dust 4
# unfolding clips of elastomer sheets (paper Fig. 4), peak tip speed 2.92 sqrt(g l_eg)
VPS="--E 884e3 --rho 1150 --nu 0.5 --width-m 0.06"
foldvision synth unfold_l08mm --kind unfold $VPS --h-um 240  --fps 1069 --C 2.92 --frames 70 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.0976 --noise-pct 0.6 --full-well 2e5 --seed 8
foldvision synth unfold_l22mm --kind unfold $VPS --h-um 1106 --fps 1397 --C 2.92 --frames 70 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.268  --noise-pct 0.6 --full-well 2e5 --seed 22 --jitter-s 2e-6
foldvision synth unfold_l34mm --kind unfold $VPS --h-um 2125 --fps 1069 --C 2.92 --frames 70 --size 272x432 --baseline-frac 0.9 --mm-per-px 0.415  --noise-pct 0.6 --full-well 2e5 --seed 34
# multiply folded PET strips, L = 60 cm (paper Fig. 3a/c), and a folded crepe seen from above (Fig. 1a/3d)
foldvision synth stack_pet_025um_2folds --kind stack --folds 2 --length-m 0.6 $PET --h-um 25 --thickness-px 1.5 --size 400x720 --mm-per-px 0.9 --seed 61
foldvision synth stack_pet_075um_1fold  --kind stack --folds 1 --length-m 0.6 $PET --h-um 75 --thickness-px 2.0 --size 400x720 --mm-per-px 0.6 --seed 62
foldvision synth stack_crepe_top_3folds --kind stack --view top --radius-mm 130 --folds 3 --l-eg-mm 8.6 --size 480x640 --mm-per-px 0.5 --polarity bright --seed 63
# a synthetic Peirce cantilever beside the real photograph: three overhangs of one strip
foldvision synth cantilever_synthetic --kind cantilever --overhang-mm 40,60,80 --l-eg-mm 25 --areal-weight 1.2 --thickness-px 4 --mm-per-px 0.12 --size 720x1000 --clamp-angle-deg 5 --fibres 4 --seed 64
# unfolding clips with the simulated mechanics (foldvision.dynamics): their C is the simulation's own
foldvision synth unfold_sim_l08mm --kind unfold $VPS --h-um 240  --fps 1069 --motion simulated --frames 26 --size 192x320 --baseline-frac 0.9 --mm-per-px 0.14 --thickness-px 2.5 --noise-pct 0.3 --full-well 0 --seed 108
foldvision synth unfold_sim_l22mm --kind unfold $VPS --h-um 1106 --fps 1069 --motion simulated --frames 32 --size 192x320 --baseline-frac 0.9 --mm-per-px 0.39 --noise-pct 0.3 --full-well 0 --seed 122
