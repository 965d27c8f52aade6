"""A non-editable install, run from outside the checkout, finds all its data.

The wheel goes into a fresh virtual environment without system site packages
(the base interpreter may hold nothing). Its dependencies come from the
environment running pytest: a ``.pth`` file in the new environment adds that
environment's site-packages (with their own ``.pth`` files) *after* its own, so
nothing is downloaded and the wheel's copy of tissuesim is the one imported.
"""

import json
import site
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run(*cmd, cwd: Path) -> subprocess.CompletedProcess:
    """Run ``cmd``; on failure, fail the test with its stderr (the reason), not a bare
    CalledProcessError."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd)
    if proc.returncode != 0:
        pytest.fail(
            f"{' '.join(map(str, cmd))} exited {proc.returncode}\n"
            f"--- stderr ---\n{proc.stderr}\n--- stdout ---\n{proc.stdout}",
            pytrace=False,
        )
    return proc


def outer_site_dirs() -> list[str]:
    """Where the running interpreter finds its packages."""
    dirs = [*site.getsitepackages(), sysconfig.get_path("purelib"), sysconfig.get_path("platlib")]
    if site.ENABLE_USER_SITE:
        dirs.append(site.getusersitepackages())
    return list(dict.fromkeys(d for d in dirs if Path(d).is_dir()))


@pytest.fixture(scope="module")
def venv(tmp_path_factory):
    root = tmp_path_factory.mktemp("install")
    wheels = root / "wheels"
    run(sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", wheels, REPO, cwd=root)
    env = root / "venv"
    run(sys.executable, "-m", "venv", "--without-pip", env, cwd=root)
    py = env / "bin" / "python"
    inner = run(py, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=root)
    lines = "".join(f"import site; site.addsitedir({d!r})\n" for d in outer_site_dirs())
    (Path(inner.stdout.strip()) / "zz_outer_environment.pth").write_text(lines)
    wheel = next(wheels.glob("tissuesim-*.whl"))
    run(
        sys.executable,
        "-m",
        "pip",
        "--python",
        py,
        "install",
        "--no-deps",
        "--no-index",
        "-q",
        wheel,
        cwd=root,
    )
    return root, env


def test_wheel_install_finds_data_models_and_scenes(venv):
    root, env = venv
    code = (
        "import json, sys, tissuesim, tissuesim.paths as p, tissuesim.library as l;"
        "print(json.dumps([tissuesim.__file__, str(p.MODELS_PATH), str(p.SCENES_PATH),"
        " (p.MODELS_PATH / 'README.md').is_file(), len(l.entries())]))"
    )
    out = run(env / "bin" / "python", "-c", code, cwd=root)
    pkg, models, scenes, has_readme, n = json.loads(out.stdout)
    assert str(env) in pkg and str(env) in models and str(env) in scenes
    assert has_readme and n >= 25


def test_the_new_environment_sees_only_what_the_running_one_sees(venv):
    """No --system-site-packages: the base interpreter's packages are not on the new
    environment's path unless the running environment uses them too."""
    root, env = venv
    out = run(
        env / "bin" / "python", "-c", "import json, sys; print(json.dumps(sys.path))", cwd=root
    )
    base = sysconfig.get_path(
        "purelib", vars={"base": sys.base_prefix, "platbase": sys.base_prefix}
    )
    inner = json.loads(out.stdout)
    assert (base in inner) == (base in sys.path), (base, inner)
    assert "include-system-site-packages = false" in (env / "pyvenv.cfg").read_text()


def test_wheel_ships_every_model_folder_scene_loadable(venv):
    """The Menagerie files of each model folder ship, and each scene compiles where installed."""
    root, env = venv
    code = (
        "import json, mujoco, tissuesim.paths as p;"
        "print(json.dumps({d.name: mujoco.MjModel.from_xml_path(str(d / 'scene.xml')).nbody"
        " for d in sorted(p.MODELS_PATH.iterdir()) if d.is_dir()}))"
    )
    out = run(env / "bin" / "python", "-c", code, cwd=root)
    bodies = json.loads(out.stdout)
    assert sorted(bodies) == sorted(p.name for p in (REPO / "models").iterdir() if p.is_dir())
    assert all(n > 1 for n in bodies.values())  # more than the world body


def test_installed_console_script_runs_the_main_job(venv):
    """``tissuesim palpate`` (the README's main job, shortened) from the wheel: the PSM
    model, the indenters and the world come from the installed package."""
    root, env = venv
    cmd = [env / "bin" / "tissuesim", "palpate", "--grid", "4", "--hold", "0.2s", "--json"]
    summary = json.loads(run(*cmd, cwd=root).stdout)
    assert summary["tissue"] == "beef-liver-nonlinear-specific" and summary["arm"] == "psm"
    assert summary["peak_force_N"] > 0.5
    for name in ("palpate.csv", "palpate.png", "palpate.rrd"):
        assert (root / "tissuesim-out" / name).stat().st_size > 0


def test_installed_simulate_runs(venv):
    root, env = venv
    cmd = [env / "bin" / "tissuesim", "simulate", "--hold", "2s", "--json", "--no-plot"]
    summary = json.loads(run(*cmd, cwd=root).stdout)
    assert summary["tissue"] == "beef-liver-nonlinear"
    assert (root / "tissuesim-out" / "simulate.csv").is_file()


def test_installed_version(venv):
    root, env = venv
    out = run(env / "bin" / "tissuesim", "--version", cwd=root).stdout
    import tomllib

    meta = tomllib.loads((Path(REPO) / "pyproject.toml").read_text())
    assert out.strip() == f"tissuesim {meta['project']['version']}"
