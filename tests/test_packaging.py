"""Packaging: the wheel carries the license, the recipes and every module of the
tree, declares the extras and the console script, and keeps matplotlib, torch and
Stable-Baselines3 out of the core dependencies; the environments run without them;
the ids resolve in a fresh process through the module-prefixed id (Gymnasium 1.x has
no plugin entry points); the recipes are read through importlib.resources.

The wheel is the one CI built (``MULTIROTOR_GYM_WHEEL``, see .ci/run, which also
installs it in a fresh virtual environment and smoke-tests it), or one built here
from a copy of the tree into a temporary folder."""

from __future__ import annotations

import email
import json
import os
import re
import shutil
import subprocess
import sys
import zipfile
from importlib import metadata
from pathlib import Path

import pytest

import multirotor_gym
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.training.config import load_hyperparams, tomllib

ROOT = Path(__file__).resolve().parents[1]
OPTIONAL = ("matplotlib", "moviepy", "torch", "stable_baselines3", "tqdm", "rich", "tensorboard")


def git_files(*paths: str, untracked: bool = False) -> list[str]:
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs the git checkout")
    extra = ["-o", "--exclude-standard"] if untracked else []
    out = subprocess.run(["git", "ls-files", "-c", *extra, "--", *paths], cwd=ROOT, capture_output=True, text=True)
    return out.stdout.splitlines()


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> zipfile.ZipFile:
    given = os.environ.get("MULTIROTOR_GYM_WHEEL")
    if given:
        path = Path(given)
    else:
        try:
            from setuptools import __version__ as setuptools_version
        except ImportError:
            pytest.skip("building the wheel here needs setuptools (CI builds it: MULTIROTOR_GYM_WHEEL)")
        if tuple(int(p) for p in re.findall(r"\d+", setuptools_version)[:3]) < (77, 0, 3):
            pytest.skip(f"setuptools {setuptools_version} < 77.0.3, the build requirement (CI builds the wheel)")
        tmp = tmp_path_factory.mktemp("wheel")
        src = tmp / "src"
        for name in git_files(untracked=True):  # a copy, so that nothing is built into the tree
            if (ROOT / name).is_file():
                (src / name).parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(ROOT / name, src / name)
        command = [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation"]
        subprocess.run([*command, "-w", str(tmp / "dist"), str(src)], check=True, capture_output=True, timeout=300)
        (path,) = (tmp / "dist").glob("multirotor_gym-*.whl")
    with zipfile.ZipFile(path) as archive:
        yield archive


def wheel_metadata(wheel: zipfile.ZipFile) -> email.message.Message:
    (name,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    return email.message_from_bytes(wheel.read(name))


@pytest.mark.slow
def test_wheel_metadata_license_extras_and_core_dependencies(wheel):
    meta = wheel_metadata(wheel)
    assert meta["Name"] == "multirotor-gym" and meta["Version"] == multirotor_gym.__version__
    assert meta["License-Expression"] == "MIT" and meta.get_all("License-File") == ["LICENSE"]
    assert not [c for c in meta.get_all("Classifier") if c.startswith("License ::")]  # PEP 639: the expression only
    requires = meta.get_all("Requires-Dist")
    core = {re.split(r"[<>=;\[ ]", r)[0] for r in requires if "extra ==" not in r}
    assert core == {"numpy", "scipy", "numba", "gymnasium", "tomli", "tomli-w"}
    extras = {}
    for r in requires:
        if "extra ==" in r:
            extras.setdefault(r.split('extra == "')[1].rstrip('"'), set()).add(re.split(r"[<>=;\[ ]", r)[0])
    assert set(meta.get_all("Provides-Extra")) == set(extras) >= {"render", "video", "train", "test"}
    assert "matplotlib" in extras["render"] and {"matplotlib", "moviepy"} <= extras["video"]
    assert {"stable-baselines3", "torch", "matplotlib", "moviepy"} <= extras["train"]


@pytest.mark.slow
def test_wheel_holds_the_license_the_recipes_and_every_module(wheel):
    names = set(wheel.namelist())
    (license_name,) = [n for n in names if n.endswith(".dist-info/licenses/LICENSE")]
    text = wheel.read(license_name).decode()
    assert text == (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "multirotor_gym developers" in text
    # The agents/ folder installs as multirotor_gym.agents (pyproject's package-dir).
    shipped = [re.sub(r"^agents/", "multirotor_gym/agents/", n) for n in git_files("multirotor_gym", "agents")]
    shipped = [n for n in shipped if n.endswith((".py", ".toml", ".yml"))]
    assert any(n.startswith("multirotor_gym/agents/hyperparams/zoo/") for n in shipped)
    assert sorted(set(shipped) - names) == []  # every tracked module and recipe is in the wheel
    assert {n.split("/")[0] for n in names if ".dist-info/" not in n} == {"multirotor_gym"}  # no generic top-level name
    (entry_points,) = [n for n in names if n.endswith(".dist-info/entry_points.txt")]
    assert "multirotor-gym = multirotor_gym.cli:main" in wheel.read(entry_points).decode().splitlines()


def run_python(code: str, *args: str, cwd: Path, pythonpath: str = str(ROOT)) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": pythonpath, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, "-c", code, *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )
    assert done.returncode == 0, done.stderr
    return done


# A fresh interpreter in which the optional dependencies cannot be imported (as if not
# installed) and multirotor_gym was never imported: every id is made by its
# module-prefixed name, single and vector, and stepped.
BARE = """
import json
import sys

class NotInstalled:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in sys.argv[1].split(","):
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, NotInstalled())
import gymnasium as gym

assert "multirotor_gym" not in sys.modules
for env_id in sys.argv[2:]:
    env = gym.make(f"multirotor_gym:{env_id}")
    env.reset(seed=0)
    for _ in range(3):
        env.step(env.action_space.sample())
    env.close()
    venv = gym.make_vec(f"multirotor_gym:{env_id}", num_envs=2, vectorization_mode="vector_entry_point")
    venv.reset(seed=0)
    for _ in range(3):
        venv.step(venv.action_space.sample())
    venv.close()
print(json.dumps(sorted({m.split(".")[0] for m in sys.modules})))
"""


@pytest.mark.slow
def test_every_id_runs_in_a_fresh_process_without_the_optional_dependencies(tmp_path):
    done = run_python(BARE, ",".join(OPTIONAL), *ENV_IDS, cwd=tmp_path)
    imported = set(json.loads(done.stdout.strip().splitlines()[-1]))
    assert "multirotor_gym" in imported and not imported & set(OPTIONAL)


# The recipes read from a package that is a zip archive (whose ppo.toml has one table more):
# a path computed from __file__ would not find them; importlib.resources does.
ZIPPED = """
import json, pathlib, sys
import multirotor_gym

# The compiled kernels cannot load from a zip (numba caches beside the source), so only
# multirotor_gym.agents comes from the archive: its folder goes first on the package's path.
multirotor_gym.__path__.insert(0, sys.argv[1] + "/multirotor_gym")
import multirotor_gym.agents
from multirotor_gym.training.config import HYPERPARAMS_DIR, load_hyperparams

assert multirotor_gym.agents.__file__.startswith(sys.argv[1]) and not isinstance(HYPERPARAMS_DIR, pathlib.Path)
tables = {f"{algo} {env}": load_hyperparams(algo, env) for algo in ("PPO", "SAC", "TD3") for env in sys.argv[2:]}
print(json.dumps(tables))
"""


@pytest.mark.slow
def test_recipes_are_package_data_read_with_importlib_resources(tmp_path):
    archive = tmp_path / "multirotor_gym.zip"
    with zipfile.ZipFile(archive, "w") as z:  # multirotor_gym.agents as the wheel lays it out, zipped
        for name in git_files("agents/__init__.py", "agents/controllers"):
            z.write(ROOT / name, re.sub(r"^agents/", "multirotor_gym/agents/", name))
        for recipe in sorted((ROOT / "agents" / "hyperparams").glob("*.toml")):
            text = recipe.read_text() + ('\n["multirotor_gym/Zipped-v0"]\nn_envs = 7\n' if recipe.stem == "ppo" else "")
            z.writestr(f"multirotor_gym/agents/hyperparams/{recipe.name}", text)
    ids = [*ENV_IDS, "multirotor_gym/Zipped-v0"]
    done = run_python(ZIPPED, str(archive), *ids, cwd=tmp_path, pythonpath=str(ROOT))
    from_zip = json.loads(done.stdout)
    assert from_zip.pop("PPO multirotor_gym/Zipped-v0") == {"n_envs": 7}  # read from the archive
    expected = {f"{algo} {env}": load_hyperparams(algo, env) for algo in ("PPO", "SAC", "TD3") for env in ids}
    expected.pop("PPO multirotor_gym/Zipped-v0")
    assert from_zip == json.loads(json.dumps(expected))  # and the shipped tables as they are
    assert from_zip["PPO multirotor_gym/Hover-v0"]["n_envs"] > 0


def test_version_is_the_project_s():
    with (ROOT / "pyproject.toml").open("rb") as fh:
        project = tomllib.load(fh)["project"]
    assert multirotor_gym.__version__ == metadata.version("multirotor-gym") == project["version"]
