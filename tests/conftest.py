"""Shared fixtures.

``nbrdf_merl_dir`` turns the NBRDF networks of ``../shared/data/nbrdf`` into MERL
``.binary`` files on demand (with ``../shared/tools/nbrdf_to_merl.py``), into a
session-scoped temporary folder; tests that use it skip cleanly when ``../shared`` is
absent. The generated files never enter the repository.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
from pathlib import Path

import pytest

SHARED = Path(__file__).resolve().parents[1].parent / "shared"
"""``../shared`` next to the repository root (absent outside the development setup)."""

NBRDF_DIR = SHARED / "data" / "nbrdf"
NBRDF_TOOL = SHARED / "tools" / "nbrdf_to_merl.py"


class NbrdfMerlDir:
    """MERL files made from NBRDF networks, converted the first time they are asked for.

    Call it with a material name (and optionally a reduced grid) to get the path of the
    ``.binary`` file::

        path = nbrdf_merl_dir("red-plastic")                 # 90 x 90 x 180, ~35 MB
        small = nbrdf_merl_dir("red-plastic", (16, 16, 32))  # reduced grid

    Attributes
    ----------
    root : Path
        The session's temporary folder holding the converted files.
    materials : list of str
        Names of the available networks.
    """

    def __init__(self, root: Path):
        self.root = root
        self.materials = sorted(p.stem for p in NBRDF_DIR.glob("*.h5"))
        spec = importlib.util.spec_from_file_location("nbrdf_to_merl", NBRDF_TOOL)
        self._tool = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(self._tool)

    def __call__(self, material: str, dims: tuple[int, int, int] | None = None) -> Path:
        """Path of ``material``'s file on the full grid, or on ``dims`` if given."""
        if material not in self.materials:
            raise KeyError(f"no NBRDF network {material!r} in {NBRDF_DIR}")
        if dims is None or tuple(dims) == tuple(self._tool.MERL_DIMS):
            out, args = self.root, []
        else:
            out = self.root / ("res_%dx%dx%d" % tuple(dims))
            args = ["--no-full", "--res", *(str(d) for d in dims)]
        path = out / f"{material}.binary"
        if not path.exists():
            with contextlib.redirect_stdout(io.StringIO()):
                self._tool.main([str(NBRDF_DIR), str(self.root), "--only", material, *args])
        return path


@pytest.fixture(scope="session")
def nbrdf_merl_dir(tmp_path_factory) -> NbrdfMerlDir:
    """On-demand converter of the shared NBRDF networks to MERL files (see ``NbrdfMerlDir``).

    Skips the test when ``../shared`` (networks or converter) is absent or h5py is missing.
    """
    if not (NBRDF_TOOL.is_file() and any(NBRDF_DIR.glob("*.h5"))):
        pytest.skip(f"shared NBRDF data not found under {SHARED}")
    pytest.importorskip("h5py")
    return NbrdfMerlDir(tmp_path_factory.mktemp("nbrdf_merl"))
