"""The project's cache folder: the verified LIGGGHTS tarball of the build, the bench's settled
packings and the studies' measured layout. Each entry is written whole or not at all, so deleting
the folder only costs a rebuild."""
import os
from pathlib import Path


def cache_root() -> Path:
    """$FLEXCHAIN_CACHE_DIR, else $XDG_CACHE_HOME/flexchain, else ~/.cache/flexchain (unset and
    empty variables alike are skipped, as CMakeLists.txt does for the tarball cache)."""
    if os.environ.get("FLEXCHAIN_CACHE_DIR"):
        return Path(os.environ["FLEXCHAIN_CACHE_DIR"])
    if os.environ.get("XDG_CACHE_HOME"):
        return Path(os.environ["XDG_CACHE_HOME"]) / "flexchain"
    return Path.home() / ".cache" / "flexchain"
