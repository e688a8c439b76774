"""The unfolding in PyElastica (optional; ``pip install foldvision[bench]``).

The same sheet as :func:`foldvision.dynamics.simulate_unfolding` (same nodes, same units:
l_eg, sqrt(l_eg / g), rho h w = 1, B = 1) as a Cosserat rod of circular section, radius r:
density 1 / (pi r^2) and E = 4 / (pi r^4) give unit mass per length and EI = 1. PyElastica
rods are extensible and shearable, so inextensibility is approached by stiffness: the axial
stiffness EA = 4 / r^2 holds the stretch at T r^2 / 4 (T ~ 3 the loop's tension; 1e-4 for
r = 0.01), and its explicit (position Verlet) step must resolve the axial waves of speed
2 / r: dt ~ dl r / 2. The table is ``RodPlaneContact`` (a penalty spring k with damping nu),
its surface one radius below the centreline plane, frictionless (the benchmark problem is
mu = 0, which both codes treat exactly alike).
"""
from __future__ import annotations

import time

import numpy as np


def available() -> bool:
    try:
        import elastica  # noqa: F401
    except ImportError:
        return False
    return True


def simulate(x0: np.ndarray, *, dt_factor: float = 0.2, radius: float = 0.01,
             t_max: float = 20.0) -> dict:
    """Release the sheet with nodes ``x0`` (N + 1, 2); step until the tip lands."""
    import elastica as ea

    n = x0.shape[0] - 1
    dl = float(np.mean(np.linalg.norm(np.diff(x0, axis=0), axis=1)))
    length = dl * n
    r = radius
    rho = 1.0 / (np.pi * r**2)
    E = 4.0 / (np.pi * r**4)

    class Sim(ea.BaseSystemCollection, ea.Forcing, ea.Contact):
        pass

    sim = Sim()
    pos = np.zeros((3, n + 1))
    pos[:2] = x0.T
    tang = np.diff(pos, axis=1)
    tang /= np.linalg.norm(tang, axis=0)
    normal = np.array([0.0, 0.0, 1.0])
    directors = np.zeros((3, 3, n))
    directors[0] = normal[:, None]
    directors[1] = np.cross(tang.T, normal).T
    directors[2] = tang
    rod = ea.CosseratRod.straight_rod(
        n, pos[:, 0], tang[:, 0], normal, length, r, rho, youngs_modulus=E,
        shear_modulus=E / 3.0, position=pos, directors=directors)
    sim.append(rod)
    plane = ea.Plane(plane_origin=np.array([0.0, -r, 0.0]), plane_normal=np.array([0.0, 1.0, 0.0]))
    sim.append(plane)
    sim.add_forcing_to(rod).using(ea.GravityForces, acc_gravity=np.array([0.0, -1.0, 0.0]))
    # contact spring: the lower layer's weight per element (dl) sinks it by 1e-4 r-scale;
    # critical damping makes the landing inelastic, like the constrained code's
    k = dl / (1e-2 * r)
    sim.detect_contact_between(rod, plane).using(ea.RodPlaneContact, k=k,
                                                 nu=2.0 * np.sqrt(k * dl))
    sim.finalize()
    stepper = ea.PositionVerlet()
    # the stiffest mode is shear against the section's rotary inertia, omega ~ 2.3 / r^2
    # (the axial waves, dl r / 2, come next): dt_factor x r^2
    dt = dt_factor * r**2
    t, steps = 0.0, 0
    left, peak, t_peak, impact = False, 0.0, float("nan"), float("nan")
    c0 = time.process_time()
    speeds = []
    while t < t_max:
        t = float(stepper.step(sim, t, dt))
        steps += 1
        y_tip = rod.position_collection[1, -1]
        v = float(np.hypot(*rod.velocity_collection[:2, -1]))
        if not np.isfinite(v):
            return {"status": 3, "message": f"blew up at t = {t:.4f}", "C": float("nan"),
                    "cpu_s": time.process_time() - c0, "dt": dt, "steps": steps}
        if y_tip > 0.05:
            left = True
        if left and y_tip <= 0.0:
            impact = t
            break
        if v > peak:
            peak, t_peak = v, t
        if steps % 200 == 0:
            speeds.append((t, v))
    status = 0 if np.isfinite(impact) else 1
    return {"status": status, "message": "tip struck the table" if status == 0 else "t_max",
            "C": peak, "peak_time": t_peak, "impact_time": impact,
            "impact_x": float(rod.position_collection[0, -1]), "cpu_s": time.process_time() - c0,
            "dt": dt, "steps": steps, "n_segments": n, "radius": r}


def warm_up() -> None:
    """Compile PyElastica's numba kernels once, outside every timing."""
    x0 = np.column_stack([np.linspace(0, 1, 9), np.zeros(9) + 1.0])
    simulate(x0, t_max=1e-3)
