"""One plug-in with its parameters as one value: :class:`PluginSpec` (kind, name, params).

A tracker or an enhancer of a run is read the same way wherever it comes from: the command line
(:meth:`PluginSpec.from_command_line`: the name, the parameters its dedicated flags set, the
``--<kind>-param K=V`` pairs), a config or ``run.json`` record (:meth:`PluginSpec.from_record`), or
Python (``PluginSpec("enhancer", "lime", {"gamma": 0.8})``); it writes its record one way
(:meth:`PluginSpec.record`). ``name`` may carry a tag (``darklighter.synthdark_s350``) or be a chain
(``zerodce_pp+nlmeans``).

It is checked once against the constructor (:meth:`PluginSpec.validated`, which keeps the arguments
the factory will receive: the tag's under the given parameters) and built from those arguments
without checking them again (:meth:`PluginSpec.build`). What a run needs to know before building —
whether the tracker crops its own patches, which weights the plug-in will load — is read from the
class and the arguments, not from a built plug-in.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Optional

from toolkit.core.errors import ToolkitError
from toolkit.core.params import signature_of
from toolkit.core.registry import Entry, Registry, registry_of

KINDS = ("tracker", "enhancer")


@dataclass(frozen=True)
class PluginSpec:
    """A tracker or an enhancer and the parameters given to it (a tag's come from the registry)."""

    kind: str
    name: str
    params: Mapping[str, Any] = field(default_factory=dict)
    #: the factory's keyword arguments, filled by :meth:`validated`; ``dataclasses.replace`` (other
    #: parameters) drops them, so a changed value is checked again
    _arguments: Optional[dict] = field(default=None, init=False, compare=False, repr=False)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {self.kind!r}")
        object.__setattr__(self, "params", dict(self.params))

    def __hash__(self) -> int:  # the parameters are a dict: hashed by their key
        return hash((self.kind, self.name, self.key))

    # -- reading and writing ------------------------------------------------------------------------------
    @classmethod
    def from_command_line(cls, kind: str, name: str, pairs: list, given: dict) -> "PluginSpec":
        """``name`` with ``given`` (what its dedicated flags set) and the ``--<kind>-param`` ``pairs``,
        validated: a key given twice, or one the tag already sets, is a one-line error, as are a
        parameter the plug-in does not take and a value its constructor does not admit — all before
        the command writes anything."""
        params = dict(given)
        tag_params = registry_of(kind).tag_params(name) if pairs else {}
        for key, value in pairs:
            if key in params:
                raise ToolkitError(f"--{kind}-param {key} is given twice (or also by its own flag)")
            if key in tag_params:
                raise ToolkitError(f"{kind} {name} already sets {key}: give the tag or --{kind}-param {key}, not both")
            params[key] = value
        return cls(kind, name, params).validated()

    @classmethod
    def from_record(cls, kind: str, record: Mapping[str, Any]) -> "PluginSpec":
        """The plug-in a config or run.json ``record`` names (``record[kind]``, ``record[kind + "_params"]``),
        not yet validated; parameters that are not an object are a one-line error."""
        params = record.get(f"{kind}_params") or {}
        if not isinstance(params, dict):
            raise ToolkitError(f"{kind}_params is not an object")
        return cls(kind, record[kind], params)

    def record(self) -> dict[str, Any]:
        """What run.json records of this plug-in: its name and the parameters given to it."""
        return {self.kind: self.name, f"{self.kind}_params": self.params}

    def with_params(self, **params: Any) -> "PluginSpec":
        """The same plug-in with ``params`` set too (a Ray task's local copy of a file, its device)."""
        return PluginSpec(self.kind, self.name, {**self.params, **params})

    @property
    def key(self) -> str:
        """The parameters as one string: two values with the same name and key build the same plug-in."""
        return json.dumps(self.params, sort_keys=True, default=str)

    # -- the registry's view ------------------------------------------------------------------------------
    @property
    def registry(self) -> Registry:
        return registry_of(self.kind)

    @property
    def entry(self) -> Entry:
        return self.registry.get(self.name)

    def accepts(self, parameter: str) -> bool:
        """Whether the factory takes keyword ``parameter`` (an unreadable signature: no)."""
        signature = signature_of(self.entry.factory)
        return signature is not None and parameter in signature.parameters

    @property
    def supports_patch(self) -> bool:
        """A tracker that crops its own patches (its class says so), so the enhancer can act on them."""
        return bool(getattr(self.entry.factory, "supports_patch", False))

    # -- checking once, building ---------------------------------------------------------------------------
    def validated(self) -> "PluginSpec":
        """This value, its name, tag and parameters checked against the constructor (once: a second call
        returns at once); the arguments the factory receives are kept for :meth:`build`."""
        if self._arguments is None:
            object.__setattr__(self, "_arguments", self.registry.check_arguments(self.name, **self.params))
        return self

    @property
    def arguments(self) -> dict[str, Any]:
        """The factory's keyword arguments: the tag's parameters under the given ones, validated."""
        return dict(self.validated()._arguments)

    def build(self) -> Any:
        """The plug-in, built from the validated arguments (not checked again)."""
        return self.entry.factory(**self.arguments)

    def loaded_weights(self, built: Any = None) -> Optional[str | list[str]]:
        """The weights file or folder the plug-in will load, if it exists here, read from its arguments
        (a tag's file, or one given); a chain's learned stages: their files in stage order (one: that
        file). A plug-in that takes ``weights`` but is given none finds its default itself (the torch
        trackers, NanoTrack: ``$TOOLKIT_WEIGHTS``, the cache, ../shared): only then is the plug-in asked,
        ``built`` if given, else built for it."""
        route = getattr(self.entry.factory, "route", None)
        if route is not None:  # a chain: each stage's share of the parameters, each stage's tag
            found = [w for stage, routed in route(self.arguments)
                     for w in [PluginSpec(self.kind, stage, routed).loaded_weights()] if w]
            return None if not found else found[0] if len(found) == 1 else found
        path = self.arguments.get("weights")
        if path is None and self.accepts("weights"):
            path = getattr(self.build() if built is None else built, "weights", None)
        if isinstance(path, (list, tuple)):
            found = [str(p) for p in path if isinstance(p, (str, Path)) and Path(p).exists()]
            return found or None
        if isinstance(path, (str, Path)) and Path(path).exists():
            return str(path)
        return None
