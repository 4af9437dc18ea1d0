"""Generic plug-in registry: the single way trackers, enhancers and datasets are found and built.

In the spirit of mmengine's ``Registry`` and timm's ``register_model``/``create_model``: a plug-in is
a class (or factory function) decorated with ``@register_<kind>("name")``; ``create_<kind>("name",
**kwargs)`` builds it. Third-party packages add theirs through the entry-point groups
``toolkit.trackers``, ``toolkit.enhancers`` and ``toolkit.datasets``; a broken one is skipped with a
warning naming it. A plug-in in a single file is imported by ``toolkit --plugins FILE``
(:mod:`toolkit.core.plugin_files`).

**Lazy built-ins.** The packages ``trackers``, ``enhancers`` and ``datasets`` say only *where* their
plug-ins are: their ``__init__`` lists the modules that declare one (``LOCATIONS``, as mmengine's
``locations``). Each of those says *what* its plug-in is, without importing torch: it *declares*
it (:meth:`Registry.declare`) with the ``"module:attribute"`` that holds it
(``"enhancers.darklighter.enhancer:DarkLighter"``) and what a lookup needs to know — its one-line
description (or none: then the first line of the attribute's docstring, for a module that is itself
torch-free), its tags, its extras, an availability check that only looks at files. The registry
imports the declarations on its first lookup; the plug-in's module (and torch with it) on the first
``entry.factory`` or ``create``, and the declared attribute becomes the entry's factory. So ``toolkit
list`` and name lookups never import torch.

**Extras.** A plug-in may carry what other commands can do with it, in ``extras`` (a mapping, in
its declaration or its ``@register_*``): the registry stores it and knows none of its keys; each
command reads its own (``toolkit train`` its ``"train"`` recipe module, ``toolkit export`` its
``"export"`` flag, ``toolkit bench`` its ``"bench"`` entry, a ``"module:function"`` resolved with
:func:`resolve_target`). The benchmark runs the entries in the order the plug-ins were declared
(:meth:`Registry.in_declared_order`), so a new plug-in brings its measurements with it.

**Built-ins need no decorator**: a declared plug-in's module is imported on first use and the
declared attribute is its factory; ``@register_*`` stays the way in for a user's plug-in.

**Tags** (timm's ``resnet50.a1_in1k``): a plug-in may carry named variants, each a set of
constructor parameters (:class:`Tag`): ``darklighter.synthdark_s350`` is DarkLighter with our weights,
``nanotrack.opencv`` NanoTrack with OpenCV's preset. A bare name means the plug-in's default tag. A
parameter given to ``create`` overrides the tag's (a file given on the command line, or the copy a
Ray task received); a tag's file that does not exist is a one-line error naming it, never a silent
fallback to other weights.
"""

from __future__ import annotations

import difflib
import importlib
import inspect
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from importlib import metadata
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Optional

from toolkit.core.errors import DuplicateNameError, ToolkitError, UnknownNameError, first_line
from toolkit.core.params import check_parameters, signature_of
from toolkit.core.sources import Source, cached, fetch

#: parameters that name files or folders: a tag's are checked to exist before the plug-in is built
FILE_PARAMETERS = ("weights", "onnx_model")
#: separates a plug-in's name from its tag: ``darklighter.synthdark_s350``
TAG_SEPARATOR = "."
#: joins plug-ins into a chain applied one after another: ``zerodce_pp+nlmeans`` (enhancers)
CHAIN_SEPARATOR = "+"


@dataclass(frozen=True)
class Tag:
    """One named variant of a plug-in, addressed as ``name.tag``: the constructor parameters it
    stands for (``{"weights": path}``, ``{"preset": "opencv"}``), one line about it, and where its
    published weights come from (``source``: a :class:`~toolkit.core.sources.Source`, or a tuple of
    them for several files), fetched into the cache by ``toolkit weights fetch name.tag``.

    With one source, the tag's ``weights`` file is the cached download when there is one, else the
    path its parameters name (this workplace's copy, in ``../shared``); a plug-in whose weights are
    several files (NanoTrack) looks in its :meth:`downloads` itself."""

    params: Mapping[str, Any]
    about: str = ""
    source: Source | tuple[Source, ...] | None = None
    #: the plug-in's name, filled in by its registry entry: the cache folder of its downloads
    plugin: str = field(default="", compare=False)

    @property
    def sources(self) -> tuple[Source, ...]:
        return () if self.source is None else self.source if isinstance(self.source, tuple) else (self.source,)

    def downloads(self) -> list[Path]:
        """Where each source's file lies in the weights cache, whether or not it is there."""
        return [cached(source, self.plugin) for source in self.sources]

    def files(self) -> dict[str, Path]:
        """The parameters of this tag that name files, as paths (``weights``: the cached download first)."""
        found = {key: Path(value) for key, value in self.params.items()
                 if key in FILE_PARAMETERS and value is not None}
        if len(self.sources) == 1 and "weights" in found and self.downloads()[0].is_file():
            found["weights"] = self.downloads()[0]
        return found

    def missing(self) -> list[Path]:
        return [path for path in self.files().values() if not path.exists()]

    def arguments(self) -> dict[str, Any]:
        """The parameters as the factory receives them (files as strings, as the command line gives them)."""
        return {**self.params, **{key: str(path) for key, path in self.files().items()}}

    def fetch(self, progress: bool = True) -> list[Path]:
        """Download this tag's published files into the cache (those there already are kept)."""
        return [fetch(source, self.plugin, progress) for source in self.sources]

    def how_to_get(self, name: str) -> str:
        """What puts this tag's weights here, for the one-line errors (``name``: ``plugin.tag``)."""
        by_hand = [s for s in self.sources if s.manual]
        if by_hand:
            return f"{by_hand[0].how}; put it at {cached(by_hand[0], self.plugin)}"
        return f"`toolkit weights fetch {name}` downloads {'them' if len(self.sources) > 1 else 'it'}"


def chain_stages(name: str) -> list[str]:
    """The stages of a chain's name, ``["zerodce_pp", "nlmeans"]`` from ``"zerodce_pp+nlmeans"``;
    ``[name]`` for a single plug-in."""
    return name.split(CHAIN_SEPARATOR) if isinstance(name, str) and CHAIN_SEPARATOR in name else [name]


def split_tag(name: str) -> tuple[str, Optional[str]]:
    """``("darklighter", "synthdark_s350")`` from ``"darklighter.synthdark_s350"``; ``(name, None)``
    for a bare name."""
    base, separator, tag = name.partition(TAG_SEPARATOR)
    return (base, tag) if separator else (name, None)


class Entry:
    """One plug-in: its name, where it comes from, its tags, and its factory, imported on first use.

    A built-in entry is declared before its module is imported, so its description, tags, extras,
    shown parameter defaults and availability are known without importing it; an entry registered by
    ``@register_*`` (a user's or an entry point's plug-in) reads them from the factory itself.
    """

    def __init__(self, name: str, factory: Optional[Callable[..., Any]] = None, source: str = "builtin", *,
                 target: Optional[str] = None, description: Optional[str] = None,
                 tags: Optional[Mapping[str, Tag | Mapping[str, Any]]] = None, default_tag: Optional[str] = None,
                 availability: Optional[Callable[[], tuple[bool, str]] | str] = None,
                 defaults: Optional[Mapping[str, Any]] = None, extras: Optional[Mapping[str, Any]] = None,
                 kind: str = "plug-in"):
        if factory is None and target is None:
            raise ToolkitError(f"{kind} {name!r}: give its factory or the module:attribute that holds it")
        self.name, self.source, self.kind = name, source, kind
        self.target = target  # "module:attribute" of a declared plug-in, imported on first use
        self._factory = factory
        self._description = description
        self.tags: dict[str, Tag] = {tag: replace(value if isinstance(value, Tag) else Tag(dict(value)), plugin=name)
                                     for tag, value in (tags or {}).items()}
        for tag in self.tags:
            _check_name(tag, f"{kind} {name!r} tag")
        if default_tag is not None and default_tag not in self.tags:
            raise ToolkitError(f"{kind} {name!r}: default tag {default_tag!r} is not one of its tags "
                               f"({', '.join(self.tags) or 'none'})")
        self.default_tag = default_tag if default_tag is not None else next(iter(self.tags), None)
        self._availability = availability
        self._defaults = dict(defaults) if defaults is not None else None
        self.extras: dict[str, Any] = dict(extras or {})

    def __repr__(self) -> str:
        return f"Entry({self.name!r}, {self.qualname}, {self.source!r})"

    # -- the factory, imported on first use ----------------------------------------------------------------
    @property
    def loaded(self) -> bool:
        return self._factory is not None

    @property
    def factory(self) -> Callable[..., Any]:
        if self._factory is None:
            found = _attribute(self.target)  # importing its module runs @register_*, which fills this entry
            if self._factory is None:
                self._factory = found
                _set_registered_name(found, self.name)
        return self._factory

    @property
    def qualname(self) -> str:
        return _qualname(self._factory) if self._factory is not None else self.target.replace(":", ".")

    # -- what a lookup shows, without importing a declared plug-in ----------------------------------------
    @property
    def description(self) -> str:
        if self._description is not None:
            return self._description
        doc = inspect.getdoc(self.factory) or ""
        return doc.strip().splitlines()[0] if doc.strip() else ""

    def parameter_default(self, parameter: str) -> Any:
        """The default of the factory's keyword ``parameter``, ``inspect.Parameter.empty`` when it has
        none or no such parameter (a declared plug-in: as declared)."""
        if self._defaults is not None:
            return self._defaults.get(parameter, inspect.Parameter.empty)
        try:
            found = inspect.signature(self.factory).parameters.get(parameter)
        except (TypeError, ValueError):
            return inspect.Parameter.empty
        return inspect.Parameter.empty if found is None else found.default

    def availability(self) -> tuple[bool, str]:
        """Whether the plug-in can run here, and why not: its declared check, else whether its default
        tag's files exist, else its factory's ``availability()`` (a user's or an entry point's plug-in)."""
        if isinstance(self._availability, str):
            return _attribute(self._availability)()
        if self._availability is not None:
            return self._availability()
        if self.default_tag is not None:
            variant = self.tags[self.default_tag]
            if variant.missing():
                if variant.sources:
                    return False, f"no weights: {variant.how_to_get(f'{self.name}.{self.default_tag}')}"
                return False, f"no weights ({self.name}.{self.default_tag}: its file is missing)"
        if self._factory is None:
            return True, ""  # a declared plug-in without a check needs nothing but its code
        check = getattr(self._factory, "availability", None)
        return (True, "") if check is None else check()

    # -- tags ---------------------------------------------------------------------------------------------
    def tag(self, tag: str) -> Tag:
        try:
            return self.tags[tag]
        except KeyError:
            if not self.tags:
                raise UnknownNameError(f"{self.kind} {self.name} has no tag {tag!r}: it has no tags") from None
            known = ", ".join(f"{self.name}.{t}" for t in self.tags)
            raise UnknownNameError(f"{self.kind} {self.name} has no tag {tag!r} (its tags: {known})") from None

    def arguments(self, tag: Optional[str], given: Mapping[str, Any]) -> dict[str, Any]:
        """The factory's keyword arguments for ``name.tag`` (``tag`` None: the default tag): the tag's
        parameters under ``given``. A file of the tag that is used and missing is a one-line error."""
        chosen = tag if tag is not None else self.default_tag
        if chosen is None:
            return dict(given)
        variant = self.tag(chosen)
        for key, path in variant.files().items():
            if key not in given and not path.exists():
                if variant.sources:
                    raise ToolkitError(f"{self.kind} {self.name}.{chosen}: {key} file not found, in the weights "
                                       f"cache or here; {variant.how_to_get(f'{self.name}.{chosen}')} (or pass a "
                                       f"{key} file)", path)
                about = f" ({variant.about})" if variant.about else ""
                others = [f"{self.name}.{t}" for t in self.tags if t != chosen]
                instead = f"; or choose another tag: {', '.join(others)}" if others else ""
                raise ToolkitError(f"{self.kind} {self.name}.{chosen}: {key} file not found{about}; pass a "
                                   f"{key} file instead{instead}", path)
        return {**variant.arguments(), **given}


def resolve_target(path: str) -> Any:
    """The attribute a ``"module:attribute"`` string names (its module imported), as commands resolve
    the entries a plug-in's extras name."""
    return _attribute(path)


def _attribute(path: str) -> Any:
    """The object at ``"module:attribute.attribute"``, its module imported."""
    module_name, _, attributes = path.partition(":")
    obj: Any = importlib.import_module(module_name)
    for attribute in attributes.split("."):
        obj = getattr(obj, attribute)
    return obj


def _check_name(name: str, what: str) -> None:
    if not isinstance(name, str) or not name or name != name.strip().lower():
        raise ToolkitError(f"{what} must be a non-empty lower-case string, got {name!r}")
    if any(c in name for c in '/\\\0') or name.strip(".") == "" or not name.isprintable():
        raise ToolkitError(f"{what} {name!r} cannot be a file name (run folders are named after it)")
    if TAG_SEPARATOR in name:
        raise ToolkitError(f"{what} {name!r} cannot hold {TAG_SEPARATOR!r}: it separates a name from its tag "
                           f"(darklighter.synthdark_s350)")
    if CHAIN_SEPARATOR in name:
        raise ToolkitError(f"{what} {name!r} cannot hold {CHAIN_SEPARATOR!r}: it joins the stages of a chain "
                           f"(zerodce_pp+nlmeans)")


def _set_registered_name(obj: Any, name: str) -> None:
    try:
        obj.registered_name = name
    except (AttributeError, TypeError):
        pass


class Registry:
    """A name → plug-in table for one kind of plug-in (tracker, enhancer, dataset)."""

    def __init__(self, kind: str, builtin_package: str | None = None, entry_point_group: str | None = None):
        self.kind = kind
        self.builtin_package = builtin_package
        self.entry_point_group = entry_point_group
        self._entries: dict[str, Entry] = {}
        self._discovered = False
        self._discovering = False
        self._loading_source: str | None = None  # the entry point being imported, for its registrations
        self._chain_target: str | None = None  # "module:attribute" that joins built stages into one plug-in
        self._chains: dict[str, Entry] = {}

    # -- registration ---------------------------------------------------------------------------
    def register(self, name: str, factory: Callable[..., Any] | None = None, *, source: str | None = None,
                 tags: Optional[Mapping[str, Tag | Mapping[str, Any]]] = None, default_tag: Optional[str] = None,
                 extras: Optional[Mapping[str, Any]] = None):
        """Register ``factory`` under ``name``; usable as ``@registry.register("name")``. ``tags``:
        its named variants (``name.tag``), ``default_tag`` the one a bare name means (default: the first);
        ``extras``: what commands may do with it besides running it (see the module's docstring)."""
        _check_name(name, f"{self.kind} name")

        def decorator(obj: Callable[..., Any]) -> Callable[..., Any]:
            where = source or self._loading_source or ("builtin" if self._is_builtin(obj) else "user")
            taken = self._entries.get(name)
            if taken is not None and taken._factory is None and taken.target == _target(obj):
                taken._factory = obj  # the module of a declared plug-in is being imported: fill its entry
            elif taken is not None and taken._factory is not obj:
                raise DuplicateNameError(
                    f"{self.kind} name {name!r} is registered twice: by {taken.qualname} "
                    f"({taken.source}) and by {_qualname(obj)} ({where}); rename one of them"
                )
            else:
                self._entries[name] = Entry(name, obj, where, tags=tags, default_tag=default_tag, extras=extras,
                                            kind=self.kind)
            _set_registered_name(obj, name)
            return obj

        return decorator if factory is None else decorator(factory)

    def declare(self, name: str, target: str, description: Optional[str] = None, *,
                tags: Optional[Mapping[str, Tag | Mapping[str, Any]]] = None, default_tag: Optional[str] = None,
                availability: Optional[Callable[[], tuple[bool, str]] | str] = None,
                defaults: Optional[Mapping[str, Any]] = None, extras: Optional[Mapping[str, Any]] = None) -> None:
        """Declare a built-in plug-in without importing it: ``target`` is ``"module:attribute"``,
        imported on first use; the rest is what a lookup shows (``toolkit list``): the one-line
        ``description`` (None: the first line of the attribute's docstring, which imports its
        module), its ``tags``, the parameter ``defaults`` it shows, and an ``availability`` check
        that only looks at files (a function, or the ``"module:attribute"`` of one in a module
        that imports no torch); ``extras``: what commands may do with it (see the module's docstring)."""
        _check_name(name, f"{self.kind} name")
        if name in self._entries:
            raise DuplicateNameError(f"{self.kind} name {name!r} is declared twice: {self._entries[name].qualname} "
                                     f"and {target.replace(':', '.')}")
        self._entries[name] = Entry(name, None, "builtin", target=target, description=description, tags=tags,
                                    default_tag=default_tag, availability=availability,
                                    defaults=defaults or {}, extras=extras, kind=self.kind)

    def name_of(self, obj: Any) -> Optional[str]:
        """The name ``obj`` (a plug-in's class or function) is registered or declared under, else None:
        a built-in needs no decorator to know its own name, even when built without the registry."""
        name = getattr(obj, "registered_name", None)
        if name is not None:
            return name
        self.discover()
        target = _target(obj)
        for entry in self._entries.values():
            if entry.target == target:
                _set_registered_name(obj, entry.name)
                return entry.name
        return None

    def declare_chain(self, target: str) -> None:
        """Let names joined by ``+`` stand for their plug-ins applied one after another:
        ``target(stages, names)`` (``"module:attribute"``, imported on first use) joins the built
        stages into one plug-in. A chain is then one plug-in everywhere a name is accepted."""
        self._chain_target = target

    def _chain_entry(self, name: str) -> Entry:
        """The entry of the chain ``name``, made on first lookup: its factory takes every parameter
        that one of its stages takes and passes each to the stages that take it."""
        if name in self._chains:
            return self._chains[name]
        stages = chain_stages(name)
        if "" in stages:
            raise UnknownNameError(f"{self.kind} chain {name!r} has an empty stage (write a+b)")
        resolved = [self.resolve(stage) for stage in stages]  # an unknown stage: one line naming it
        entry = Entry(name, _chain_factory(self, stages, [e for e, _ in resolved]), "chain",
                      description=" then ".join(stages) + " (a chain: each stage on the one before's output)",
                      availability=lambda: _chain_availability([e for e, _ in resolved]),
                      defaults={}, kind=self.kind)
        self._chains[name] = entry
        return entry

    def unregister(self, name: str) -> None:
        self._entries.pop(name, None)

    def _is_builtin(self, obj: Callable[..., Any]) -> bool:
        module = getattr(obj, "__module__", "") or ""
        return bool(self.builtin_package) and (
            module == self.builtin_package or module.startswith(self.builtin_package + ".")
        )

    # -- discovery ------------------------------------------------------------------------------
    def discover(self) -> None:
        """Import the built-in package, the declarations its ``LOCATIONS`` name (not their plug-ins),
        and every entry point of this registry's group (once)."""
        if self._discovered or self._discovering:
            return
        self._discovering = True
        try:
            if self.builtin_package:
                package = importlib.import_module(self.builtin_package)
                locations = [f"{self.builtin_package}.{where}" for where in getattr(package, "LOCATIONS", ())]
                for location in locations:
                    importlib.import_module(location)
                self._in_location_order(locations)
            if self.entry_point_group:
                for ep in metadata.entry_points(group=self.entry_point_group):
                    self._load_entry_point(ep)
        finally:
            self._discovering = False
        self._discovered = True

    def _in_location_order(self, locations: list[str]) -> None:
        """Put the built-ins in the order of their package's ``LOCATIONS`` (a declaration imported
        before the first lookup, by importing its plug-in, declared itself early), the rest after."""
        def rank(entry: Entry) -> int:
            module = (entry.target or "").split(":")[0]
            return next((i for i, where in enumerate(locations) if module == where or module.startswith(where + ".")),
                        len(locations))

        self._entries = dict(sorted(self._entries.items(), key=lambda item: rank(item[1])))  # stable

    def _load_entry_point(self, ep: metadata.EntryPoint) -> None:
        dist = getattr(getattr(ep, "dist", None), "name", None) or ep.value
        self._loading_source = f"entry point {dist}"
        try:
            obj = ep.load()
        except DuplicateNameError:
            raise
        except Exception as exc:  # a broken third-party plug-in must not break the toolkit: warn, skip it
            print(f"toolkit: warning: skipped {self.kind} plug-in {ep.name!r} = {ep.value!r} (from {dist}): "
                  f"{first_line(exc, with_type=True)}", file=sys.stderr)
            return
        finally:
            self._loading_source = None
        if inspect.ismodule(obj):
            return  # importing the module ran its @register_* decorators
        if not any(e._factory is obj for e in self._entries.values()):  # never imports a declared plug-in
            self.register(ep.name, obj, source=f"entry point {dist}")

    # -- lookup -----------------------------------------------------------------------------------
    def resolve(self, name: str) -> tuple[Entry, Optional[str]]:
        """The entry of ``name`` or ``name.tag``, and the tag (None for a bare name); an unknown name
        or tag is a one-line error listing the known ones."""
        self.discover()
        if isinstance(name, str) and CHAIN_SEPARATOR in name and self._chain_target is not None:
            return self._chain_entry(name), None
        base, tag = split_tag(name) if isinstance(name, str) else (name, None)
        entry = self._entries.get(base)
        if entry is None:
            close = difflib.get_close_matches(str(base), list(self._entries), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
            known = ", ".join(sorted(self._entries)) or "none"
            raise UnknownNameError(f"unknown {self.kind} {name!r}{hint} (registered: {known})")
        if tag is not None:
            entry.tag(tag)  # an unknown tag: one line listing the known ones
        return entry, tag

    def get(self, name: str) -> Entry:
        """The entry of ``name`` (or of ``name.tag``, whose tag must exist)."""
        return self.resolve(name)[0]

    def arguments(self, name: str, **kwargs: Any) -> dict[str, Any]:
        """The keyword arguments ``create(name, **kwargs)`` passes: ``name``'s tag (or default tag)
        parameters, under ``kwargs``."""
        entry, tag = self.resolve(name)
        return entry.arguments(tag, kwargs)

    def tag_params(self, name: str) -> dict[str, Any]:
        """The parameters the tag written in ``name`` sets ({} for a bare name): a flag that sets one
        of them too is a contradiction the command line refuses."""
        entry, tag = self.resolve(name)
        return {} if tag is None else dict(entry.tag(tag).params)

    def default_file(self, name: str, parameter: str = "weights") -> Optional[str]:
        """The file ``parameter`` of ``name``'s default tag, if the plug-in has one and it exists here."""
        entry = self.get(name)
        if entry.default_tag is None:
            return None
        path = entry.tags[entry.default_tag].files().get(parameter)
        return str(path) if path is not None and path.exists() else None

    def check_arguments(self, name: str, **kwargs: Any) -> dict[str, Any]:
        """The keyword arguments ``create(name, **kwargs)`` would pass, each checked against the
        factory's signature, read once: a keyword it does not take is a one-line error naming those it
        takes; a value it does not admit, one naming the parameter
        (:func:`toolkit.core.params.check_parameters`). :class:`toolkit.core.plugin_spec.PluginSpec`
        calls it once and builds what it returned; ``create`` calls it for callers that did not."""
        entry, tag = self.resolve(name)
        arguments = entry.arguments(tag, kwargs)
        factory = entry.factory
        signature = signature_of(factory)  # read once, for the names and the values
        if signature is not None:  # None: a builtin without a signature, the call decides
            taken = signature.parameters
            if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in taken.values()):
                unknown = [key for key in kwargs if key not in taken]
                if unknown:
                    names = ", ".join(k for k in taken if k not in ("self", "device")) or "none"
                    raise ToolkitError(f"{self.kind} {name} has no parameter {unknown[0]!r} (it takes: {names})")
            try:
                signature.bind(**arguments)
            except TypeError as exc:
                raise ToolkitError(f"{self.kind} {name!r} does not accept these parameters: {exc}") from None
        check_parameters(f"{self.kind} {name}", factory, arguments, FILE_PARAMETERS, signature)
        for stage, routed in getattr(factory, "route", lambda _: [])(arguments):  # a chain: each stage's share
            self.check_arguments(stage, **routed)
        return arguments

    def create(self, name: str, **kwargs: Any) -> Any:
        """Build the plug-in ``name`` (or ``name.tag``) with keyword parameters; a bad keyword or
        value is a one-line error (:meth:`check_arguments`)."""
        return self.get(name).factory(**self.check_arguments(name, **kwargs))

    def names(self, pattern: str | None = None) -> list[str]:
        """The registered names (without tags), sorted, optionally only those matching a glob."""
        self.discover()
        import fnmatch

        names = sorted(self._entries)
        return [n for n in names if pattern is None or fnmatch.fnmatch(n, pattern)]

    def __contains__(self, name: str) -> bool:
        self.discover()
        if isinstance(name, str) and CHAIN_SEPARATOR in name and self._chain_target is not None:
            return all(stage in self for stage in chain_stages(name))
        base, tag = split_tag(name) if isinstance(name, str) else (name, None)
        entry = self._entries.get(base)
        return entry is not None and (tag is None or tag in entry.tags)

    def in_declared_order(self) -> list[Entry]:
        """The entries in the order they were declared or registered (the built-ins in their table's
        order): for output whose order the table sets, such as the bench entries; iterating the
        registry gives them by name."""
        self.discover()
        return list(self._entries.values())

    def __iter__(self) -> Iterator[Entry]:
        self.discover()
        return iter(self._entries[n] for n in sorted(self._entries))

    def __len__(self) -> int:
        self.discover()
        return len(self._entries)

    def __repr__(self) -> str:
        rows = "\n".join(f"  {e.name:<16} {e.description}" for e in self)
        return f"Registry({self.kind}, {len(self)} entries)\n{rows}"


def _chain_availability(entries: list[Entry]) -> tuple[bool, str]:
    for entry in entries:
        ok, why = entry.availability()
        if not ok:
            return False, f"{entry.name}: {why}"
    return True, ""


def _stage_parameters(entry: Entry) -> Optional[Mapping[str, inspect.Parameter]]:
    """The keyword parameters of a stage's factory (None: unreadable, a builtin)."""
    try:
        return inspect.signature(entry.factory).parameters
    except (TypeError, ValueError):
        return None


def _chain_factory(registry: Registry, stages: list[str], entries: list[Entry]) -> Callable[..., Any]:
    """A factory for the chain ``stages``: each parameter goes to every stage that takes it
    (``map_size`` to each stage that has maps); a file parameter taken by two stages is ambiguous."""
    accepted = [_stage_parameters(entry) or {} for entry in entries]

    def route(params: Mapping[str, Any]) -> list[tuple[str, dict[str, Any]]]:
        """Each stage with the parameters it takes."""
        for key in params:
            takers = [stage for stage, taken in zip(stages, accepted) if key in taken]
            if key in FILE_PARAMETERS and len(takers) > 1:
                raise ToolkitError(f"{registry.kind} chain {'+'.join(stages)}: {key} would go to {', '.join(takers)}; "
                                   f"name each stage's {key} by its tag instead")
        return [(stage, {k: v for k, v in params.items() if k in taken}) for stage, taken in zip(stages, accepted)]

    def build(**params: Any) -> Any:
        # each stage's share was checked with the chain's (check_arguments): built, not checked again
        built = [registry.get(stage).factory(**registry.arguments(stage, **routed)) for stage, routed in route(params)]
        return _attribute(registry._chain_target)(built, stages)

    build.route = route  # type: ignore[attr-defined]  # check_arguments checks each stage's share

    merged: dict[str, inspect.Parameter] = {}
    for taken in accepted:
        for key, parameter in taken.items():
            if key not in merged and parameter.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD,
                                                        inspect.Parameter.KEYWORD_ONLY):
                merged[key] = parameter.replace(kind=inspect.Parameter.KEYWORD_ONLY)
    build.__signature__ = inspect.Signature(list(merged.values()))  # type: ignore[attr-defined]
    build.__doc__ = " then ".join(stages)
    return build


def _target(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}:{getattr(obj, '__qualname__', '?')}"


def _qualname(obj: Any) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


TRACKERS = Registry("tracker", builtin_package="trackers", entry_point_group="toolkit.trackers")
ENHANCERS = Registry("enhancer", builtin_package="enhancers", entry_point_group="toolkit.enhancers")
DATASETS = Registry("dataset", builtin_package="datasets", entry_point_group="toolkit.datasets")


@contextmanager
def registering_from(source: str) -> Iterator[None]:
    """Mark what ``@register_*`` registers inside as coming from ``source`` (``file my_enhancer.py``),
    the built-ins and entry points discovered first: a name one of them takes is then a clash
    naming both."""
    registries = (TRACKERS, ENHANCERS, DATASETS)
    for registry in registries:
        registry.discover()
    saved = [registry._loading_source for registry in registries]
    for registry in registries:
        registry._loading_source = source
    try:
        yield
    finally:
        for registry, before in zip(registries, saved):
            registry._loading_source = before


def register_tracker(name: str, **declared: Any):
    """``@register_tracker("name")``, optionally with ``tags={...}`` and ``default_tag=``."""
    return TRACKERS.register(name, **declared)


def register_enhancer(name: str, **declared: Any):
    """``@register_enhancer("name")``, optionally with ``tags={...}``, ``default_tag=`` and ``extras=``
    (e.g. ``{"bench": "mypkg.bench:print_bench"}``, its entry in ``toolkit bench enhancers``)."""
    return ENHANCERS.register(name, **declared)


def register_dataset(name: str, **declared: Any):
    return DATASETS.register(name, **declared)


def create_tracker(name: str, **kwargs: Any):
    return TRACKERS.create(name, **kwargs)


def create_enhancer(name: str, **kwargs: Any):
    return ENHANCERS.create(name, **kwargs)


def create_dataset(name: str, **kwargs: Any):
    return DATASETS.create(name, **kwargs)


def registry_of(kind: str) -> Registry:
    """The registry of ``kind``: "tracker", "enhancer" or "dataset"."""
    return {"tracker": TRACKERS, "enhancer": ENHANCERS, "dataset": DATASETS}[kind]


def accepts_parameter(kind: str, name: str, param: str, unreadable: bool) -> bool:
    """Whether plug-in ``name`` of ``kind`` ("tracker", "enhancer" or "dataset") takes keyword
    ``param``; ``unreadable`` when its factory's signature cannot be read (a builtin): the caller
    says whether to pass the parameter and let the factory decide, or to leave it out."""
    try:
        return param in inspect.signature(registry_of(kind).get(name).factory).parameters
    except (TypeError, ValueError):
        return unreadable
