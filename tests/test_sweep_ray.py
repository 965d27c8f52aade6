"""The same specs on the local pool and on a local Ray instance give the same tables.

Ray starts once for the module (it takes seconds) with two CPUs and no dashboard."""

import contextlib
import io as text_io
import json
from pathlib import Path

import pytest

from tissuesim.cli import main
from tissuesim.sweep import table

ray = pytest.importorskip("ray")

DATA = Path(__file__).parent / "data" / "ecoflex-specimens"
PALPATE = """
command = "palpate"
seed = 9
[options]
grid = 2
hold = "0.1s"
[grid]
tissue = ["beef-liver-nonlinear-specific", "phase2-2"]
indenter = ["flat", "sphere"]
"""
POPULATION = f"""
seed = 4
[population]
model = "kelvin-voigt"
starts = 2
[population.materials]
"ecoflex-00-30" = ["{DATA}/EF30_0T_A*.csv"]
"ecoflex-00-10" = ["{DATA}/EF10_0T_A*.csv"]
"""


@pytest.fixture(scope="module")
def local_ray(tmp_path_factory):
    library = tmp_path_factory.mktemp("ray-library")  # the workers never see the user's
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        logging_level="ERROR",
        runtime_env={"env_vars": {"TISSUESIM_LIBRARY": str(library)}},
    )
    yield
    ray.shutdown()


def sweep(spec: Path, out: Path, *args: str) -> dict:
    buf = text_io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(text_io.StringIO()):
        code = main(["sweep", str(spec), "--out-dir", str(out), "--json", *args])
    assert code == 0
    return json.loads(buf.getvalue())


def comparable(out: Path) -> list[dict]:
    """The table without the columns that time the machine (wall times, host)."""
    rows = table.read(out / "table.parquet")
    drop = set(table.machine_columns(rows[0]))
    return [{k: v for k, v in r.items() if k not in drop} for r in rows]


@pytest.mark.parametrize(
    ("text", "workers"), [(PALPATE, "2"), (POPULATION, "1")], ids=["palpate", "population"]
)
def test_local_and_ray_give_identical_tables(text, workers, tmp_path, local_ray):
    spec = tmp_path / "spec.toml"
    spec.write_text(text)
    local = sweep(spec, tmp_path / "local", "--workers", workers)
    remote = sweep(spec, tmp_path / "ray", "--engine", "ray")
    assert (local["engine"], remote["engine"]) == ("local", "ray")
    assert remote["ran"] == local["ran"] == len(comparable(tmp_path / "local"))
    a, b = comparable(tmp_path / "local"), comparable(tmp_path / "ray")
    assert a == b  # inputs, seeds, statuses, errors and every summary output
    assert {r["status"] for r in a} == ({"ok", "failed"} if text is PALPATE else {"ok"})
    for r in a:  # and the runs' own data files, byte for byte (the JSON ones hold timings)
        for path in sorted((tmp_path / "local" / "runs" / r["task_id"]).glob("*.csv")):
            twin = tmp_path / "ray" / "runs" / r["task_id"] / path.name
            assert path.read_bytes() == twin.read_bytes(), path.name
    again = sweep(spec, tmp_path / "local", "--engine", "ray")  # Ray resumes a local sweep
    assert again["ran"] == 0 and again["skipped"] == local["ran"]
    if text is POPULATION:
        pops = [
            json.loads((tmp_path / d / "population.json").read_text()) for d in ("local", "ray")
        ]
        assert pops[0] == pops[1]
