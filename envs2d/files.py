"""Reading environment and behaviour YAML files (for the render command and the tests).

The experiment itself never reads these files here: its config layer composes them and hands
plain mappings to :func:`envs2d.environment.load_environment` and
:func:`envs2d.behaviour.load_behaviour`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from envs2d.behaviour import BehaviourError, HumanBehaviour, load_behaviour
from envs2d.environment import Environment, load_environment

REPO_ROOT = Path(__file__).resolve().parent.parent
"""The repository holding this package (``conf/`` lives beside it)."""
CONF_DIR = REPO_ROOT / "conf"
"""The default config directory."""


class YamlSyntaxError(ValueError):
    """A YAML file does not parse; the message is one line: ``FILE:LINE:COLUMN: problem``."""


def yaml_error_line(error: yaml.YAMLError) -> str:
    """``conf/human/x.yaml:5:5: YAML syntax error: expected ',' or '}', but got '{' (...)``.

    One line instead of PyYAML's multi-line text (and Hydra's traceback around it): the file
    (relative to the working directory when it lies below it), the 1-based line and column of
    the problem, the problem and what the parser was doing.
    """
    mark = getattr(error, "problem_mark", None) or getattr(error, "context_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    context = getattr(error, "context", None)
    # A tag that would construct an object parses, but is refused: not a syntax error.
    kind = (
        "YAML tag refused"
        if isinstance(error, yaml.constructor.ConstructorError)
        else ("YAML syntax error")
    )
    if mark is None:
        return f"{kind}: {problem}"
    name = Path(mark.name)
    try:
        name = name.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        pass
    where = f"{name}:{mark.line + 1}:{mark.column + 1}"
    return f"{where}: {kind}: {problem}" + (f" ({context})" if context else "")


def read_yaml(path: str | Path) -> Any:
    """Return the parsed content of the YAML file at ``path``.

    Raises
    ------
    YamlSyntaxError
        The file does not parse (one line naming file, line and column).
    """
    with Path(path).open(encoding="utf-8") as stream:
        try:
            return yaml.safe_load(stream)
        except yaml.YAMLError as error:
            raise YamlSyntaxError(yaml_error_line(error)) from None


def load_environment_file(path: str | Path) -> Environment:
    """Read and validate an environment file such as ``conf/env/env1.yaml`` (S1.2)."""
    return load_environment(read_yaml(path), str(path))


def load_behaviour_file(path: str | Path) -> HumanBehaviour:
    """Read and validate a behaviour file such as ``conf/human/indep.yaml`` (S1.3).

    Raises
    ------
    BehaviourError
        Also when the behaviour's ``name`` is not the file's name (the name chooses the records'
        folder, so a copied file must be renamed inside too).
    """
    behaviour = load_behaviour(read_yaml(path), str(path))
    stem = Path(path).stem
    if behaviour.name != stem:
        raise BehaviourError(
            str(path),
            "name",
            behaviour.name,
            f"must equal the file name {stem!r}: the name chooses the records' folder; "
            f"write name: {stem}",
        )
    return behaviour
