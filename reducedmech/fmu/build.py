"""Build an FMU: render the wrapper and the model description, compile the generated C
with the wrapper into one shared library, and zip it all deterministically.

The FMU holds ``modelDescription.xml``, ``binaries/linux64/`` (FMI 2) or
``binaries/x86_64-linux/`` (FMI 3) with ``NAME.so``, and ``sources/`` (the generated
module, its runtime, the wrapper, the FMI headers and their licence; FMI 3 also
``buildDescription.xml``). The same spec gives byte-identical XML and C, and, with the
same compiler, the same archive (fixed timestamps and modes).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import platform
import shutil
import subprocess
import tempfile
import zipfile
from pathlib import Path

from ..errors import ReducedMechError
from ..resources import template_root
from .description import Description, build_description, model_description
from .variables import layout as make_layout
from .wrapper import render_wrapper, wrapper_name

__all__ = ["FMUError", "CFLAGS", "PLATFORM_DIR", "fmu_files", "build_fmu", "find_compiler", "check_platform",
           "fmu_file_name"]

#: The flags of the FMU's shared library: only the fmi2*/fmi3* entry points are exported
#: (the FMI headers mark them visible; everything else is hidden).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-shared", "-fvisibility=hidden", "-Wall", "-Wextra", "-Werror", "-pedantic"]
PLATFORM_DIR = {2: "linux64", 3: "x86_64-linux"}
_HEADERS = {2: ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h"),
            3: ("fmi3Functions.h", "fmi3FunctionTypes.h", "fmi3PlatformTypes.h")}
#: The archive's entries all carry this time (the earliest a zip file can hold).
_ZIP_TIME = (1980, 1, 1, 0, 0, 0)


class FMUError(ReducedMechError):
    """The FMU cannot be built here (no C compiler, an unsupported platform)."""


def fmu_file_name(name: str, versions) -> dict:
    """FMI version -> the file name: ``NAME.fmu`` for one version, ``NAME_fmi2.fmu`` and
    ``NAME_fmi3.fmu`` for both."""
    versions = tuple(versions)
    return {v: f"{name}.fmu" if len(versions) == 1 else f"{name}_fmi{v}.fmu" for v in versions}


def find_compiler(cc=None, source=None) -> str:
    """The C compiler (``cc``, else ``$CC``, else ``gcc``) as a path; FMUError (naming
    ``source``, the command) if absent."""
    cc = cc or os.environ.get("CC") or "gcc"
    path = shutil.which(cc)
    if path is None:
        raise FMUError(f"no C compiler: {cc!r} is not on the PATH", source=source, where="--target fmu",
                       hint="install gcc, or set CC to a C99 compiler")
    return path


def check_platform(source=None) -> None:
    """FMUError (naming ``source``) unless this is Linux x86-64, the one platform built."""
    if platform.system() != "Linux" or platform.machine() not in ("x86_64", "AMD64"):
        raise FMUError(f"the FMU target builds Linux x86-64 binaries only, not {platform.system()} "
                       f"{platform.machine()}", source=source, where="--target fmu",
                       hint="build the FMU on Linux x86-64")


def _header(version, name) -> tuple:
    root = template_root().joinpath("fmu").joinpath(f"fmi{version}")
    return tuple((n, root.joinpath(n).read_bytes()) for n in _HEADERS[version]) + (
        ("LICENSE-FMI.txt", root.joinpath("LICENSE.txt").read_bytes()),)


def fmu_files(mech, version: int) -> dict:
    """Every text file of the FMU of ``mech`` for FMI ``version`` but the binary:
    ``{path in the archive: bytes}``, deterministic. ``mech`` must be loaded (it is
    derived here)."""
    from .. import __version__
    from ..codegen.generate import generate_files

    c_files = generate_files(mech, "c", fold=False)
    name = mech.model.name
    interface = json.loads(c_files[f"{name}.json"])
    lay = make_layout(mech, interface)
    module = [f"{name}.c", f"{name}.h", "_reducedmech_runtime.h"]
    wrapper = wrapper_name(name, version)
    digest = hashlib.sha256(json.dumps([version, [c_files[f] for f in module], repr(lay)]).encode()).hexdigest()
    token = "{" + f"{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}" + "}"
    tool = f"reducedmech {__version__}"
    desc = Description(model_name=name, identifier=name, description=mech.model.description, tool=tool, token=token,
                       sources=(wrapper, f"{name}.c"), stop_time=1.0, tolerance=1e-10)
    files = {"modelDescription.xml": model_description(lay, desc, version).encode()}
    files[f"sources/{wrapper}"] = render_wrapper(lay, interface, mech.model.drivers, version, token, __version__,
                                                 Path(mech.model.source).name).encode()
    for f in module:
        files[f"sources/{f}"] = c_files[f].encode()
    for f, data in _header(version, name):
        files[f"sources/{f}"] = data
    if version == 3:
        files["sources/buildDescription.xml"] = build_description(desc).encode()
    return files


def _compile(files, name, version, cc) -> bytes:
    with tempfile.TemporaryDirectory(prefix="reducedmech-fmu-") as tmp:
        src = Path(tmp)
        for path, data in files.items():
            if path.startswith("sources/"):
                (src / path[len("sources/"):]).write_bytes(data)
        # Relative names, run in the folder: nothing of the temporary path reaches the binary.
        cmd = [cc, *CFLAGS, "-I.", wrapper_name(name, version), f"{name}.c", "-o", f"{name}.so", "-lm"]
        res = subprocess.run(cmd, cwd=src, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"compiling the FMU failed:\n{' '.join(cmd)}\n{res.stderr}")
        return (src / f"{name}.so").read_bytes()


def _zip(files) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for path in sorted(files):
            info = zipfile.ZipInfo(path, date_time=_ZIP_TIME)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o755 if path.endswith(".so") else 0o644) << 16
            info.create_system = 3
            zf.writestr(info, files[path])
    return buf.getvalue()


def build_fmu(mech, version: int, cc=None) -> bytes:
    """The FMU of ``mech`` for FMI ``version`` (2 or 3) as the bytes of its archive."""
    check_platform()
    cc = find_compiler(cc)
    files = fmu_files(mech, version)
    name = mech.model.name
    files[f"binaries/{PLATFORM_DIR[version]}/{name}.so"] = _compile(files, name, version, cc)
    return _zip(files)
