"""`coupler study fluid`: its quick form writes every table and plot, and particle shifting
keeps a Taylor-Green vortex's decay near exp(-16 pi^2 nu t) where plain WCSPH does not."""
import json

import numpy as np
import pytest

from coupler.studies.fluid import main, taylor_green


def test_quick_study_writes_its_tables_and_plots(tmp_path):
    assert main(tmp_path, quick=True, log=lambda *a, **k: None) == 0
    for name in ("fluid_study.md", "fluid_study.json", "fluid_channel_profiles.png", "fluid_taylor_green.png",
                 "fluid_dam_break_probe.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    data = json.loads((tmp_path / "fluid_study.json").read_text())
    assert max(max(r["errors"]) for r in data["channel"]) < 0.02  # the channel flows against their series
    assert {r["option"] for r in data["dam_break"]} >= {"paper (AV 0.1)", "+ density diffusion"}


def test_shifting_keeps_the_taylor_green_decay():
    """Re = 100, 32 x 32 particles, one decay time: without shifting the lattice tears at the
    stagnation points and the energy decays twice as fast (measured +104 %); with shifting
    +7.8 % (+22.5 % at 50^2, +1.5 % at 64^2: the error is erratic in resolution). Known
    defect: with shifting the mean density creeps up ~1.2 % (the continuity equation does not
    see the shift's change of particle volume; delta+-SPH's ALE terms are not implemented)."""
    plain = taylor_green(32, shifting=False)
    shifted = taylor_green(32, shifting=True)
    assert plain["rate_error"] > 0.5, plain["rate_error"]
    assert abs(shifted["rate_error"]) < 0.15, shifted["rate_error"]
    assert shifted["rho_range"][1] < 1000.0 * 1.02 and shifted["rho_range"][0] > 1000.0 * 0.98
    assert np.isfinite(shifted["ke"]).all()
