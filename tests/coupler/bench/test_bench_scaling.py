"""``coupler bench scaling`` at a tiny size: every configuration runs (mpirun -np 2 too),
the ranks own all particles between them and exchange a halo."""
import json
import shutil

import pytest

from coupler.bench import scaling


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="needs mpirun (apt-get install openmpi-bin; ./dev.sh sets it up)")
def test_scaling_bench_runs_every_configuration(tmp_path, capsys):
    out = tmp_path / "scaling.json"
    assert scaling.main(particles=4000, steps=2, ranks=2, json_path=str(out), repeats=1) == 0
    rows = json.loads(out.read_text())["rows"]
    assert [(r["case"], r["ranks"], r["threads"]) for r in rows] == [
        ("dam_break", 1, 1), ("dam_break", 1, 2), ("dam_break", 2, 1),
        ("settling", 1, 1), ("settling", 1, 2), ("settling", 2, 1)]
    for r in rows:
        assert r["ms_per_step"] > 0 and len(r["ms_per_step_runs"]) == 1
        assert sum(q["own"] for q in r["per_rank"]) == r["particles"]
        if r["ranks"] == 2:
            assert all(q["halo_mean"] > 0 for q in r["per_rank"])
            assert abs(r["per_rank"][0]["own"] - r["per_rank"][1]["own"]) < 0.2 * r["particles"]
    assert rows[0]["speedup"] == 1.0 and rows[3]["speedup"] == 1.0
    assert "speed-up" in capsys.readouterr().out
