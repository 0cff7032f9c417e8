"""The ``--set name=value`` settings of ``smaexp fit``: names, defaults, checks.

Hyperparameters (stored in the model file): KP ``K`` (int >= 2, default 10, Ch. VI-A(a)),
``input_range`` (two numbers; default: covering the input's finite min and max, Ch. VI-A(c),
with the grid starting one ridge width below the min so that operator (0, 0) is the output's
offset), ``a`` (ridge width > 0; default eq. (43)), ``theta_init`` (``zeros`` | ``eq28``);
GLO-MAP ``n_elements`` (default 1), ``degree`` (default 3), ``input_range`` (default the
input's min/max), ``thesis_form`` (eq. (37) as printed, default false).

Fit options: ``ridge`` (offline, >= 0), ``bounds`` (KP: ``none`` | ``nonnegative`` | ``eq29`` |
``monotone``), ``gamma`` (KP online, default 10), ``gain`` (GLO-MAP online, default 10), ``dt``
(online; default the data's median step).

Any fit: ``span`` (> 0, the output's unit: what relative errors are relative to; default the
training output's span, max - min) and ``output_range`` (lo,hi: the physical output range,
e.g. the stroke; predictions outside it are warned about; default the training output range
widened by 10 % of its span on each side).

Thermal fits (``--thermal``) change three KP defaults: ``K=16``, ``bounds=monotone``,
``ridge=1`` (see ``_THERMAL_DEFAULTS``). ``tau`` (s, > 0: fixed; default: searched), ``tau_range``
(lo,hi s: the search's bounds), ``power`` (``linear``: a duty; ``square``: a voltage; default
from the input's unit), ``x0`` (``zero`` | ``first``), see :mod:`smaexp.models.thermal_input`.
"""

from __future__ import annotations

import difflib
import math
from typing import Any, Iterable, Sequence

import yaml

from ..errors import UsageError

__all__ = ["MODELS", "HYPER", "parse_settings", "resolve_settings", "BOUNDS"]

MODELS = ("kp", "glomap")

HYPER = {"kp": ("K", "input_range", "a", "theta_init"),
         "glomap": ("n_elements", "degree", "input_range", "thesis_form")}
_OPTIONS = {("kp", "offline"): ("bounds", "ridge"), ("kp", "online"): ("bounds", "gamma", "dt"),
            ("glomap", "offline"): ("ridge",), ("glomap", "online"): ("gain", "dt")}
_ANY = ("span", "output_range")
_THERMAL = ("tau", "tau_range", "power", "x0")
_DEFAULTS = {"kp": {"K": 10, "a": None, "theta_init": "zeros", "bounds": "none", "ridge": 0.0,
                    "gamma": 10.0},
             "glomap": {"n_elements": 1, "degree": 3, "thesis_form": False, "ridge": 0.0,
                        "gain": 10.0}}
#: defaults that differ for a thermal fit: a drive -> displacement map is one-signed (heating
#: moves the load one way), and the sign constraint keeps unexcited weights from growing wild;
#: the state spans the whole drive range while the wire transforms over part of it, so a finer
#: grid (K = 16: 136 operators); ridge 1 pins the weights of operators that hardly any sample
#: switches (each weight is pulled to 0 with the weight of one sample)
_THERMAL_DEFAULTS = {"kp": {"bounds": "monotone", "K": 16, "ridge": 1.0}, "glomap": {}}
BOUNDS = ("none", "nonnegative", "eq29", "monotone")
_THETA_INIT = ("zeros", "eq28")


def _suggest(word: str, options: Iterable[str]) -> str:
    best = difflib.get_close_matches(str(word), [str(o) for o in options], n=1, cutoff=0.5)
    return f" (did you mean '{best[0]}'?)" if best else ""


def parse_settings(items: Sequence[str] | None) -> dict[str, Any]:
    """``["K=16", "input_range=[0, 1.8]", "bounds=eq29"]`` -> a dict of values (read as YAML;
    ``input_range=0,1.8`` also works). Names are checked by :func:`resolve_settings`."""
    out: dict[str, Any] = {}
    for item in items or []:
        if "=" not in item:
            raise UsageError(f"'{item}' is not name=value", key="--set")
        k, v = (s.strip() for s in item.split("=", 1))
        if not k:
            raise UsageError(f"'{item}' has no name", key="--set")
        if k in out:
            raise UsageError(f"'{k}' is set twice", key="--set")
        try:
            val = yaml.safe_load(v) if v else None
        except yaml.YAMLError:
            val = v
        if isinstance(val, str) and "," in val:
            val = [s.strip() for s in val.split(",")]
        out[k] = val
    return out


def _num(name: str, v, *, lo: float | None = None, strict: bool = False, allow_none=False):
    if v is None and allow_none:
        return None
    try:
        x = float(v)
        if isinstance(v, bool):
            raise ValueError
    except (TypeError, ValueError):
        raise UsageError(f"expected a number, got {v!r}", key=f"--set {name}") from None
    if not math.isfinite(x) or (lo is not None and (x <= lo if strict else x < lo)):
        rel = ">" if strict else ">="
        raise UsageError(f"expected a finite number{f' {rel} {lo:g}' if lo is not None else ''}, "
                         f"got {v!r}", key=f"--set {name}")
    return x


def _int(name: str, v, lo: int):
    if isinstance(v, bool):
        x = None
    elif isinstance(v, int):
        x = v
    elif isinstance(v, str) and v.strip().lstrip("-").isdigit():
        x = int(v)
    else:
        x = None
    if x is None or x < lo:
        raise UsageError(f"expected an integer >= {lo}, got {v!r}", key=f"--set {name}")
    return x


def _bool(name: str, v):
    if isinstance(v, bool):
        return v
    if isinstance(v, str) and v.lower() in ("true", "false", "yes", "no", "1", "0"):
        return v.lower() in ("true", "yes", "1")
    if v in (0, 1):
        return bool(v)
    raise UsageError(f"expected true or false, got {v!r}", key=f"--set {name}")


def _choice(name: str, v, options: Sequence[str]):
    if v is None and "none" in options:
        return "none"
    if not isinstance(v, str) or v not in options:
        raise UsageError(f"expected one of {', '.join(options)}, got {v!r}{_suggest(str(v), options)}",
                         key=f"--set {name}")
    return v


def _range(name: str, v, positive: bool = False):
    if not isinstance(v, (list, tuple)) or len(v) != 2:
        raise UsageError(f"expected two numbers lo,hi (e.g. {name}=0,1.8), got {v!r}", key=f"--set {name}")
    lo, hi = (_num(name, x, lo=0.0 if positive else None, strict=positive) for x in v)
    if not lo < hi:
        raise UsageError(f"expected lo < hi, got {v!r}", key=f"--set {name}")
    return (lo, hi)


def _coerce(name: str, v):
    if name == "K":
        return _int(name, v, 2)
    if name == "n_elements":
        return _int(name, v, 1)
    if name == "degree":
        return _int(name, v, 0)
    if name in ("input_range", "output_range"):
        return _range(name, v)
    if name == "tau_range":
        return _range(name, v, positive=True)
    if name in ("a", "tau", "span"):
        return _num(name, v, lo=0.0, strict=True, allow_none=(name == "a"))
    if name in ("ridge", "gamma", "gain"):
        return _num(name, v, lo=0.0)
    if name == "dt":
        return _num(name, v, lo=0.0, strict=True)
    if name == "thesis_form":
        return _bool(name, v)
    if name == "bounds":
        return _choice(name, v, BOUNDS)
    if name == "theta_init":
        return _choice(name, v, _THETA_INIT)
    if name == "power":
        return _choice(name, v, ("linear", "square"))
    if name == "x0":
        return _choice(name, v, ("zero", "first"))
    raise AssertionError(name)


def resolve_settings(kind: str, method: str, settings: dict[str, Any], thermal: bool = False) -> dict[str, Any]:
    """Defaults filled in and every value checked; UsageError (key ``--set NAME``) otherwise."""
    allowed = HYPER[kind] + _OPTIONS[(kind, method)] + _ANY + (_THERMAL if thermal else ())
    other = "online" if method == "offline" else "offline"
    for k in settings:
        if k in allowed:
            continue
        if k in _OPTIONS[(kind, other)]:
            raise UsageError(f"'{k}' applies to {other} fits" + (" (add --online)" if other == "online"
                                                                 else " (drop --online)"), key="--set")
        if k in _THERMAL:
            raise UsageError(f"'{k}' applies to thermal fits (add --thermal)", key="--set")
        raise UsageError(f"unknown setting '{k}' for {kind}{_suggest(k, allowed)}; {method} "
                         f"{kind} settings: " + ", ".join(allowed), key="--set")
    if kind == "glomap" and settings.get("bounds") is not None:
        raise UsageError("bounds apply to KP fits", key="--set bounds")
    defaults = {**_DEFAULTS[kind], **(_THERMAL_DEFAULTS[kind] if thermal else {})}
    out = {k: v for k, v in defaults.items() if k in allowed}
    out.update({k: _coerce(k, v) for k, v in settings.items()})
    if "tau" in out and "tau_range" in out:
        raise UsageError("give tau (fixed) or tau_range (searched), not both", key="--set tau")
    return out
