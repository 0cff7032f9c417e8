"""Experiment specs: YAML files validated against a pydantic schema.

``load_spec(path, overrides)`` reads the file, applies ``--set key.path=value`` overrides,
validates everything at once and returns a :class:`LoadedSpec`; any problem raises
:class:`~smaexp.errors.SpecError` with one line per problem (file:line, key path, expectation).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pydantic
import yaml

from ..errors import SpecError
from .errors_map import spec_errors
from .overrides import apply_overrides
from .schema import Spec
from .yamlfile import format_path, parse_yaml, read_spec_text

__all__ = ["LoadedSpec", "Spec", "load_spec", "loads_spec"]


@dataclass
class LoadedSpec:
    spec: Spec
    path: Path | None
    raw: dict
    lines: dict = field(repr=False)
    overrides: list[str] = field(default_factory=list)
    #: the data root the run goes to (``--data``); a replay plant finds its run there
    data_root: Path | None = None

    @property
    def base_dir(self) -> Path:
        return self.path.parent if self.path else Path.cwd()

    @property
    def filename(self) -> str:
        return str(self.path) if self.path else "<spec>"

    def resolve(self, file: str | Path) -> Path:
        """A file the spec names: ``~`` expanded; relative paths from the spec's folder."""
        p = Path(file).expanduser()
        return p if p.is_absolute() else self.base_dir / p

    def line_of(self, path: tuple) -> int | None:
        for n in range(len(path), -1, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return None

    def error(self, message: str, path: tuple) -> SpecError:
        """A SpecError located at the key ``path`` of this spec."""
        return SpecError(message, file=self.filename, line=self.line_of(path), key=format_path(path))

    def resolved_body(self) -> str:
        """The spec with every default filled in and overrides applied, as YAML."""
        return yaml.safe_dump(self.spec.model_dump(mode="json"), sort_keys=False, allow_unicode=True)

    def resolved_yaml(self) -> str:
        """:meth:`resolved_body` under a comment naming the spec file and the overrides: what is
        stored beside the run."""
        head = f"# resolved from {self.filename}"
        if self.overrides:
            head += "\n# overrides: " + " ".join(self.overrides)
        return head + "\n" + self.resolved_body()


def loads_spec(text: str, filename: str = "<spec>", overrides: list[str] | None = None,
               path: Path | None = None) -> LoadedSpec:
    data, lines = parse_yaml(text, filename)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SpecError(f"a spec is a mapping of keys (name, duration, dt, reference, ...), "
                        f"got {type(data).__name__}", file=filename, line=1)
    overrides = list(overrides or [])
    touched = apply_overrides(data, overrides)
    try:
        spec = Spec.model_validate(data)
    except pydantic.ValidationError as exc:
        raise spec_errors(exc, Spec, data, lines, filename, touched) from None
    return LoadedSpec(spec=spec, path=path, raw=data, lines=lines, overrides=overrides)


def load_spec(path: str | Path, overrides: list[str] | None = None) -> LoadedSpec:
    path = Path(path)
    return loads_spec(read_spec_text(path), str(path), overrides, path=path)
