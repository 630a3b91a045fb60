"""YAML reading: a SafeLoader that reads scientific notation (1e-6) as numbers and refuses
duplicate keys (PyYAML would silently keep the last one)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from .errors import SceneError
from .files import read_text


class _Loader(yaml.SafeLoader):
    """SafeLoader that also reads 1e-6 and 4.9e9 as floats (YAML 1.2 style, not 1.1)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def yaml_load(text: str, path: str = "", where: str = "") -> Any:
    """Parse YAML text with scientific notation read as numbers.

    A key given twice in one mapping raises :class:`SceneError` naming its key path (under
    ``path``) and both positions (lines, or columns for one-line text such as a ``--set``
    value); ``where`` names the source in that message (e.g. ``"of scene.yaml"``). Syntax
    errors raise ``yaml.YAMLError`` (see :func:`yaml_problem`).
    """
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _refuse_duplicates(node, path, "\n" not in text.strip(), where, set())
        return loader.construct_document(node)
    finally:
        loader.dispose()


def _refuse_duplicates(
    node: yaml.Node, path: str, one_line: bool, where: str, seen: set[int]
) -> None:
    """Walk the composed node tree; raise on a mapping key that occurs twice."""
    if id(node) in seen:  # aliases may share (or recursively contain) nodes
        return
    seen.add(id(node))
    if isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _refuse_duplicates(item, f"{path}.{i}" if path else str(i), one_line, where, seen)
    elif isinstance(node, yaml.MappingNode):
        first: dict[tuple[str, str], yaml.Node] = {}
        for key, value in node.value:
            if key.tag == "tag:yaml.org,2002:merge":  # '<<: *base': explicit keys override
                _refuse_duplicates(value, path, one_line, where, seen)
                continue
            sub = f"{path}.{key.value}" if path else str(key.value)
            if isinstance(key, yaml.ScalarNode):
                ident = (key.tag, key.value)
                if ident in first:
                    at = _positions(first[ident].start_mark, key.start_mark, one_line)
                    src = f" {where}" if where else ""
                    raise SceneError(
                        sub,
                        f"given twice, at {at}{src}; YAML would keep only the last one: remove or "
                        "rename one of them",
                    )
                first[ident] = key
            _refuse_duplicates(value, sub, one_line, where, seen)


def _positions(a: yaml.Mark, b: yaml.Mark, one_line: bool) -> str:
    """'lines 3 and 7', or 'line 2, columns 5 and 11' (no line for one-line text)."""
    if a.line != b.line and not one_line:
        return f"lines {a.line + 1} and {b.line + 1}"
    line = "" if one_line else f"line {a.line + 1}, "
    return f"{line}columns {a.column + 1} and {b.column + 1}"


def yaml_problem(exc: yaml.YAMLError) -> str:
    """One line describing a YAML syntax error (problem and position)."""
    if isinstance(exc, yaml.MarkedYAMLError) and exc.problem:
        mark = exc.problem_mark
        pos = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        context = f" ({exc.context})" if exc.context else ""
        return f"{exc.problem}{context}{pos}"
    return " ".join(str(exc).split())


def load_yaml_file(path: Path, what: str) -> Any:
    """The content of a YAML file (``what``: "scene file", "sweep file"), refusing an
    unreadable file, duplicate keys and invalid YAML with one line naming the path."""
    text = read_text(path, "", what)
    try:
        return yaml_load(text, "", f"of {path}")
    except yaml.YAMLError as exc:
        raise SceneError("", f"{path} is not valid YAML: {yaml_problem(exc)}") from None
