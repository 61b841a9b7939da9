"""What every study command leaves in its folder besides its results: command.txt, the exact
command lines that made and continued it, one a line."""
import shlex
from pathlib import Path

from flexchain_tools.core.atomic import write_text_atomic


def record_command(out_dir, argv):
    """Append `scripts/flexchain <argv>` to out_dir/command.txt (written atomically)."""
    path = Path(out_dir) / "command.txt"
    before = path.read_text() if path.is_file() else ""
    write_text_atomic(path, before + shlex.join(["scripts/flexchain", *argv]) + "\n")
