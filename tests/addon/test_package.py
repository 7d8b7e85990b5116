"""The built extension zip, installed the way Blender installs one.

scripts/build_extension.py builds the zip for this machine's platform and this
Python only (wheels from the wheels/ cache, downloaded once).  A fresh Blender
process with its own temporary HOME installs it into a temporary extensions
repository (extensions.package_install_files, as Install from Disk does),
enables it, runs the operators on the default cube (export too) and disables it.  That
process sees numba, llvmlite, meshio and meshio's imports only in the
extension's site-packages, as a real Blender does, so the operators prove the
bundled wheels work.
"""

from __future__ import annotations

import importlib.util
import json
import os
import platform
import subprocess
import sys
import traceback
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PY = f"{sys.version_info.major}.{sys.version_info.minor}"
REPO = "automesh_test"
MODULE = f"bl_ext.{REPO}.automesh"
BUNDLED = ("numba", "llvmlite")
PURE = ("meshio", "rich", "markdown-it-py", "mdurl", "pygments")  # one py3-none-any wheel each
PURE_MODULES = ("meshio", "rich", "markdown_it", "mdurl", "pygments")  # what they install


def _builder():
    spec = importlib.util.spec_from_file_location("build_extension", ROOT / "scripts" / "build_extension.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _this_platform() -> str:
    system = {"linux": "linux", "windows": "windows", "darwin": "macos"}.get(platform.system().lower(), "?")
    machine = {"x86_64": "x64", "amd64": "x64", "arm64": "arm64", "aarch64": "arm64"}.get(platform.machine().lower(), "?")
    return f"{system}-{machine}"


@pytest.fixture(scope="session")
def builder():
    if importlib.util.find_spec("bpy") is None:
        pytest.skip("bpy is not installed")
    builder = _builder()
    if _this_platform() not in builder.PLATFORMS:
        pytest.skip(f"the extension is not built for {_this_platform()}")
    if PY not in builder.PYTHONS:
        pytest.skip(f"the extension bundles no wheels for Python {PY}")
    return builder


@pytest.fixture(scope="session")
def package(builder, tmp_path_factory) -> Path:
    """The zip for this platform with the wheels for this Python, built once per session."""
    out = tmp_path_factory.mktemp("package")
    try:
        (path,) = builder.build([_this_platform()], [PY], stage_dir=out / "automesh", dist=out / "dist", say=lambda _: None)
    except builder.BuildError as e:
        pytest.fail(f"building the extension failed: {e}", pytrace=False)
    return path


@pytest.fixture(scope="session")
def installed(package, tmp_path_factory) -> dict:
    """What a fresh Blender observed while installing, enabling, using and disabling the zip."""
    work = tmp_path_factory.mktemp("installed")
    home = work / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("BLENDER_USER", "NUMBA_CACHE_DIR"))}
    env.update(
        HOME=str(home),
        XDG_CONFIG_HOME=str(home / ".config"),
        XDG_DATA_HOME=str(home / ".local" / "share"),
        XDG_CACHE_HOME=str(home / ".cache"),
        PYTHONDONTWRITEBYTECODE="1",
    )
    facts_path = work / "facts.json"
    run = subprocess.run(
        [sys.executable, __file__, str(package), str(work / "repo"), str(facts_path)],
        env=env, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    if run.returncode != 0 or not facts_path.is_file():
        pytest.fail(f"the Blender process failed (exit {run.returncode}):\n{run.stderr[-3000:]}", pytrace=False)
    facts = json.loads(facts_path.read_text())
    facts["stderr"] = run.stderr
    if "fatal" in facts:
        pytest.fail(f"the Blender process failed:\n{facts['fatal']}", pytrace=False)
    facts["home"] = str(home)
    return facts


# -- the zip ----------------------------------------------------------------


def test_zip_holds_the_extension_and_only_its_wheels(builder, package):
    import tomllib

    pins = builder.pinned_versions()
    cp = "cp" + PY.replace(".", "")
    with zipfile.ZipFile(package) as z:
        names = z.namelist()
        manifest = tomllib.loads(z.read("blender_manifest.toml").decode())
    wheels = sorted(n for n in names if n.startswith("wheels/"))
    compiled = sorted(Path(w).name.split("-")[:3] for w in wheels if not w.endswith("-py3-none-any.whl"))
    assert compiled == sorted([name, pins[name], cp] for name in BUNDLED)
    pure = sorted(Path(w).name.lower().split("-")[:2] for w in wheels if w.endswith("-py3-none-any.whl"))
    assert pure == sorted([name.replace("-", "_"), pins[name]] for name in PURE)
    assert all(builder.serves(w, _this_platform()) for w in wheels)
    assert sorted(manifest["wheels"]) == sorted(f"./{w}" for w in wheels)
    assert manifest["build"]["generated"]["platforms"] == [_this_platform()]
    assert manifest["id"] == "automesh"
    assert {"__init__.py", "addon/__init__.py", "addon/operators.py", "meshcore/__init__.py"} <= set(names)
    assert not any("numpy" in n for n in wheels), "numpy must not be bundled: Blender ships it"
    tops = {n.split("/")[0] for n in names}
    assert tops <= {"__init__.py", "blender_manifest.toml", "addon", "meshcore", "wheels", "LICENSE", "README.md"}
    assert not any("__pycache__" in n or n.endswith(".pyc") for n in names)


# -- installed in Blender ---------------------------------------------------


def _failure(installed, step):
    """An operator's error with the end of Blender's output (where callbacks print their tracebacks)."""
    return f"{step['error']}\n--- Blender's stderr, last lines ---\n{installed['stderr'][-2500:]}"


def test_installs_and_enables(installed):
    assert installed["install"] == ["FINISHED"]
    assert installed["enabled"], f"{MODULE} is not among the enabled add-ons"
    assert Path(installed["extensions_dir"]).is_relative_to(installed["home"])


def test_bundled_wheels_are_installed_into_the_extension_site_packages(builder, installed):
    pins = builder.pinned_versions()
    site = Path(installed["site_packages"])
    assert site.is_relative_to(Path(installed["extensions_dir"]) / ".local")
    listing = set(installed["site_listing"])
    for name in BUNDLED:
        assert name in listing
        assert f"{name}-{pins[name]}.dist-info" in listing
    for name, module in zip(PURE, PURE_MODULES):
        assert module in listing
        assert f"{name.replace('-', '_')}-{pins[name]}.dist-info" in {n.lower() for n in listing}
    assert installed["site_on_path"]


def test_the_bundled_numba_compiles(builder, installed):
    n = installed["bundled_numba"]
    assert "error" not in n, n.get("error")
    assert n["value"] == 41
    assert n["version"] == builder.pinned_versions()["numba"]
    assert Path(n["file"]).is_relative_to(installed["site_packages"])


def test_enabling_imports_no_numba_and_points_its_cache_at_the_user_folder(installed):
    assert installed["imported_on_enable"] == [], "enabling imported " + ", ".join(installed["imported_on_enable"])
    # one folder per version of the sources, inside the extension's user folder
    assert Path(installed["numba_cache_dir"]).parent == Path(installed["user_numba_cache"])
    assert Path(installed["numba_cache_dir"]).is_relative_to(installed["home"])


def test_operators_are_registered(installed):
    assert installed["operators"] == ["check", "quality"]


def test_quality_runs_on_the_default_cube_with_the_bundled_numba(installed):
    q = installed["quality"]
    assert "error" not in q, _failure(installed, q)
    assert q["result"] == ["FINISHED"]
    assert q["count"] == 6 and q["binned"] == 6 and q["n_inverted"] == 0
    # The six faces are congruent squares, so they all measure the same.
    assert q["worst"] == pytest.approx(q["best"]) and q["mean"] == pytest.approx(q["best"])
    # The colours cover the cube: one per face corner and one per vertex.
    assert sorted(q["colors"].values()) == [["CORNER", 24], ["POINT", 8]]
    if q["numba_file"]:  # numba, when the operator needed it, was the bundled one
        assert Path(q["numba_file"]).is_relative_to(installed["site_packages"])


def test_check_runs_on_the_default_cube(installed):
    c = installed["check"]
    assert "error" not in c, _failure(installed, c)
    assert c["result"] == ["FINISHED"]
    assert c["checked"] and c["valid"], c["report"]


def test_export_writes_a_file_with_the_bundled_meshio(installed):
    e = installed["export"]
    assert "error" not in e, _failure(installed, e)
    assert e["result"] == ["FINISHED"] and e["size"] > 0
    assert Path(e["meshio_file"]).is_relative_to(installed["site_packages"])


def test_disables_cleanly(installed):
    d = installed["after_disable"]
    assert "error" not in d, d.get("error")
    assert not d["enabled"]
    assert d["operators"] == []
    assert not d["scene_property"] and not d["object_property"]
    # No enabled extension needs the wheels any more, so Blender removed them.
    assert not set(BUNDLED + PURE_MODULES) & set(d["site_listing"] or ())


# -- the Blender process (this file run as a script) ------------------------


class _BundledOnly:
    """Import finder: numba, llvmlite, meshio and its imports come from the extension's site-packages or not at all."""

    def __init__(self, site: str):
        self.site = site

    def find_spec(self, name, path=None, target=None):
        if name not in BUNDLED + PURE_MODULES:
            return None
        from importlib.machinery import PathFinder

        spec = PathFinder.find_spec(name, [self.site])
        if spec is None:
            raise ModuleNotFoundError(f"{name} is not in the extension's site-packages", name=name)
        return spec


def _attempt(facts, key, fn):
    try:
        facts[key] = fn()
    except Exception as e:  # recorded for the test to show
        facts[key] = {"error": f"{type(e).__name__}: {e}"}


def _exercise(zip_path: str, repo_dir: str, facts: dict):
    import bpy

    home = Path(os.environ["HOME"]).resolve()
    extensions = Path(bpy.utils.user_resource("EXTENSIONS")).resolve()
    if not extensions.is_relative_to(home):
        raise RuntimeError(f"refusing to install: the extensions folder {extensions} is outside HOME={home}")
    site = extensions / ".local" / "lib" / f"python{PY}" / "site-packages"
    facts["extensions_dir"], facts["site_packages"] = str(extensions), str(site)
    sys.meta_path.insert(0, _BundledOnly(str(site)))
    before = set(sys.modules)  # this script imports pytest, which imports pygments

    prefs = bpy.context.preferences
    prefs.extensions.repos.new(name="AutoMesh test", module=REPO, custom_directory=repo_dir, source="USER")
    facts["install"] = sorted(bpy.ops.extensions.package_install_files(filepath=zip_path, repo=REPO, enable_on_install=True))
    facts["enabled"] = MODULE in prefs.addons
    facts["imported_on_enable"] = sorted(m for m in BUNDLED + PURE_MODULES if m in sys.modules and m not in before)
    facts["numba_cache_dir"] = os.environ.get("NUMBA_CACHE_DIR")
    facts["user_numba_cache"] = bpy.utils.extension_path_user(MODULE, path="numba_cache")
    facts["site_listing"] = sorted(os.listdir(site)) if site.is_dir() else []
    facts["site_on_path"] = str(site) in sys.path

    def operators():
        return sorted(n for n in ("quality", "check") if n in dir(bpy.ops.automesh))

    facts["operators"] = operators()

    cube = bpy.data.objects["Cube"]
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj == cube)
    bpy.context.view_layer.objects.active = cube

    def quality():
        out = {"result": sorted(bpy.ops.automesh.quality(metric="radius_ratio"))}
        r = cube.automesh
        out.update(count=r.count, mean=r.mean, worst=r.worst, best=r.best, n_inverted=r.n_inverted)
        out["binned"] = sum(b.count for b in r.bins)
        out["colors"] = {a.name: [a.domain, len(a.data)] for a in cube.data.color_attributes}
        out["numba_file"] = getattr(sys.modules.get("numba"), "__file__", None)
        return out

    def check():
        out = {"result": sorted(bpy.ops.automesh.check())}
        r = cube.automesh
        out.update(checked=r.checked, valid=r.valid, report=[line.text for line in r.report])
        return out

    _attempt(facts, "quality", quality)
    _attempt(facts, "check", check)

    def export():
        path = Path(repo_dir).parent / "cube.vtu"
        out = {"result": sorted(bpy.ops.automesh.export(filepath=str(path)))}
        out["size"] = path.stat().st_size if path.is_file() else 0
        out["meshio_file"] = getattr(sys.modules.get("meshio"), "__file__", None)
        return out

    _attempt(facts, "export", export)

    def bundled_numba():
        import numba

        return {"value": numba.njit(lambda x: 2 * x + 1)(20), "version": numba.__version__, "file": numba.__file__}

    _attempt(facts, "bundled_numba", bundled_numba)

    def disable():
        bpy.ops.preferences.addon_disable(module=MODULE)
        return {
            "enabled": MODULE in prefs.addons,
            "operators": operators(),
            "scene_property": hasattr(bpy.types.Scene, "automesh"),
            "object_property": hasattr(bpy.types.Object, "automesh"),
            "site_listing": sorted(os.listdir(site)) if site.is_dir() else [],
        }

    _attempt(facts, "after_disable", disable)


def _main(zip_path: str, repo_dir: str, facts_path: str) -> int:
    facts: dict = {}
    try:
        _exercise(zip_path, repo_dir, facts)
    except Exception:
        facts["fatal"] = traceback.format_exc()
    Path(facts_path).write_text(json.dumps(facts, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(_main(*sys.argv[1:]))
