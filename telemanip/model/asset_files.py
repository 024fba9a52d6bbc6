"""Where the package's data files are: the URDFs, meshes, drive data and the anatomy's grid cache.

They are the package ``telemanip.assets`` (the repository's ``assets/`` folder, installed
under that name by ``pyproject.toml``), found through :mod:`importlib.resources`, so an
installed wheel finds its own copy wherever it is installed, and a checkout its folder.
"""

from importlib import resources
from pathlib import Path


def asset_root() -> Path:
    """The folder of ``telemanip.assets``.

    A wheel installs unzipped, so the package is a real folder that pinocchio can be given.
    A checkout used without installing it (``PYTHONPATH=.``) has no ``telemanip.assets``:
    its ``assets/`` folder beside the package is used.
    """
    try:
        return Path(str(resources.files("telemanip.assets")))
    except ModuleNotFoundError:
        return Path(__file__).resolve().parents[2] / "assets"


def is_source_checkout(root: Path) -> bool:
    """``root`` is the ``assets/`` folder of a source checkout (a ``pyproject.toml`` beside it), not an install."""
    return (root.parent / "pyproject.toml").is_file()


#: The data files' folder.
ASSET_ROOT = asset_root()
