"""Run under mpirun by tests/sph/test_parallel.py: a doubly periodic Taylor-Green vortex
(viscosity, density diffusion, shifting) on the MPI ranks with the boxes never re-cut,
against the same vortex in one process (rank 0 runs it too). Prints one JSON line on rank 0:
the largest differences of position (m), velocity (m/s) and density (kg/m^3), the halo
received per evaluation, and the boxes.

    mpirun -np R python tests/sph/periodic_ranks.py [n] [steps]
"""
import json
import sys

import numpy as np
from mpi4py import MPI

import sph.parallel as P
from sph.eos import density_from_pressure, tait_B
from sph.params import FluidState, SPHParams
from sph.solver import FluidSolver
import os
DIFF = os.environ.get("DIFF", "1") == "1"
SHIFT = os.environ.get("SHIFT", "1") == "1"


def setup(n: int):
    L = U = 1.0
    nu, c_s, rho0, s = U * L / 100.0, 10.0 * U, 1000.0, L / n
    g = (np.arange(n) + 0.5) * s
    X, Y = np.meshgrid(g, g)
    x = np.zeros((n * n, 3))
    x[:, 0], x[:, 1] = X.ravel(), Y.ravel()
    k = 2 * np.pi / L
    v = np.zeros_like(x)
    v[:, 0] = -U * np.cos(k * x[:, 0]) * np.sin(k * x[:, 1])
    v[:, 1] = U * np.sin(k * x[:, 0]) * np.cos(k * x[:, 1])
    p = -rho0 * U * U / 4 * (np.cos(2 * k * x[:, 0]) + np.cos(2 * k * x[:, 1]))
    B = tait_B(c_s, rho0)
    params = SPHParams(dim=2, h=1.3 * s, rho0=rho0, c_s=c_s, B=B, laminar_viscosity=True, nu=nu,
                       density_diffusion=DIFF, particle_shifting=SHIFT, spacing=s, pair_d0=0.25 * s,
                       periodic=(True, True, False), box_lo=np.zeros(3), box_hi=np.array([L, L, 0.0]))
    return params, FluidState(x, v, density_from_pressure(p, rho0, B), np.full(n * n, rho0 * s * s))


def main(n: int, steps: int) -> None:
    P.IMBALANCE = float("inf")  # fixed boxes: the runs differ by summation order only
    comm = MPI.COMM_WORLD
    f = P.DistributedFluid(*setup(n), comm)
    for _ in range(steps):
        f.step()
    got = f.gathered()
    halo = float(np.mean(f.halo_counts))
    halos = comm.gather(halo, root=0)
    if comm.Get_rank() != 0:
        return
    ref = FluidSolver(*setup(n))
    for _ in range(steps):
        ref.step()
    print(json.dumps({"ranks": comm.Get_size(), "time": [f.time, ref.time],
                      "dx": float(np.abs(got["position"] - ref.x).max()),
                      "dv": float(np.abs(got["velocity"] - ref.v).max()),
                      "drho": float(np.abs(got["density"] - ref.rho).max()),
                      "halo": halos, "images_serial": ref.counters["periodic_images"] / ref.counters["evaluations"],
                      "boxes": np.where(np.isfinite(f.boxes), f.boxes, 0.0)[:, :, :2].tolist()}))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30, int(sys.argv[2]) if len(sys.argv) > 2 else 40)
