"""Experiment specs: YAML files validated against a pydantic schema.

``load_spec(path, overrides)`` reads the file, merges the fragments it includes
(``include: FILE`` in any mapping, :mod:`smaexp.spec.includes`), applies ``--set key.path=value``
overrides, validates everything at once and returns a :class:`LoadedSpec`; any problem raises
:class:`~smaexp.errors.SpecError` with one line per problem (file:line, key path, expectation;
the fragment's file and line for a key that came from a fragment).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pydantic
import yaml

from ..errors import SmaexpError, SpecError
from .errors_map import spec_errors
from .includes import INCLUDE, Origins, resolve_includes
from .overrides import apply_overrides, parse_key_path
from .schema import Spec
from .yamlfile import format_path, parse_yaml, read_spec_text

#: libyaml's emitter where PyYAML has it: the same text as ``yaml.safe_dump`` (checked on every
#: spec under experiments/, tests/test_spec_dump.py) in a fifth of the time (a short run's start-up)
_DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)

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
    #: where each key was written (fragments' keys name their file)
    origins: Origins | None = field(default=None, repr=False)

    @property
    def fragments(self) -> list[Path]:
        """The fragment files the spec includes (absolute paths, in the order read)."""
        return list(self.origins.fragments) if self.origins else []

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

    def file_of(self, path: tuple) -> str:
        """The file the key ``path`` was written in: the spec, or the fragment it came from."""
        return self.origins.file_of(path) if self.origins else self.filename

    def error(self, message: str, path: tuple) -> SpecError:
        """A SpecError located at the key ``path`` of this spec (or of the fragment it came from)."""
        return SpecError(message, file=self.file_of(path), line=self.line_of(path), key=format_path(path))

    def resolved_body(self) -> str:
        """The spec with every default filled in and overrides applied, as YAML."""
        return yaml.dump(self.spec.model_dump(mode="json"), Dumper=_DUMPER, sort_keys=False,
                         allow_unicode=True)

    def resolved_yaml(self) -> str:
        """:meth:`resolved_body` under a comment naming the spec file and the overrides: what is
        stored beside the run."""
        head = f"# resolved from {self.filename}; relative paths below are relative to its folder"
        if self.fragments:
            head += "\n# includes: " + " ".join(str(f) for f in self.fragments)
        if self.overrides:
            head += "\n# overrides: " + " ".join(self.overrides)
        return head + "\n" + self.resolved_body()


def loads_spec(text: str, filename: str = "<spec>", overrides: list[str] | None = None,
               path: Path | None = None) -> LoadedSpec:
    """Parse, merge includes, apply overrides, validate. Relative paths in the spec (and its
    fragments, and ``--set`` values, from the current folder) end up relative to the spec's folder
    (the current folder for a spec with no file)."""
    data, lines = parse_yaml(text, filename)
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise SpecError(f"a spec is a mapping of keys (name, duration, dt, reference, ...), "
                        f"got {type(data).__name__}", file=filename, line=1)
    overrides = list(overrides or [])
    spec_dir = path.parent if path else Path.cwd()
    rebase = (Path.cwd(), spec_dir)
    # `--set x.include=FILE` chooses a fragment: it goes in before the merge, so that the spec's
    # own keys beside it still win; every other override applies to the merged content
    first = [o for o in overrides if "=" in o and _last_key(o) == INCLUDE]
    rest = [o for o in overrides if o not in first]
    touched = apply_overrides(data, first, rebase=rebase)
    origins = Origins(lines, filename)
    data = resolve_includes(data, origins, spec_dir)
    touched |= apply_overrides(data, rest, rebase=rebase)
    try:
        spec = Spec.model_validate(data)
    except pydantic.ValidationError as exc:
        raise spec_errors(exc, Spec, data, origins.lines, filename, touched, files=origins.files) from None
    return LoadedSpec(spec=spec, path=path, raw=data, lines=origins.lines, overrides=overrides,
                      origins=origins)


def _last_key(item: str):
    try:
        return parse_key_path(item.split("=", 1)[0])[-1]
    except SmaexpError:
        return None


def load_spec(path: str | Path, overrides: list[str] | None = None) -> LoadedSpec:
    path = Path(path)
    return loads_spec(read_spec_text(path), str(path), overrides, path=path)
