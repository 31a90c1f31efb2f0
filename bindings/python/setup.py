"""Build steps pyproject.toml cannot state: the version and the cdef text come
from the C header (include/subsfm.h, the only place they live), and the libdir
of an installed libsubsfm (pkg-config subsfm, as `make install` wrote it) is
recorded so that `import subsfm` finds the library without LD_LIBRARY_PATH."""
import pathlib
import re
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent.parent
HEADER = ROOT / "include" / "subsfm.h"
TO_CDEF = ROOT / "scripts" / "header_to_cdef.sh"
SHIPPED_CDEF = HERE / "subsfm" / "_cdef.h"


def cdef_text():
    """The cdef from the checkout's header, else the _cdef.h already beside the package."""
    if HEADER.exists() and TO_CDEF.exists():
        return subprocess.run(["sh", str(TO_CDEF), str(HEADER)], check=True,
                              capture_output=True, text=True).stdout
    if SHIPPED_CDEF.exists():
        return SHIPPED_CDEF.read_text()
    raise SystemExit("subsfm: neither include/subsfm.h (a checkout) nor subsfm/_cdef.h found")


def version():
    text = cdef_text()
    parts = [re.search(r"#define SUBSFM_VERSION_%s +([0-9]+)" % k, text).group(1)
             for k in ("MAJOR", "MINOR", "PATCH")]
    return ".".join(parts)


def installed_libdir():
    """pkg-config's libdir of subsfm (honours PKG_CONFIG_PATH), or None."""
    if shutil.which("pkg-config") is None:
        return None
    out = subprocess.run(["pkg-config", "--variable=libdir", "subsfm"], capture_output=True,
                         text=True)
    return out.stdout.strip() or None if out.returncode == 0 else None


class BuildWithCdef(build_py):
    def run(self):
        super().run()
        package = pathlib.Path(self.build_lib) / "subsfm"
        package.mkdir(parents=True, exist_ok=True)
        (package / "_cdef.h").write_text(cdef_text())
        libdir = installed_libdir()
        (package / "_build_config.py").write_text(
            '"""Written by setup.py when the package was built."""\n'
            "# libdir of the libsubsfm found by `pkg-config subsfm` (None: not found)\n"
            "LIBDIR = %r\n" % libdir)
        print("subsfm: cdef from %s; installed library: %s"
              % (HEADER if HEADER.exists() else "_cdef.h", libdir or "not found by pkg-config "
                 "(the system loader or $SUBSFM_LIBRARY will be used)"))


setup(version=version(), cmdclass={"build_py": BuildWithCdef})
