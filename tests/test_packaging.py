"""The project as an installed package: a built wheel, installed without the checkout, works from elsewhere.

The wheel is built from a copy of the checkout (no stale ``build/`` or ``*.egg-info`` of an
earlier build leaks into it) with ``pip wheel --no-deps --no-build-isolation``, and installed
with ``--no-deps --no-index`` into a fresh ``venv --without-pip``; a ``.pth`` file then names
this venv's site-packages, so the dependencies are the project's own but this package's
editable install is not (a ``.pth`` line only adds a folder to ``sys.path``, it does not run
the folder's own ``.pth`` files, where the editable finder hooks in). Offline, and about a
minute in all on a busy 2-core machine.
"""

from __future__ import annotations

import dataclasses
import email.parser
import json
import os
import pathlib
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile

import pytest
import yaml

ROOT = pathlib.Path(__file__).resolve().parents[1]
MAX_WHEEL_BYTES = 30 * 1024 * 1024
# Not build inputs: a copy without them builds like a fresh clone.
_NOT_SOURCES = (".git", ".venv", "build", "dist", "*.egg-info", "runs", "logs", "__pycache__", ".*_cache")
_TIMEOUT = 600


def _env() -> dict[str, str]:
    """The environment for the subprocesses: no PYTHONPATH (it would reach the checkout), pip offline."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP")}
    env["PIP_DISABLE_PIP_VERSION_CHECK"] = "1"
    env["PIP_NO_INPUT"] = "1"
    return env


def _run(cmd: list[str], cwd: pathlib.Path) -> subprocess.CompletedProcess:
    proc = subprocess.run(cmd, cwd=cwd, env=_env(), capture_output=True, text=True, timeout=_TIMEOUT)
    assert proc.returncode == 0, f"{cmd} failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def _dependency_paths() -> list[str]:
    """This interpreter's ``sys.path`` folders beyond the standard library, none in the checkout.

    Its site-packages and whatever its ``.pth`` files added (a venv layered on another), but
    not the editable install, which is an import hook rather than a path.
    """
    # The base interpreter's own folders: the fresh venv, made from the same base, has them.
    # (Not sysconfig's "platstdlib": inside a venv that is the venv's lib/, above its site-packages.)
    in_venv = sys.base_prefix != sys.prefix
    stdlib = [pathlib.Path(sys.base_prefix if in_venv else sysconfig.get_path("stdlib")).resolve()]
    venv = pathlib.Path(sys.prefix).resolve()  # the Makefile's .venv lies inside the checkout
    paths = []
    for entry in sys.path:
        path = pathlib.Path(entry or ".").resolve()
        in_checkout = path.is_relative_to(ROOT) and not path.is_relative_to(venv)
        if path.is_dir() and not in_checkout and not any(path.is_relative_to(p) for p in stdlib):
            paths.append(str(path))
    return list(dict.fromkeys(paths))


@dataclasses.dataclass
class Installed:
    """A wheel of the checkout and a fresh venv it is installed in."""

    wheel: pathlib.Path
    python: pathlib.Path
    prefix: pathlib.Path


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Installed:
    """Build the wheel (once per worker) and install it alone into a fresh venv that sees our dependencies."""
    tmp = tmp_path_factory.mktemp("packaging")
    src, dist, prefix = tmp / "src", tmp / "dist", tmp / "venv"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(*_NOT_SOURCES))
    pip = [sys.executable, "-m", "pip"]
    _run([*pip, "wheel", "--no-deps", "--no-build-isolation", "--no-index", "-w", dist, src], tmp)
    (wheel,) = dist.glob("sb3_odirl-*.whl")

    _run([sys.executable, "-m", "venv", "--without-pip", prefix], tmp)
    python = prefix / "bin" / "python"
    # Installed before the .pth exists: pip then sees an empty venv, not the editable install.
    _run([*pip, "--python", python, "install", "--no-deps", "--no-index", wheel], tmp)
    purelib = "import sysconfig; print(sysconfig.get_path('purelib'))"
    site = pathlib.Path(_run([python, "-c", purelib], tmp).stdout.strip())
    (site / "project_dependencies.pth").write_text("".join(f"{p}\n" for p in _dependency_paths()))
    return Installed(wheel, python, prefix)


def test_wheel_holds_the_code_configs_and_bundled_data_under_30_mb(installed: Installed) -> None:
    assert installed.wheel.stat().st_size < MAX_WHEEL_BYTES, f"{installed.wheel.stat().st_size / 2**20:.1f} MB"
    with zipfile.ZipFile(installed.wheel) as z:
        names = set(z.namelist())
        dist_info = next(n.split("/")[0] for n in names if n.endswith(".dist-info/METADATA"))
        meta = email.parser.Parser().parsestr(z.read(f"{dist_info}/METADATA").decode())
        entry_points = z.read(f"{dist_info}/entry_points.txt").decode()
    # Every module of both packages, subpackages included (`packages` in setup.cfg does not recurse).
    for package, folder in (("sb3_odirl", ROOT / "sb3_odirl"), ("odirl_envs", ROOT / "envs")):
        for path in folder.rglob("*.py"):
            assert f"{package}/{path.relative_to(folder).as_posix()}" in names
    # The hyperparameters (all of them) and every pair's bundled expert, demonstrations and stats.
    configs = sorted(p.name for p in (ROOT / "zoo_configs").glob("*.yml"))
    assert configs and all(f"sb3_odirl/zoo_configs/{name}" in names for name in configs)
    for path in (ROOT / "envs" / "data").rglob("*"):
        if path.is_file():
            assert f"odirl_envs/data/{path.relative_to(ROOT / 'envs' / 'data').as_posix()}" in names

    assert meta["Name"] == "sb3-odirl" and meta["Version"]
    assert meta["Summary"] and meta["License"] and meta["Requires-Python"]
    assert meta["Description-Content-Type"] == "text/markdown"
    assert meta.get_payload().lstrip().startswith("# sb3-odirl"), "long description is not the README"
    assert any(c.startswith("Programming Language :: Python :: 3.11") for c in meta.get_all("Classifier"))
    for script in ("sb3-odirl-train = sb3_odirl.train:main", "sb3-odirl-enjoy", "sb3-odirl-experts"):
        assert script in entry_points
    assert "__root__ = odirl_envs:register_envs" in entry_points
    assert (installed.prefix / "bin" / "sb3-odirl-train").is_file()


def test_installed_wheel_makes_envs_loads_demonstrations_and_trains_outside_the_checkout(
    installed: Installed, tmp_path: pathlib.Path
) -> None:
    script = textwrap.dedent(
        """
        import json, sys
        import gymnasium
        env = gymnasium.make("OdirlAnt-target-v0")  # registered by the installed entry point alone
        env.reset(seed=0)
        env.step(env.action_space.sample())
        env.close()
        import odirl_envs, sb3_odirl
        from odirl_envs.bundled import load_demonstrations, load_stats
        from sb3_odirl.zoo.config import config_dir
        demos = load_demonstrations("OdirlAnt")
        print(json.dumps({
            "files": [sb3_odirl.__file__, odirl_envs.__file__, str(config_dir())],
            "sys_path": sys.path,
            "demos": [len(demos), sum(len(t.acts) for t in demos)],
            "stats": [load_stats("OdirlAnt")["demonstrations"][k] for k in ("episodes", "transitions")],
            "maze_target_demos": len(load_demonstrations("OdirlPointMaze", domain="target")),
        }))
        """
    )
    out = json.loads(_run([installed.python, "-c", script], tmp_path).stdout.strip().splitlines()[-1])
    prefix = str(installed.prefix.resolve())
    assert all(str(pathlib.Path(f).resolve()).startswith(prefix) for f in out["files"]), out["files"]
    venv = (
        pathlib.Path(sys.prefix).resolve()
    )  # the project venv may lie inside the checkout; "" is the cwd, outside it  ("" is the subprocess cwd, outside it)
    in_checkout = [
        p
        for p in out["sys_path"]
        if p and pathlib.Path(p).resolve().is_relative_to(ROOT) and not pathlib.Path(p).resolve().is_relative_to(venv)
    ]
    assert not in_checkout, f"the checkout is on sys.path: {in_checkout}"
    assert out["demos"] == out["stats"] and out["demos"][0] > 0
    assert out["maze_target_demos"] > 0

    # rl-zoo's train with the packaged hyperparameters. The maze's ODIRL entry behaviour-clones
    # 500k samples before training (bc_pretrain_samples, 10-20 s); -params turns that off so
    # one 2,048-step round keeps this check to about 20 s. -params also checks overrides work.
    cmd = ["-m", "sb3_odirl.train", "--algo", "odirl", "--env", "OdirlPointMaze-target-v1", "-n", "2048"]
    _run([installed.python, *cmd, "-params", "bc_pretrain_samples:0", "--log-folder", "logs"], tmp_path)
    run = tmp_path / "logs" / "odirl" / "OdirlPointMaze-target-v1_1"
    assert (run / "OdirlPointMaze-target-v1.zip").is_file()
    # The run's saved config: the bundled odirl.yml entry (inherit resolved), with the override.
    config = dict(yaml.unsafe_load((run / "OdirlPointMaze-target-v1" / "config.yml").read_text()))
    assert config["source_ratio"] == 30 and config["correction"] == "paper"
    assert config["bc_pretrain_samples"] == 0


def test_configs_are_the_checkouts_zoo_configs_folder() -> None:
    """In the development install, the package's configs are the top-level folder a developer edits."""
    from sb3_odirl.zoo.config import config_dir, config_path

    assert config_dir().resolve() == (ROOT / "zoo_configs").resolve()
    assert config_path("odirl").is_file()


def test_import_gymnasium_prints_nothing_to_stderr() -> None:
    proc = subprocess.run(
        [sys.executable, "-c", "import gymnasium"], env=_env(), capture_output=True, text=True, timeout=_TIMEOUT
    )
    assert proc.returncode == 0
    from importlib.metadata import version

    assert proc.stderr == "", (
        f"`import gymnasium` wrote to stderr (Farama-Notifications {version('farama-notifications')} is "
        f"installed; setup.cfg pins 0.0.4, rerun `make install`):\n{proc.stderr}"
    )
