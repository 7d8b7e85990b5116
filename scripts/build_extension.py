"""Build the installable AutoMesh extension zips into dist/, one per platform.

    python scripts/build_extension.py [--platform linux-x64 ...] [--python 3.13 ...] [--offline]

Steps: download the numba and llvmlite wheels (versions from
requirements/blender-5.3.txt) for every platform and Python, and the
pure-Python wheels of meshio and the packages it imports (one for all), into
the cache folder wheels/ (reused when present); stage the extension's own files into
build/automesh/ with a manifest that lists those wheels; run Blender's
extension tool (``blender_ext.py`` from the bpy wheel of the running Python)
to build one zip per platform, and validate each zip.  numpy is not bundled:
Blender ships it.

Run it as ``make extension`` (HOME in a temporary folder, see scripts/run_isolated.sh).
"""

from __future__ import annotations

import argparse
import importlib.metadata
import importlib.util
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
REQUIREMENTS = ROOT / "requirements" / "blender-5.3.txt"
MANIFEST = "blender_manifest.toml"

# Blender platform -> the pip --platform tag whose wheels it runs.  Blender 4.5
# and 5.x need glibc 2.28 on Linux; numba's macOS wheels need macOS 12.
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_12_0_arm64",
}
# Python of each supported Blender: 3.11 for 4.5 LTS, 3.13 for 5.x.
PYTHONS = ("3.11", "3.13")
BUNDLED = ("numba", "llvmlite")  # compiled: one wheel per platform and Python
# pure Python (py3-none-any), one wheel for every platform and Python: meshio (meshcore.io's files) and the
# packages it imports (rich, and rich's own requirements); Blender installs wheels without resolving them
PURE = ("meshio", "rich", "markdown-it-py", "mdurl", "pygments")

# What the installed extension consists of; everything else (tests, docs, venvs) stays out.
STAGE_ENTRIES = ("__init__.py", "addon", "meshcore")
STAGE_OPTIONAL = ("LICENSE", "LICENSE.txt", "LICENSE.md", "README.md", "README.rst", "README.txt")
STAGE_IGNORE = shutil.ignore_patterns("__pycache__", "*.pyc", "*.pyo", ".*")


class BuildError(Exception):
    """A failure worth one line to the user, not a traceback."""


# -- versions ---------------------------------------------------------------


def _pins(requirements: Path) -> dict[str, str]:
    pins = {}
    for line in requirements.read_text().splitlines():
        m = re.match(r"\s*([A-Za-z0-9_.-]+)\s*==\s*([^\s;#]+)", line)
        if m:
            pins[m.group(1).lower()] = m.group(2)
    return pins


def pinned_versions(requirements: Path = REQUIREMENTS) -> dict[str, str]:
    """{name: version} for the bundled packages, from the ``name==version`` pins.

    llvmlite is pinned implicitly by numba; when the requirements do not pin it,
    the llvmlite installed beside the pinned numba in this Python is used.  So
    for meshio's requirements (rich, markdown-it-py, mdurl, pygments): pinned, or
    those installed beside the pinned meshio.
    """
    pins = _pins(requirements)
    for name in ("numba", "meshio"):
        if name not in pins:
            raise BuildError(f"{requirements.name} does not pin {name} ({name}==X.Y.Z)")
    for other in sorted(requirements.parent.glob("blender-*.txt")):  # one zip serves every Blender
        theirs = _pins(other)
        for name in BUNDLED + PURE:
            if name in theirs and name in pins and theirs[name] != pins[name]:
                raise BuildError(f"{other.name} pins {name}=={theirs[name]} but {requirements.name} pins {pins[name]}")
    if "llvmlite" not in pins:
        try:
            numba = importlib.metadata.version("numba")
            llvmlite = importlib.metadata.version("llvmlite")
        except importlib.metadata.PackageNotFoundError:
            numba = llvmlite = None
        if numba != pins["numba"] or llvmlite is None:
            raise BuildError(
                f"cannot tell which llvmlite goes with numba=={pins['numba']}: pin llvmlite in "
                f"{requirements.name} or run with the project's .venv"
            )
        pins["llvmlite"] = llvmlite
    for name in PURE:  # meshio's own requirements, when not pinned: those installed beside the pinned meshio
        if name in pins:
            continue
        try:
            if importlib.metadata.version("meshio") != pins["meshio"]:
                raise importlib.metadata.PackageNotFoundError(name)
            pins[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            raise BuildError(
                f"cannot tell which {name} goes with meshio=={pins['meshio']}: pin {name} in "
                f"{requirements.name} or run with the project's .venv"
            ) from None
    return {name: pins[name] for name in BUNDLED + PURE}


# -- wheels -----------------------------------------------------------------


def serves(wheel: str, platform: str) -> bool:
    """True when the wheel file name carries a platform tag for the Blender platform."""
    tags = wheel.removesuffix(".whl").split("-")[-1].split(".")
    os_name, arch = platform.split("-")
    for tag in tags:
        if os_name == "linux" and tag.startswith("manylinux") and tag.endswith("_x86_64" if arch == "x64" else "_aarch64"):
            return True
        if os_name == "windows" and tag == ("win_amd64" if arch == "x64" else "win_arm64"):
            return True
        if os_name == "macos" and tag.startswith("macosx_") and tag.endswith(("_" + arch, "_universal2")):
            return True
        if tag == "any":  # pure Python
            return True
    return False


def cached_wheel(cache: Path, name: str, version: str, python: str, platform: str) -> Path | None:
    """The cached wheel of name==version for CPython ``python`` (e.g. "3.13") on ``platform``, if any."""
    cp = "cp" + python.replace(".", "")
    for path in sorted(cache.glob(f"{name}-{version}-{cp}-{cp}-*.whl")):
        if serves(path.name, platform):
            return path
    return None


def cached_pure_wheel(cache: Path, name: str, version: str) -> Path | None:
    """The cached pure-Python wheel of name==version, if any (wheel names normalise - and . to _)."""
    stem = re.sub(r"[-_.]+", "_", name).lower()
    for path in sorted(cache.glob("*.whl")):
        if path.name.lower() == f"{stem}-{version}-py3-none-any.whl":
            return path
    return None


def ensure_wheels(platforms, pythons, *, cache: Path, offline=False, say=print) -> list[Path]:
    """The bundled wheels for every (platform, Python), downloading the missing ones into ``cache``."""
    pins = pinned_versions()
    cache.mkdir(parents=True, exist_ok=True)
    wheels = []
    for platform in platforms:
        for python in pythons:
            missing = [n for n in BUNDLED if cached_wheel(cache, n, pins[n], python, platform) is None]
            if missing and offline:
                raise BuildError(
                    f"--offline, but {cache.name}/ lacks {', '.join(f'{n}=={pins[n]}' for n in missing)} "
                    f"for {platform} / Python {python} (run once without --offline)"
                )
            if missing:
                _download(missing, pins, python, platform, cache, say)
            for name in BUNDLED:
                wheel = cached_wheel(cache, name, pins[name], python, platform)
                if wheel is None:
                    raise BuildError(f"pip gave no {name}=={pins[name]} wheel for {platform} / Python {python}")
                wheels.append(wheel)
    missing = [n for n in PURE if cached_pure_wheel(cache, n, pins[n]) is None]
    if missing and offline:
        raise BuildError(f"--offline, but {cache.name}/ lacks {', '.join(f'{n}=={pins[n]}' for n in missing)}")
    if missing:
        _download(missing, pins, None, None, cache, say)
    for name in PURE:
        wheel = cached_pure_wheel(cache, name, pins[name])
        if wheel is None:
            raise BuildError(f"pip gave no pure-Python {name}=={pins[name]} wheel")
        wheels.append(wheel)
    return wheels


def _download(names, pins, python, platform, cache, say):
    """pip download into a private folder, then move into the cache (safe when builds run at once)."""
    specs = [f"{n}=={pins[n]}" for n in names]
    target = f"{platform} / Python {python}" if platform else "every platform (pure Python)"
    say(f"downloading {' '.join(specs)} for {target}")
    with tempfile.TemporaryDirectory(dir=cache, prefix=".download-") as tmp:
        where = ["--python-version", python, "--platform", PLATFORMS[platform]] if platform else []
        cmd = [
            sys.executable, "-m", "pip", "download", "--quiet", "--disable-pip-version-check", "--no-cache-dir",
            "--only-binary=:all:", "--no-deps", *where, "--dest", tmp, *specs,
        ]  # fmt: skip
        try:
            run = subprocess.run(cmd, capture_output=True, text=True)
        except OSError as e:
            raise BuildError(f"cannot run pip: {e}") from None
        if run.returncode != 0:
            lines = [ln.strip() for ln in (run.stderr + run.stdout).splitlines() if ln.strip()]
            errors = [ln.removeprefix("ERROR: ") for ln in lines if ln.startswith("ERROR")] or lines[-1:] or ["no output"]
            raise BuildError(f"downloading {' '.join(specs)} for {target} failed (is PyPI reachable?): {errors[0]}")
        for path in Path(tmp).glob("*.whl"):
            os.replace(path, cache / path.name)


# -- staging ----------------------------------------------------------------


def manifest_with_wheels(text: str, platforms, wheels) -> str:
    """The source manifest with ``platforms`` narrowed to those built and ``wheels`` listing the staged wheels."""
    if "wheels" in tomllib.loads(text):
        raise BuildError(f"{MANIFEST} must not list wheels: this script adds them")
    text, n = re.subn(
        r"^platforms\s*=\s*\[[^\]]*\]", "platforms = [" + ", ".join(f'"{p}"' for p in platforms) + "]", text, count=1, flags=re.M
    )
    if n != 1:
        raise BuildError(f"{MANIFEST} has no 'platforms = [...]' line")
    listing = "wheels = [\n" + "".join(f'  "./wheels/{w.name}",\n' for w in wheels) + "]\n\n"
    table = re.search(r"^\[", text, flags=re.M)  # top-level keys must precede the first table
    at = table.start() if table else len(text)
    text = text[:at] + listing + text[at:]
    header = f"# Generated by scripts/build_extension.py from the repository's {MANIFEST}: edit that one.\n"
    text = header + text
    parsed = tomllib.loads(text)
    assert parsed["platforms"] == list(platforms) and len(parsed["wheels"]) == len(wheels), "manifest rewrite went wrong"
    return text


def stage(stage_dir: Path, platforms, wheels, *, root: Path = ROOT) -> Path:
    """Copy the extension's files and wheels into a fresh ``stage_dir``, with the generated manifest."""
    if stage_dir.exists():
        shutil.rmtree(stage_dir)
    stage_dir.mkdir(parents=True)
    for entry in STAGE_ENTRIES:
        src = root / entry
        if not src.exists():
            raise BuildError(f"the extension source {entry} is missing from {root}")
        if src.is_dir():
            shutil.copytree(src, stage_dir / entry, ignore=STAGE_IGNORE)
        else:
            shutil.copy2(src, stage_dir / entry)
    for entry in STAGE_OPTIONAL:
        if (root / entry).is_file():
            shutil.copy2(root / entry, stage_dir / entry)
    (stage_dir / "wheels").mkdir()
    for wheel in wheels:
        try:
            os.link(wheel, stage_dir / "wheels" / wheel.name)  # wheels are large; a hard link costs nothing
        except OSError:
            shutil.copy2(wheel, stage_dir / "wheels" / wheel.name)
    text = (root / MANIFEST).read_text(encoding="utf-8")
    (stage_dir / MANIFEST).write_text(manifest_with_wheels(text, platforms, wheels), encoding="utf-8")
    return stage_dir


# -- Blender's extension tool -----------------------------------------------


def find_tool() -> tuple[Path, Path | None]:
    """(blender_ext.py, the valid-tags file) from the bpy wheel of this Python, without importing bpy."""
    spec = importlib.util.find_spec("bpy")
    if spec is None or not spec.submodule_search_locations:
        raise BuildError(f"bpy is not installed in {sys.executable}: run 'make extension', which uses .venv")
    for location in spec.submodule_search_locations:
        found = sorted(Path(location).glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
        if found:
            tool = found[-1]
            scripts = tool.parents[3]
            tags = scripts / "modules" / "_bpy_internal" / "extensions" / "tags.py"
            return tool, tags if tags.is_file() else None
    raise BuildError(f"Blender's extension tool (bl_pkg/cli/blender_ext.py) is missing from the bpy in {sys.executable}")


def run_tool(tool: Path, *args) -> str:
    run = subprocess.run([sys.executable, str(tool), *map(str, args)], capture_output=True, text=True)
    if run.returncode != 0:
        lines = [ln.strip() for ln in (run.stdout + run.stderr).splitlines() if ln.strip()]
        problems = [ln for ln in lines if "rror" in ln] or lines[-1:] or ["no output"]
        raise BuildError(f"blender_ext.py {args[0]} failed: {'; '.join(problems)}")
    return run.stdout


def build(
    platforms=tuple(PLATFORMS), pythons=PYTHONS, *, root: Path = ROOT, cache: Path | None = None,
    stage_dir: Path | None = None, dist: Path | None = None, offline=False, say=print,
) -> list[Path]:  # fmt: skip
    """Build and validate one zip per platform; returns their paths."""
    cache = cache or root / "wheels"
    stage_dir = stage_dir or root / "build" / "automesh"
    dist = dist or root / "dist"
    tool, tags = find_tool()
    wheels = ensure_wheels(platforms, pythons, cache=cache, offline=offline, say=say)
    stage(stage_dir, platforms, wheels, root=root)
    manifest = tomllib.loads((stage_dir / MANIFEST).read_text(encoding="utf-8"))
    dist.mkdir(parents=True, exist_ok=True)
    valid_tags = ["--valid-tags", tags] if tags else []
    say(f"building with {tool.relative_to(tool.parents[6])}")
    run_tool(tool, "build", "--source-dir", stage_dir, "--output-dir", dist, "--split-platforms", *valid_tags)
    zips = []
    for platform in platforms:
        path = dist / f"{manifest['id']}-{manifest['version']}-{platform.replace('-', '_')}.zip"
        if not path.is_file():
            raise BuildError(f"blender_ext.py build did not write {path.name}")
        run_tool(tool, "validate", path, *valid_tags)
        zips.append(path)
    return zips


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--platform", action="append", choices=list(PLATFORMS), help="build only this platform (repeatable)")
    parser.add_argument("--python", action="append", choices=list(PYTHONS), help="bundle wheels only for this Python (repeatable)")
    parser.add_argument("--offline", action="store_true", help="use only the wheels already in wheels/")
    args = parser.parse_args(argv)
    platforms = list(dict.fromkeys(args.platform or PLATFORMS))
    pythons = list(dict.fromkeys(args.python or PYTHONS))
    try:
        zips = build(platforms, pythons, offline=args.offline)
    except BuildError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 1
    pins = pinned_versions()
    bundled = ", ".join(f"{n} {v}" for n, v in pins.items())
    print(f"built (bundling {bundled} for Python {', '.join(pythons)}; validated):")
    for path in zips:
        print(f"  {path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}  {path.stat().st_size / 1e6:.1f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
