"""Where the asset pack, the reference data and the build cache live.

* ``CROSSDEX_ASSETS``: the asset pack (robots/, objects/); default ``../shared/assets`` beside the repo.
* ``CROSSDEX_REFERENCE``: reference data (eigengrasps/); default ``../shared/reference`` beside the repo.
* ``CROSSDEX_CACHE``: build outputs (compiled MJCF, convex pieces, point clouds, trained nets);
  default ``.cache/`` inside the repo (git-ignored).
* ``CROSSDEX_OUT``: what runs produce (run folders, result JSONs, images, tables); default ``runs/`` inside the repo
  (git-ignored). The published copies live in ``docs/results/`` and ``docs/img/`` and change only through
  ``make publish`` and the ``PUBLISH=1`` targets.
"""

from __future__ import annotations

import os
from pathlib import Path

from crossdex.errors import AssetError

REPO_ROOT = Path(__file__).resolve().parents[2]
CFG_DIR = REPO_ROOT / "cfg"
PUBLISHED_RESULTS_DIR = REPO_ROOT / "docs" / "results"
PUBLISHED_IMG_DIR = REPO_ROOT / "docs" / "img"

ASSET_SOURCES = (
    "robot URDFs and hand meshes: github.com/dexsuite/dex-urdf (robots/hands); "
    "RM65 arm meshes: github.com/RealManRobot/ros2_rm_robot (rm_description/meshes/rm_65_arm); "
    "arm+hand URDFs: github.com/PKU-RL/CrossDex; objects: the YCB object set (google_16k meshes)"
)


def _dir_from_env(var: str, default: Path) -> Path:
    value = os.environ.get(var)
    return Path(value).expanduser().resolve() if value else default.resolve()


def asset_root(check: bool = True) -> Path:
    """The asset pack root; raises :class:`AssetError` naming ``CROSSDEX_ASSETS`` if it is missing."""
    root = _dir_from_env("CROSSDEX_ASSETS", REPO_ROOT.parent / "shared" / "assets")
    if check and not (root / "robots").is_dir():
        raise AssetError(
            f"asset root {root} not found or lacks robots/: set CROSSDEX_ASSETS to a folder laid out as in "
            f"docs/assets.md (robots/urdf, robots/hands, robots/meshes, objects/ycb); sources: {ASSET_SOURCES}"
        )
    return root


def reference_root() -> Path:
    """Reference data root (GRAB eigengrasps); ``CROSSDEX_REFERENCE`` overrides it."""
    root = _dir_from_env("CROSSDEX_REFERENCE", REPO_ROOT.parent / "shared" / "reference")
    if not root.is_dir():
        raise AssetError(
            f"reference folder {root} not found: set CROSSDEX_REFERENCE to a folder holding "
            "eigengrasps/grab_pca_<k>.npz (see docs/assets.md)"
        )
    return root


def cache_dir(*parts: str) -> Path:
    """A folder under the build cache (``CROSSDEX_CACHE``, default ``<repo>/.cache``), created on demand."""
    path = _dir_from_env("CROSSDEX_CACHE", REPO_ROOT / ".cache").joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path


def output_dir(*parts: str) -> Path:
    """A folder under the local output root (``CROSSDEX_OUT``, default ``<repo>/runs``), not created: runs, result
    JSONs (``results/``), images (``img/``) and tables go here unless they are published."""
    return _dir_from_env("CROSSDEX_OUT", REPO_ROOT / "runs").joinpath(*parts)


def repo_relative(path: str | os.PathLike) -> str:
    """``path`` relative to the repository where it lies inside it (for messages and records), else absolute."""
    path = Path(path).resolve()
    return str(path.relative_to(REPO_ROOT)) if path.is_relative_to(REPO_ROOT) else str(path)
