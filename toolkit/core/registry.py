"""Generic plug-in registry: the single way trackers, enhancers and datasets are found and built.

In the spirit of mmengine's ``Registry`` and timm's ``register_model``/``create_model``: a plug-in is
a class (or factory function) decorated with ``@register_<kind>("name")``; ``create_<kind>("name",
**kwargs)`` builds it. Built-in plug-ins live in the top-level packages ``trackers``, ``enhancers``
and ``datasets``; third-party packages add theirs through the entry-point groups
``toolkit.trackers``, ``toolkit.enhancers`` and ``toolkit.datasets``. Both are imported lazily, on
the first lookup, so importing the toolkit stays cheap.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import sys
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable, Iterator

from toolkit.core.errors import DuplicateNameError, ToolkitError, UnknownNameError


@dataclass(frozen=True)
class Entry:
    name: str
    factory: Callable[..., Any]
    source: str  # "builtin", "user" or "entry point <dist>"

    @property
    def description(self) -> str:
        doc = inspect.getdoc(self.factory) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

    def availability(self) -> tuple[bool, str]:
        """Whether the plug-in can run here (e.g. its weights are found), and why not."""
        check = getattr(self.factory, "availability", None)
        if check is None:
            return True, ""
        return check()


class Registry:
    """A name → factory table for one kind of plug-in."""

    def __init__(self, kind: str, builtin_package: str | None = None, entry_point_group: str | None = None):
        self.kind = kind
        self.builtin_package = builtin_package
        self.entry_point_group = entry_point_group
        self._entries: dict[str, Entry] = {}
        self._discovered = False
        self._discovering = False
        self._loading_source: str | None = None  # the entry point being imported, for its registrations

    # -- registration ---------------------------------------------------------------------------
    def register(self, name: str, factory: Callable[..., Any] | None = None, *, source: str | None = None):
        """Register ``factory`` under ``name``; usable as ``@registry.register("name")``."""
        if not isinstance(name, str) or not name or name != name.strip().lower():
            raise ToolkitError(f"{self.kind} name must be a non-empty lower-case string, got {name!r}")
        if any(c in name for c in '/\\\0') or name.strip(".") == "" or not name.isprintable():
            raise ToolkitError(f"{self.kind} name {name!r} cannot be a file name (run folders are named after it)")

        def decorator(obj: Callable[..., Any]) -> Callable[..., Any]:
            where = source or self._loading_source or ("builtin" if self._is_builtin(obj) else "user")
            taken = self._entries.get(name)
            if taken is not None and taken.factory is not obj:
                raise DuplicateNameError(
                    f"{self.kind} name {name!r} is registered twice: by {_qualname(taken.factory)} "
                    f"({taken.source}) and by {_qualname(obj)} ({where}); rename one of them"
                )
            self._entries[name] = Entry(name, obj, where)
            try:
                obj.registered_name = name
            except (AttributeError, TypeError):
                pass
            return obj

        return decorator if factory is None else decorator(factory)

    def unregister(self, name: str) -> None:
        self._entries.pop(name, None)

    def _is_builtin(self, obj: Callable[..., Any]) -> bool:
        module = getattr(obj, "__module__", "") or ""
        return bool(self.builtin_package) and (
            module == self.builtin_package or module.startswith(self.builtin_package + ".")
        )

    # -- discovery ------------------------------------------------------------------------------
    def discover(self) -> None:
        """Import the built-in package and every entry point of this registry's group (once)."""
        if self._discovered or self._discovering:
            return
        self._discovering = True
        try:
            if self.builtin_package:
                importlib.import_module(self.builtin_package)
            if self.entry_point_group:
                for ep in metadata.entry_points(group=self.entry_point_group):
                    self._load_entry_point(ep)
        finally:
            self._discovering = False
        self._discovered = True

    def _load_entry_point(self, ep: metadata.EntryPoint) -> None:
        dist = getattr(getattr(ep, "dist", None), "name", None) or ep.value
        self._loading_source = f"entry point {dist}"
        try:
            obj = ep.load()
        except DuplicateNameError:
            raise
        except Exception as exc:  # a broken third-party plug-in must not break the toolkit: warn, skip it
            reason = (str(exc).strip().splitlines() or [""])[0][:200]
            print(f"toolkit: warning: skipped {self.kind} plug-in {ep.name!r} = {ep.value!r} (from {dist}): "
                  f"{type(exc).__name__}{': ' + reason if reason else ''}", file=sys.stderr)
            return
        finally:
            self._loading_source = None
        if inspect.ismodule(obj):
            return  # importing the module ran its @register_* decorators
        if not any(e.factory is obj for e in self._entries.values()):
            self.register(ep.name, obj, source=f"entry point {dist}")

    # -- lookup -----------------------------------------------------------------------------------
    def get(self, name: str) -> Entry:
        self.discover()
        try:
            return self._entries[name]
        except KeyError:
            pass
        close = difflib.get_close_matches(name, list(self._entries), n=3, cutoff=0.5)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        known = ", ".join(sorted(self._entries)) or "none"
        raise UnknownNameError(f"unknown {self.kind} {name!r}{hint} (registered: {known})") from None

    def create(self, name: str, **kwargs: Any) -> Any:
        """Build the plug-in ``name`` with keyword parameters; a bad keyword is a one-line error."""
        factory = self.get(name).factory
        try:
            inspect.signature(factory).bind(**kwargs)
        except TypeError as exc:
            raise ToolkitError(f"{self.kind} {name!r} does not accept these parameters: {exc}") from None
        except ValueError:  # builtins without a signature: let the call decide
            pass
        return factory(**kwargs)

    def names(self, pattern: str | None = None) -> list[str]:
        self.discover()
        import fnmatch

        names = sorted(self._entries)
        return [n for n in names if pattern is None or fnmatch.fnmatch(n, pattern)]

    def __contains__(self, name: str) -> bool:
        self.discover()
        return name in self._entries

    def __iter__(self) -> Iterator[Entry]:
        self.discover()
        return iter(self._entries[n] for n in sorted(self._entries))

    def __len__(self) -> int:
        self.discover()
        return len(self._entries)

    def __repr__(self) -> str:
        rows = "\n".join(f"  {e.name:<16} {e.description}" for e in self)
        return f"Registry({self.kind}, {len(self)} entries)\n{rows}"


def _qualname(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


TRACKERS = Registry("tracker", builtin_package="trackers", entry_point_group="toolkit.trackers")
ENHANCERS = Registry("enhancer", builtin_package="enhancers", entry_point_group="toolkit.enhancers")
DATASETS = Registry("dataset", builtin_package="datasets", entry_point_group="toolkit.datasets")


def register_tracker(name: str):
    return TRACKERS.register(name)


def register_enhancer(name: str):
    return ENHANCERS.register(name)


def register_dataset(name: str):
    return DATASETS.register(name)


def create_tracker(name: str, **kwargs: Any):
    return TRACKERS.create(name, **kwargs)


def create_enhancer(name: str, **kwargs: Any):
    return ENHANCERS.create(name, **kwargs)


def create_dataset(name: str, **kwargs: Any):
    return DATASETS.create(name, **kwargs)


def accepts_parameter(kind: str, name: str, param: str, unreadable: bool) -> bool:
    """Whether plug-in ``name`` of ``kind`` ("tracker", "enhancer" or "dataset") takes keyword
    ``param``; ``unreadable`` when its factory's signature cannot be read (a builtin): the caller
    says whether to pass the parameter and let the factory decide, or to leave it out."""
    registry = {"tracker": TRACKERS, "enhancer": ENHANCERS, "dataset": DATASETS}[kind]
    try:
        return param in inspect.signature(registry.get(name).factory).parameters
    except (TypeError, ValueError):
        return unreadable
