"""``foldvision synth``: argument definitions and dispatch (the CLI module stays small)."""
from __future__ import annotations

import argparse
from pathlib import Path

from .imaging import Imaging


def _size(text: str) -> tuple[int, int]:
    try:
        h, w = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size takes HEIGHTxWIDTH, e.g. 720x1280; got {text!r}") from None
    return h, w


def _floats(text: str) -> list[float]:
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None


def add_parser(sub) -> None:
    p = sub.add_parser("synth", help="render a synthetic scene with exact truth", description=(
        "Render a synthetic scene (scene.toml, frames, truth.csv) from the theory's shapes."))
    p.add_argument("out", type=Path, help="scene folder to write (replaced atomically)")
    p.add_argument("--kind", required=True, choices=["fold", "unfold", "stack", "cantilever"])
    p.add_argument("--seed", type=int, default=0)
    g = p.add_argument_group("sheet")
    g.add_argument("--l-eg-mm", type=float, help="elasto-gravity length (or give the material)")
    g.add_argument("--E", type=float, dest="youngs", help="Young's modulus, Pa")
    g.add_argument("--h-um", type=float, help="thickness, micrometres")
    g.add_argument("--rho", type=float, default=1390.0, help="density, kg/m^3 (default PET)")
    g.add_argument("--nu", type=float, default=0.3, help="Poisson ratio")
    g.add_argument("--width-m", type=float, default=0.06)
    g.add_argument("--length-m", type=float)
    f = p.add_argument_group("fold")
    f.add_argument("--gaps", type=_floats, help="gaps in l_eg, comma-separated (one frame each)")
    f.add_argument("--sweep-mu", type=float, help="a gap sweep ending at this mu's slip gap")
    f.add_argument("--start", type=float, default=2.3, help="first gap of a sweep, in l_eg")
    f.add_argument("--frames", type=int, default=10, help="frames of a sweep or a clip")
    u = p.add_argument_group("unfold")
    u.add_argument("--fps", type=float, default=1069.0)
    u.add_argument("--C", type=float, help="peak speed / sqrt(g l_eg) of the prescribed "
                   "motion (default 2.92, the experiments')")
    u.add_argument("--motion", choices=["prescribed", "simulated"], default="prescribed",
                   help="prescribed kinematics with the chosen C, or the simulated mechanics "
                        "(foldvision.dynamics; its C is its own)")
    u.add_argument("--jitter-s", type=float, default=0.0, help="timestamp jitter (writes timestamps.csv)")
    s = p.add_argument_group("stack and cantilever")
    s.add_argument("--folds", type=int, help="stack: fold count (side: U-turns; top: disc folds)")
    s.add_argument("--view", choices=["side", "top"], default="side",
                   help="stack: side view of a folded strip (--length-m) or top view of a "
                        "folded disc (--radius-mm)")
    s.add_argument("--fold-gaps", type=_floats,
                   help="stack side: each U-turn's gap in l_eg, one or one per fold "
                        "(default delta_+, ends arriving flat)")
    s.add_argument("--radius-mm", type=float, help="stack top: the disc's radius")
    s.add_argument("--rotation-deg", type=float,
                   help="stack top: direction of the sector's axis (default: from the seed)")
    s.add_argument("--apex-px", type=_floats, help="stack top: apex X,Y (default: centred)")
    s.add_argument("--overhang-mm", type=_floats,
                   help="cantilever: overhang length(s), comma-separated (one frame each)")
    s.add_argument("--clamp-angle-deg", type=float, default=0.0,
                   help="cantilever: clamp angle to the horizontal, positive up")
    s.add_argument("--areal-weight", type=float,
                   help="cantilever: weight per area, N/m^2 (default rho g h of the material)")
    s.add_argument("--clamp-px", type=_floats,
                   help="cantilever: clamp point X,Y in the image, drawn with a clamp block "
                        "(default: at the image's edge)")
    s.add_argument("--clamp-side", choices=["left", "right"], default="left")
    i = p.add_argument_group("imaging")
    i.add_argument("--size", type=_size, default=(720, 1280), help="HEIGHTxWIDTH")
    i.add_argument("--mm-per-px", type=float, default=0.2)
    i.add_argument("--thickness-px", type=float, help="drawn thickness (default: physical)")
    i.add_argument("--polarity", choices=["dark", "bright"], default="dark")
    i.add_argument("--contrast", type=float, default=0.55)
    i.add_argument("--tilt-deg", type=float, default=0.0)
    i.add_argument("--blur-px", type=float, default=0.7, help="optical PSF sigma")
    i.add_argument("--noise-pct", type=float, default=1.0, help="read noise, %% of contrast")
    i.add_argument("--full-well", type=float, default=20000.0,
                   help="electrons at full scale (shot noise); 0 turns shot noise off")
    i.add_argument("--exposure", type=float, default=0.5, help="shutter fraction (motion blur)")
    i.add_argument("--fibres", type=int, default=0)
    i.add_argument("--dust", type=int, default=0)
    i.add_argument("--shadow", type=float, default=0.0, help="shadow depth")
    i.add_argument("--baseline-frac", type=float, default=0.8,
                   help="row of the lower layer as a fraction of the height")
    i.add_argument("--dtype", choices=["uint8", "uint16"], default="uint8")
    i.add_argument("--colour", action="store_true", help="3-channel frames")
    p.set_defaults(func=run)


def run(args: argparse.Namespace, argv: list[str] | None = None) -> int:
    from .scenes import Material, command_line, fold_scene, gap_sweep_scene, unfold_scene

    imaging = Imaging(size=args.size, mm_per_px=args.mm_per_px, thickness_px=args.thickness_px,
                      polarity=args.polarity, contrast=args.contrast, tilt_deg=args.tilt_deg,
                      psf_sigma_px=args.blur_px, noise_pct=args.noise_pct, exposure=args.exposure,
                      full_well=args.full_well or None,
                      fibres=args.fibres, dust=args.dust, shadow_depth=args.shadow,
                      dtype=args.dtype, channels=3 if args.colour else 1,
                      baseline_frac=args.baseline_frac)
    material = None
    if args.youngs is not None:
        if args.h_um is None:
            raise ValueError("a material needs its thickness too: give --h-um with --E")
        material = Material(args.youngs, args.h_um * 1e-6, args.rho, args.nu, args.width_m,
                            args.length_m)
    command = command_line(argv) if argv is not None else None
    if args.kind == "fold":
        if args.sweep_mu is not None:
            if material is None:
                raise ValueError("a gap sweep needs the material (--E, --h-um): its l_eg and "
                                 "thickness set the slip gap")
            out = gap_sweep_scene(args.out, material=material, mu=args.sweep_mu, start=args.start,
                                  n_frames=args.frames, imaging=imaging, seed=args.seed,
                                  command=command)
        else:
            if not args.gaps:
                raise ValueError("a fold scene needs --gaps (in l_eg) or --sweep-mu")
            out = fold_scene(args.out, args.gaps, material=material, l_eg_mm=args.l_eg_mm,
                             thickness_mm=None if args.h_um is None else args.h_um * 1e-3,
                             imaging=imaging, seed=args.seed, command=command)
    elif args.kind == "unfold":
        l_eg = material.l_eg_mm if material is not None else args.l_eg_mm
        if l_eg is None or args.h_um is None:
            raise ValueError("an unfolding clip needs --l-eg-mm (or the material) and --h-um")
        out = unfold_scene(args.out, l_eg_mm=l_eg, fps=args.fps, C=args.C, n_frames=args.frames,
                           thickness_mm=args.h_um * 1e-3, imaging=imaging, seed=args.seed,
                           material=material, jitter_s=args.jitter_s, command=command,
                           motion=args.motion)
    else:
        from . import stack_scenes

        out = stack_scenes.run_cli(args, imaging, material, command)
    print(f"wrote {out}")
    return 0
