"""Run under mpirun by tests/sph/test_parallel.py: a doubly periodic Taylor-Green vortex
(viscosity, density diffusion, shifting; coupler.studies.fluid.taylor_green_setup) on the
MPI ranks with the boxes never re-cut, against the same vortex in one process (rank 0 runs
it too). Prints one JSON line on rank 0: the largest differences of position (m, minimum
image: a particle on a periodic face may sit at lo on one side and just below hi on the
other), velocity (m/s) and density (kg/m^3), the halo received per evaluation, the boxes.

    mpirun -np R python tests/sph/periodic_ranks.py [n] [steps]
"""
import json
import sys

import numpy as np
from mpi4py import MPI

import sph.parallel as P
from coupler.studies.fluid import taylor_green_setup
from sph.solver import FluidSolver


def main(n: int, steps: int) -> None:
    P.IMBALANCE = float("inf")  # fixed boxes: the runs differ by summation order only
    comm = MPI.COMM_WORLD
    f = P.DistributedFluid(*taylor_green_setup(n, shifting=True), comm)
    for _ in range(steps):
        f.step()
    got = f.gathered()
    halos = comm.gather(float(np.mean(f.halo_counts)), root=0)
    if comm.Get_rank() != 0:
        return
    ref = FluidSolver(*taylor_green_setup(n, shifting=True))
    for _ in range(steps):
        ref.step()
    period = ref.box_hi - ref.box_lo
    d = got["position"] - ref.x
    d[:, :2] -= period[:2] * np.round(d[:, :2] / period[:2])  # both axes periodic
    print(json.dumps({"ranks": comm.Get_size(), "time": [f.time, ref.time], "dx": float(np.abs(d).max()),
                      "dv": float(np.abs(got["velocity"] - ref.v).max()),
                      "drho": float(np.abs(got["density"] - ref.rho).max()),
                      "halo": halos, "images_serial": ref.counters["periodic_images"] / ref.counters["evaluations"],
                      "boxes": np.where(np.isfinite(f.boxes), f.boxes, 0.0)[:, :, :2].tolist()}))


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 30, int(sys.argv[2]) if len(sys.argv) > 2 else 40)
