"""Tip tracking on unfolding clips with exact truth: accuracy, speed against a plain finite
difference, and throughput on full-size frames (``foldvision bench track``).

Accuracy is measured on clips rendered from the prescribed motion
(:class:`~foldvision.synth.motion.PrescribedUnfolding`), whose tip position and velocity are
known in closed form at every frame's mid-exposure:

* the shipped ``sample_frames/unfold_*`` clips;
* harder clips (:data:`CASES`): tilt and noise, a bright sheet, a 10 px band, a 1 px line,
  16-bit colour, loose fibres and dust, a clip from before release.

Each clip is compared with a plain central finite difference of the same positions: the
speed's RMS error in flight, v* and the time of the peak.

Throughput: a 1400-frame clip of 1280 x 1024 frames rendered once (cached in the output
folder), then analysed end to end by ``run_scene`` on 2 processes (PNG decoding included),
in one process (its peak memory measured on a quarter of the clip and on all of it), and
the tracker alone on frames already in memory.

Run it as ``main(out_dir)`` from a script or the CLI, not from code piped into python:
worker processes are started by a fresh server process, which imports the main module.
"""
from __future__ import annotations

import json
import multiprocessing
import os
import resource
import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from ..io import open_frames
from ..pipeline.run import read_frames
from ..scene import dump_scene_toml, load_scene
from ..speed import finite_difference, peak_speed, tip_velocity
from ..synth.imaging import Imaging
from ..synth.motion import PrescribedUnfolding
from ..synth.unfold_scenes import UnfoldFrames, clip_times
from ..synth.writer import frame_name
from ..track import MEASURED, track_tip
from ..track.clock import regular_clock
from .track_study import (cold_search, flight_layouts, peak_time_study, peak_time_summary,
                          prescribed_peak,
                          simulated_peak_study, simulated_peak_summary)

ROOT = Path(__file__).resolve().parents[2] / "sample_frames"
def _quiet_threads() -> None:
    # two processes on two cores: OpenCV's own thread pool in each would only contend
    cv2.setNumThreads(1)


def _render_one(args):
    """Worker: render one frame, write it, return its truth row."""
    frames, t, seed, path = args
    out = frames.render(float(t), rng=np.random.default_rng(seed))
    img = out[0]
    arr = img[..., ::-1] if img.ndim == 3 else img          # RGB -> BGR for OpenCV
    if not cv2.imwrite(str(path), arr):
        raise RuntimeError(f"could not write {path}")
    return out[1]


def make_clip(out, *, l_eg_mm: float, fps: float, n_frames: int, thickness_mm: float,
              imaging: Imaging, seed: int = 0, jitter_s: float = 0.0,
              times=None, ext: str = "png", jobs: int = 1,
              motion: PrescribedUnfolding | None = None, n_sub: int = 12) -> Path:
    """A synthetic unfolding scene like :func:`~foldvision.synth.scenes.unfold_scene`.

    ``motion`` replaces ``PrescribedUnfolding(l_eg_mm)`` (a bouncing one, say); ``n_sub`` is
    the sub-exposures averaged per frame (fewer will do for a short smear); ``times``
    overrides the frame times
    (s, mid-exposure); ``jobs`` renders (and encodes) in that many processes, each frame
    with its own seed, so the clip does not depend on ``jobs``. The folder appears whole.
    """
    out = Path(out)
    motion = PrescribedUnfolding(l_eg_mm * 1e-3) if motion is None else motion
    frames = UnfoldFrames(motion, imaging, fps=fps, thickness_mm=thickness_mm, n_sub=n_sub)
    times = clip_times(motion, fps, n_frames) if times is None else np.asarray(times, float)
    rng = np.random.default_rng(seed)
    stamps = times + (rng.normal(0.0, jitter_s, times.size) if jitter_s > 0 else 0.0)
    camera = {"mm_per_px": imaging.mm_per_px, "fps": float(fps)}
    if jitter_s > 0:
        camera["timestamps"] = "timestamps.csv"
    doc = {"kind": "unfold", "frames": f"*.{ext}", "camera": camera,
           "sheet": {"l_eg_mm": float(l_eg_mm)},
           "meta": {"generator": "foldvision.bench.track", "seed": seed, "C": motion.C,
                    "peak_speed_m_s": motion.peak_speed, "peak_time_s": motion.peak_time,
                    "impact_time_s": motion.duration, "restitution": motion.restitution,
                    "exposure": imaging.exposure}}
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        names = [frame_name(i, len(times), ext) for i in range(len(times))]
        work = [(frames, t, seed * 100003 + i, tmp / nm) for i, (t, nm) in
                enumerate(zip(times, names))]
        if jobs > 1:
            # a fresh server process forks the workers: forking this one after OpenCV has
            # run its thread pool can hang a worker at its first OpenCV call
            ctx = multiprocessing.get_context(
                "forkserver" if "forkserver" in multiprocessing.get_all_start_methods()
                else "spawn")
            with ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_quiet_threads) as pool:
                rows = list(pool.map(_render_one, work, chunksize=4))
        else:
            rows = [_render_one(item) for item in work]
        truth = pd.DataFrame([{"frame": i, "file": nm, **r, "timestamp_s": st}
                              for i, (nm, r, st) in enumerate(zip(names, rows, stamps))])
        (tmp / "scene.toml").write_text(dump_scene_toml(
            doc, "synthetic unfolding clip made by foldvision.bench.track; truth in truth.csv"))
        load_scene(tmp)
        truth.to_csv(tmp / "truth.csv", index=False, float_format="%.10g")
        if jitter_s > 0:
            pd.DataFrame({"frame": names, "t_s": stamps}).to_csv(
                tmp / "timestamps.csv", index=False, float_format="%.9f")
        if out.exists():
            shutil.rmtree(out)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out


def true_peak(scene) -> tuple[float, float]:
    """(t*, v*) of the clip's motion by the definition :func:`foldvision.speed.peak_speed`
    estimates (:func:`~foldvision.speed.peak.top_vertex`: the vertex of the quadratic
    through the exact speed's top 4%), in s from the release and m/s. A simulated clip's
    [meta] records it (peak_time_smooth_s, C_smooth: the same computation on the
    simulation's own speeds); a prescribed one is rebuilt from [meta] and sampled densely
    up to the impact. Independent of any estimate: it reads the motion, not the frames."""
    meta = scene.meta
    if meta.get("motion") == "simulated":
        root = float(meta["peak_speed_m_s"]) / float(meta["C"])        # sqrt(g l_eg)
        return float(meta["peak_time_smooth_s"]), float(meta["C_smooth"]) * root
    l_eg = float(meta.get("l_eg_mm", scene.l_eg_mm)) * 1e-3
    motion = PrescribedUnfolding(l_eg, C=float(meta.get("C", 2.92)),
                                 restitution=float(meta.get("restitution", 0.0)))
    if not abs(motion.peak_time - float(meta["peak_time_s"])) < 1e-6:
        raise ValueError(f"{scene.folder}: [meta] does not rebuild the prescribed motion "
                         f"(peak {motion.peak_time} s, [meta] says {meta['peak_time_s']} s)")
    return prescribed_peak(motion)


def accuracy(folder: Path) -> dict:
    """Tip and speed errors of one clip against its truth.csv."""
    scene = load_scene(folder)
    truth = pd.read_csv(folder / "truth.csv")
    frames = read_frames(scene)
    t0 = time.perf_counter()
    df = track_tip(frames)
    track_s = time.perf_counter() - t0
    ok = df.status.isin(MEASURED).to_numpy()
    ex = (df.x_px - truth.tip_x_px).to_numpy()
    ey = (df.y_px - truth.tip_y_px).to_numpy()
    e = np.hypot(ex, ey)
    mpp = scene.camera.mm_per_px
    # as the pipeline does: the velocity on the regular clock the stamps define
    t = regular_clock(df.t_s.to_numpy(float), nominal_fps=scene.camera.fps).times
    x, y = df.x_px.to_numpy(float) * mpp, -df.y_px.to_numpy(float) * mpp
    vel = tip_velocity(t, x, y, valid=ok, contact=(df.search == "flat").to_numpy() & ok,
                       noise_floor=0.05 * mpp,
                       err=np.hypot(df.x_err_px, df.y_err_px).to_numpy() * mpp / np.sqrt(2))
    pk = peak_speed(vel, rng=np.random.default_rng(0))
    fd = finite_difference(t, x, y, valid=ok)
    # the same estimator on the exact positions (same frames, same clock): what the method
    # and the truth's own definition of the peak leave, apart from the tracker's errors
    xt, yt = truth.tip_x_px.to_numpy(float) * mpp, -truth.tip_y_px.to_numpy(float) * mpp
    pk_exact = peak_speed(tip_velocity(t, xt, yt, valid=ok, contact=(df.search == "flat")
                                       .to_numpy() & ok, outlier_sigma=None), n_boot=0)
    v_true = truth.tip_speed_m_s.to_numpy() * 1e3       # mm/s
    fly = ok & (truth.progress.to_numpy() < 1.0)
    fly[np.flatnonzero(fly)[[0, -1]]] = False             # ends: one-sided for both
    err_s = vel.speed[fly] - v_true[fly]
    err_fd = fd.speed[fly] - v_true[fly]
    v_star = scene.meta["peak_speed_m_s"]
    # the clip's clock (index / fps, or its timestamps) against the motion's (0 at release)
    clock = float(t[0]) - float(truth.t_s.iloc[0])
    t_star = scene.meta["peak_time_s"] + clock            # the largest sample (argmax)
    t_def, v_def = true_peak(scene)                       # the definition's (t*, v*)
    t_def += clock
    fps = scene.camera.fps
    fd_peak = int(np.nanargmax(np.where(fly, fd.speed, -np.inf)))
    cold = cold_search(frames, truth)
    return {
        "clip": folder.name, "frames": len(df), "measured": int(ok.sum()),
        "tip_rms_px": float(np.sqrt(np.mean(e[ok] ** 2))), "tip_max_px": float(e[ok].max()),
        "pull_rms": float(np.sqrt(np.mean(((ex / df.x_err_px) ** 2
                                           + (ey / df.y_err_px) ** 2)[ok] / 2))),
        "speed_rms_pct": float(100 * np.sqrt(np.nanmean(err_s ** 2)) / v_star / 1e3),
        "fd_speed_rms_pct": float(100 * np.sqrt(np.nanmean(err_fd ** 2)) / v_star / 1e3),
        # v* against the motion's largest speed (the simulated one rides a 0.2% ripple)
        "peak_err_pct": float(100 * (pk.v_star / 1e3 / v_star - 1)),
        # ... and against the definition's (the top's quadratic; speed.peak "What t* is")
        "peak_err_pct_def": float(100 * (pk.v_star / 1e3 / v_def - 1)),
        "peak_ci_pct": [float(100 * (c / 1e3 / v_star - 1)) for c in pk.v_star_ci],
        # t* against the definition: the vertex of the quadratic through the exact speed's
        # top 4% (true_peak), and its interval against the same truth
        "peak_time_err_frames": float((pk.t_star - t_def) * fps),
        "peak_time_ci_frames": [float((c - t_def) * fps) for c in pk.t_star_ci],
        "peak_time_ci_holds": bool(pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]),
        # t* against the motion's largest speed sample (the closed-form maximum, prescribed)
        "peak_time_err_frames_vs_largest": float((pk.t_star - t_star) * fps),
        # False: no maximum of the quadratic inside t*'s band (a flat top): t* is a frame's
        "peak_time_vertex": bool(pk.t_star_vertex),
        # True: the clip cuts the 4% band short (it starts on the top): a one-sided fit
        "peak_time_cut": bool(pk.t_star_cut),
        "peak_err_pct_exact_positions": float(100 * (pk_exact.v_star / 1e3 / v_star - 1)),
        "peak_time_err_frames_exact_positions": float((pk_exact.t_star - t_def) * fps),
        "fd_peak_err_pct": float(100 * (fd.speed[fd_peak] / 1e3 / v_star - 1)),
        "fd_peak_time_err_frames": float((t[fd_peak] - t_def) * fps),
        "window_frames": int(2 * vel.window + 1), "outliers": int(vel.outliers.sum()),
        "track_ms_per_frame": 1e3 * track_s / len(df),
        # the tip's largest travel during one exposure (px; NaN for clips made before the
        # exposure was recorded)
        "smear_max_px": float(np.max(v_true) / mpp / fps * scene.meta.get("exposure", np.nan)),
        **cold,
    }


#: harder clips: name -> (l_eg mm, fps, frames, thickness mm or None,
#: imaging options); frames 0 = from 5 frames before release to 10 after impact; -k = a
#: bouncing sheet (restitution 0.5), k frames either side of the first impact
CASES = {
    "l22_tilt2_noise2": (22.0, 1397, 70, 1.106, dict(mm_per_px=0.268, tilt_deg=2.0,
                                                     noise_pct=2.0)),
    "l22_noise3_8bit": (22.0, 1397, 70, 1.106, dict(mm_per_px=0.268, noise_pct=3.0,
                                                    full_well=2e4)),
    "l22_bright": (22.0, 1397, 70, 1.106, dict(mm_per_px=0.268, polarity="bright")),
    "l22_band_10px": (22.0, 1397, 70, None, dict(mm_per_px=0.268, thickness_px=10.0)),
    "l22_line_1px": (22.0, 1397, 70, None, dict(mm_per_px=0.268, thickness_px=1.0)),
    "l22_rgb_16bit": (22.0, 1397, 70, 1.106, dict(mm_per_px=0.268, dtype="uint16",
                                                  channels=3)),
    "l22_fibres_dust": (22.0, 1397, 70, 1.106, dict(mm_per_px=0.268, fibres=3, dust=4)),
    "l08_from_release_500fps": (8.0, 500, 0, 0.24, dict(mm_per_px=0.0976)),
    # restitution 0.5: a bounce of 0.15 T (42 frames) and smaller ones, the peak inside
    "l22_bounce": (22.0, 1397, -55, 1.106, dict(mm_per_px=0.268)),
    # 300 fps with a half-interval shutter: the tip smeared over up to 8 px (across the
    # sheet at the top of its sweep), release to rest
    "l22_blur8px_300fps": (22.0, 300, 0, 1.106, dict(mm_per_px=0.268, exposure=0.5)),
}
_BASE = dict(size=(272, 432), baseline_frac=0.9, noise_pct=0.6, full_well=2e5)


def case_clip(out: Path, name: str) -> Path:
    """Render (once) one of :data:`CASES`."""
    l_eg, fps, n, th, kw = CASES[name]
    clip = out / "clips" / name
    if (clip / "truth.csv").exists():
        return clip
    times, m = None, PrescribedUnfolding(l_eg * 1e-3, restitution=0.5 if n < 0 else 0.0)
    if n == 0:
        n = int(m.duration * fps) + 16
        times = (np.arange(n) - 5) / fps
    elif n < 0:
        times = m.duration + (np.arange(-2 * n) + n) / fps
        n = -2 * n
    return make_clip(clip, l_eg_mm=l_eg, fps=fps, n_frames=n, thickness_mm=th or 1.0,
                     imaging=Imaging(**{**_BASE, **kw}), seed=5, times=times, jobs=2,
                     motion=m)


def accuracy_table(out: Path, *, cases: bool = True) -> pd.DataFrame:
    """The shipped clips, then the harder :data:`CASES` (rendered once into ``out``)."""
    shipped = sorted(ROOT.glob("unfold_*"))
    rows = [{"clip_set": "shipped", **accuracy(folder)} for folder in shipped]
    for name in CASES if cases else ():
        rows.append({"clip_set": "case", **accuracy(case_clip(out, name))})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------- throughput

BENCH_IMAGING = Imaging(size=(1024, 1280), mm_per_px=0.09, noise_pct=0.6, full_well=2e5,
                        baseline_frac=0.9)


def throughput_clip(out: Path, n_frames: int = 1400, *, jobs: int = 2) -> Path:
    """The 1400-frame 1280 x 1024 clip: l_eg = 22 mm, the frame rate chosen so that the
    whole unfolding (release to 10 frames after impact) fills the clip."""
    clip = out / f"clip_{n_frames}x1280x1024"
    if (clip / "truth.csv").exists():
        return clip
    motion = PrescribedUnfolding(0.022)
    fps = (n_frames - 16) / motion.duration
    times = (np.arange(n_frames) - 5) / fps
    return make_clip(clip, l_eg_mm=22.0, fps=fps, n_frames=n_frames, thickness_mm=1.1,
                     imaging=BENCH_IMAGING, seed=1400, times=times, jobs=jobs)


def _rss_mb(who=resource.RUSAGE_SELF) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0


def _subclip(clip: Path, n: int) -> Path:
    """The clip's first ``n`` frames as a scene of their own (links to the same files)."""
    sub = clip.parent / f"{clip.name}_first{n}"
    if not sub.exists():
        sub.mkdir()
        shutil.copy(clip / "scene.toml", sub / "scene.toml")
        for p in sorted(clip.glob("frame_*"))[:n]:
            os.symlink(p.resolve(), sub / p.name)
    return sub


def _analyze(clip: Path, jobs: int) -> tuple[float, object, float]:
    """(wall s, result, CPU s of this process: all of it when jobs = 1)."""
    from ..pipeline import run_scene

    t0, c0 = time.perf_counter(), time.process_time()
    res = run_scene(clip, clip.parent / f"out_{clip.name}", jobs=jobs, overlays=0)
    return time.perf_counter() - t0, res, time.process_time() - c0


def throughput(clip: Path, *, jobs: int = 2) -> dict:
    """Wall time of ``run_scene`` on the clip (PNG decoding included), on a quarter of it
    (memory must not grow with the frames), and of the tracker alone on decoded frames."""
    from ..track import TipTracker, find_unfold_table

    n_all = len(list(clip.glob("frame_*")))
    # memory: one process (jobs=1) on a quarter of the clip, then on all of it; the peak
    # resident size of this process is a high-water mark, so growth would show
    _analyze(_subclip(clip, n_all // 4), 1)
    rss_q = _rss_mb()
    wall_1, _, cpu_1 = _analyze(clip, 1)
    rss_all = _rss_mb()
    load = os.getloadavg()[0]
    wall, res, _ = _analyze(clip, jobs)
    frames = open_frames(clip, "*.png", fps=load_scene(clip).camera.fps)
    n = len(frames)
    # the tracker alone, one process, on frames decoded beforehand (100 at a time)
    table, _ = find_unfold_table([frames[i].image for i in (0, n // 2, n - 1)])
    tracker = TipTracker(table)
    track_s = decode_s = 0.0       # CPU time of this process (one OpenCV thread)
    for a in range(0, n, 100):
        t1 = time.process_time()
        imgs = [(f.image, f.timestamp_s, f.index) for f in frames[a:a + 100]]
        decode_s += time.process_time() - t1
        t1 = time.process_time()
        for img, ts, i in imgs:
            tracker.update(img, ts, index=i)
        track_s += time.process_time() - t1
    truth = pd.read_csv(clip / "truth.csv")
    m = res.measurements
    ok = m.status.isin(MEASURED)
    e = np.hypot(m.tip_x_px - truth.tip_x_px, m.tip_y_px - truth.tip_y_px)[ok]
    pk = res.summary["results"]["peak_speed"]
    scene = load_scene(clip)
    fps = scene.camera.fps
    t_star = true_peak(scene)[0] - float(truth.t_s.iloc[0]) + float(m.t_s.iloc[0])
    meta = scene.meta
    return {"frames": n, "size": "1280x1024", "jobs": jobs, "analyze_wall_s": wall,
            "analyze_ms_per_frame": 1e3 * wall / n,
            "analyze_track_s": res.summary["run"]["measure_s"],
            "analyze_wall_s_1_process": wall_1,
            "analyze_cpu_ms_per_frame_1_process": 1e3 * cpu_1 / n,
            "track_only_cpu_ms_per_frame": 1e3 * track_s / n,
            "decode_cpu_ms_per_frame": 1e3 * decode_s / n,
            "load_average_1min_before_2_process_run": load, "cpus": os.cpu_count(),
            "peak_rss_mb_1_process_quarter_then_all": [rss_q, rss_all],
            "tip_rms_px": float(np.sqrt(np.mean(e ** 2))), "ok": int(ok.sum()),
            "by_search": res.summary["results"]["tracking"]["by_search"],
            "v_star_err_pct": 100 * (pk["v_star_m_s"] / meta["peak_speed_m_s"] - 1),
            "t_star_err_frames": (pk["t_star_s"] - t_star) * fps}


def fd_comparison(acc: pd.DataFrame) -> pd.DataFrame:
    """The smoothing differentiator against the plain central finite difference, per clip:
    the speed's RMS error over the frames in flight (% of v*), the error of v* (%) and of
    its time (frames), and how many times smaller the smoothing's speed error is."""
    out = pd.DataFrame({
        "clip": acc["clip"], "tip_rms_px": acc["tip_rms_px"],
        "speed_rms_pct_smooth": acc["speed_rms_pct"], "speed_rms_pct_fd": acc["fd_speed_rms_pct"],
        "v_star_err_pct_smooth": acc["peak_err_pct"], "v_star_err_pct_fd": acc["fd_peak_err_pct"],
        "t_star_err_frames_smooth": acc["peak_time_err_frames"],
        "t_star_err_frames_fd": acc["fd_peak_time_err_frames"]})
    out["speed_rms_ratio_fd_over_smooth"] = out.speed_rms_pct_fd / out.speed_rms_pct_smooth
    return out


def fd_noise_sweep(noises_px=(0.02, 0.05, 0.1, 0.2, 0.5), *, l_eg_mm: float = 22.0,
                   fps: float = 1397.0, mm_per_px: float = 0.268, seeds: int = 20,
                   clip_frames: int | None = None) -> pd.DataFrame:
    """Both differentiators on the exact tip positions of a whole unfolding (release to
    impact; or the flight within the last ``clip_frames`` frames of a clip ending 10 frames
    after impact, as the shipped clips) with white noise of each size added (px, each
    coordinate): speed RMS in flight (% of v*), v* error (%) and t* error (frames), as RMS
    over ``seeds`` noise draws."""
    motion = PrescribedUnfolding(l_eg_mm * 1e-3)
    t = np.arange(int(motion.duration * fps)) / fps
    if clip_frames:
        t = clip_times(motion, fps, clip_frames)
        t = t[t < motion.duration]
    pos, vel = motion.tip(t)
    v_true = np.hypot(*vel.T) * 1e3
    # v* against the motion's largest speed, t* against the definition (prescribed_peak)
    v_star, t_star = motion.peak_speed * 1e3, prescribed_peak(motion)[0]
    rows = []
    for sigma in noises_px:
        acc = {k: [] for k in ("s_rms", "f_rms", "s_pk", "f_pk", "s_t", "f_t")}
        for seed in range(seeds):
            rng = np.random.default_rng(seed)
            x = pos[:, 0] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
            y = pos[:, 1] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
            sm, fd = tip_velocity(t, x, y), finite_difference(t, x, y)
            inner = slice(1, -1)
            acc["s_rms"].append(np.sqrt(np.nanmean((sm.speed - v_true)[inner] ** 2)))
            acc["f_rms"].append(np.sqrt(np.nanmean((fd.speed - v_true)[inner] ** 2)))
            pk = peak_speed(sm, n_boot=0)
            acc["s_pk"].append(pk.v_star - v_star)
            acc["s_t"].append(pk.t_star - t_star)
            k = int(np.nanargmax(fd.speed[inner])) + 1
            acc["f_pk"].append(fd.speed[k] - v_star)
            acc["f_t"].append(t[k] - t_star)
        rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in acc.items()}
        rows.append({"noise_px": sigma, "speed_rms_pct_smooth": 100 * rms["s_rms"] / v_star,
                     "speed_rms_pct_fd": 100 * rms["f_rms"] / v_star,
                     "v_star_err_pct_smooth": 100 * rms["s_pk"] / v_star,
                     "v_star_err_pct_fd": 100 * rms["f_pk"] / v_star,
                     "t_star_err_frames_smooth": rms["s_t"] * fps,
                     "t_star_err_frames_fd": rms["f_t"] * fps})
    return pd.DataFrame(rows)


def interval_coverage(noises_px=(0.03, 0.1), *, seeds: int = 40, n_boot: int = 200,
                      l_eg_mm: float = 22.0, fps: float = 1397.0,
                      mm_per_px: float = 0.268) -> pd.DataFrame:
    """How often the 95% intervals of v* and t* hold the truth: exact positions of the
    flight with white noise added, the whole unfolding and the 70-frame layout."""
    motion = PrescribedUnfolding(l_eg_mm * 1e-3)
    t_def = prescribed_peak(motion)[0]
    rows = []
    for layout, t, pos in flight_layouts(motion, fps):
        for sigma in noises_px:
            hit_v = hit_t = 0
            for seed in range(seeds):
                rng = np.random.default_rng(100 + seed)
                x = pos[:, 0] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
                y = pos[:, 1] * 1e3 + rng.normal(0, sigma * mm_per_px, t.size)
                pk = peak_speed(tip_velocity(t, x, y), n_boot=n_boot, rng=seed)
                hit_v += pk.v_star_ci[0] <= motion.peak_speed * 1e3 <= pk.v_star_ci[1]
                hit_t += pk.t_star_ci[0] <= t_def <= pk.t_star_ci[1]
            rows.append({"layout": layout, "noise_px": sigma, "draws": seeds,
                         "v_star_ci_coverage": hit_v / seeds,
                         "t_star_ci_coverage": hit_t / seeds})
    return pd.DataFrame(rows)


def main(out_dir, *, throughput_frames: int = 1400) -> pd.DataFrame:
    """``foldvision bench track``: the accuracy table (bench_track_accuracy.csv) and the
    throughput (bench_track_throughput.json) into ``out_dir``, where the rendered clips are
    cached (about 4 min to render them the first time, 1 min to measure)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    acc = accuracy_table(out)
    acc.to_csv(out / "bench_track_accuracy.csv", index=False)
    with pd.option_context("display.width", 250, "display.max_columns", 30):
        print(acc.drop(columns=["peak_ci_pct"]).to_string(float_format=lambda v: f"{v:.3f}"))
        fd = fd_comparison(acc)
        fd.to_csv(out / "bench_track_fd.csv", index=False)
        print("\nsmoothing differentiator (local quadratics, window from the data) against a "
              "plain central finite difference,\non the same tracked positions: speed RMS in "
              "flight and v* in % of the true v*, t* in frames")
        print(fd.to_string(float_format=lambda v: f"{v:.3f}"))
        sweep = fd_noise_sweep()
        sweep.to_csv(out / "bench_track_fd_noise.csv", index=False)
        print("\nthe same on exact positions of a whole unfolding (l_eg 22 mm, 1397 fps, "
              "0.268 mm/px) with white noise added: RMS over 20 draws")
        print(sweep.to_string(float_format=lambda v: f"{v:.3f}"))
        late = fd_noise_sweep(clip_frames=70)
        late.to_csv(out / "bench_track_fd_noise_70frames.csv", index=False)
        print("\n... and on the flight within a 70-frame clip ending 10 frames after impact "
              "(the shipped clips' layout: the peak 9 frames from the first)")
        print(late.to_string(float_format=lambda v: f"{v:.3f}"))
        cov = interval_coverage()
        cov.to_csv(out / "bench_track_interval_coverage.csv", index=False)
        print("\nhow often the 95% intervals of v* and t* hold the truth (noise on exact "
              "positions, l_eg 22 mm, 1397 fps)")
        print(cov.to_string(float_format=lambda v: f"{v:.3f}"))
        study = peak_time_study()
        study.to_csv(out / "bench_track_peak_time_study.csv", index=False)
        print(peak_time_summary(study))
        sim = simulated_peak_study()
        sim.to_csv(out / "bench_track_simulated_peak_study.csv", index=False)
        print(simulated_peak_summary(sim))
    print(f"\nrendering the {throughput_frames}-frame clip unless cached "
          f"(~{0.15 * throughput_frames:.0f} s on 2 cores)")
    clip = throughput_clip(out, throughput_frames)
    thr = throughput(clip)
    (out / "bench_track_throughput.json").write_text(json.dumps(thr, indent=2))
    for k, v in thr.items():
        print(f"{k:34s} {v:.4g}" if isinstance(v, float) else f"{k:34s} {v}")
    print(f"\nwrote {out / 'bench_track_accuracy.csv'} and "
          f"{out / 'bench_track_throughput.json'}; {os.cpu_count()} CPUs")
    return acc
