"""The model's parameters as Python numbers, from the LIGGGHTS include file inputs/model.settings.

The file is the single source of the model's values; other codes (e.g. the LAMMPS case of the
benchmark) take their numbers from here. Only `variable NAME index VALUE` lines are read, with the
semantics of LIGGGHTS/LAMMPS index variables: the first definition of a name wins, so overrides
(like `-var NAME VALUE` on the command line) are set before the file is read, and `${name}` in a
value is replaced by the value defined so far.
"""
import re
from pathlib import Path

from flexchain_tools.core.checkout import REPO_ROOT
from flexchain_tools.core.errors import UserError

MODEL_SETTINGS = REPO_ROOT / "inputs" / "model.settings"

_INDEX = re.compile(r"^\s*variable\s+(\S+)\s+index\s+(.*?)\s*$")
_REFERENCE = re.compile(r"\$\{([^}]*)\}")


def read_model_settings(path=MODEL_SETTINGS, overrides=None) -> dict:
    """{name: value} of the index variables in `path`, floats where numeric, else strings.

    `overrides` ({name: value}) take precedence over the file, as `-var` does.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise UserError(f"cannot read the model settings {path}: {error.strerror}") from None
    values = {str(name): str(value) for name, value in (overrides or {}).items()}
    for number, line in enumerate(text.splitlines(), start=1):
        match = _INDEX.match(line.split("#", 1)[0])
        if not match:
            continue
        name, value = match.groups()
        if len(value.split()) != 1:
            raise UserError(f"{path}:{number}: index variable {name} has '{value}'; only "
                            "single values are supported")
        if name not in values:   # an index variable keeps its first definition
            values[name] = _substitute(value, values, f"{path}:{number}")
    return {name: _number(value) for name, value in values.items()}


def _substitute(value, values, where):
    def replace(match):
        name = match.group(1)
        if name not in values:
            raise UserError(f"{where}: ${{{name}}} is used before it is defined")
        return values[name]
    return _REFERENCE.sub(replace, value)


def _number(value):
    try:
        return float(value)
    except ValueError:
        return value
