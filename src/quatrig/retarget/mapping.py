"""Joint mappings between two skeletons: automatic (through the canonical slots), dicts and TOML files.

A resolved mapping says, for each target joint, which source motion drives it: a :class:`Drive`
``(a, b, w)`` — the world rotation change of source joint ``a`` slerped towards that of ``b`` by ``w``
(``a == b``, ``w = 0`` for a plain one-to-one map; ``w`` between 0 and 1 where a spine or neck chain of
one length is distributed over a chain of another length).

Mapping files are TOML::

    # quatrig retarget mapping: target joint = source joint
    auto = true              # start from the automatic mapping (default); false: only what is below
    [map]
    LeftUpperArm = "LeftArm"
    Chest = "Spine1"
    LeftToe = ""             # "" (or false): leave unmapped, keep the target's rest

Errors name the key and its line (``map.LeftUpperArm``, line 4), as timeline files do.
"""

from __future__ import annotations

import math
import os
import sys
from dataclasses import dataclass, field

from ..errors import FormatError, QuatrigError
from .slots import CHAIN_SLOTS, SLOTS, NotHumanoid, SlotMap, auto_slots

__all__ = ["Drive", "Mapping", "resolve_mapping", "read_mapping", "loads_mapping", "auto_mapping"]


@dataclass(frozen=True)
class Drive:
    """What drives one target joint: source joints ``a`` and ``b`` (names) blended by ``w`` ∈ [0, 1)."""

    a: str
    b: str
    w: float = 0.0

    @property
    def source(self) -> str:
        """The source joint nearest to the blend (what ``metadata['retarget']['mapping']`` lists)."""
        return self.a if self.w < 0.5 else self.b


@dataclass
class Mapping:
    """A resolved mapping: target joint name → :class:`Drive`, and how it was found.

    Attributes
    ----------
    drives : dict target joint → Drive
    source_slots, target_slots : SlotMap or None
        The slots found by the automatic mapper (None when it was not used or the skeleton is not human).
    origin : dict target joint → str
        'auto', 'file' or 'dict': where each entry came from.
    """

    drives: dict[str, Drive]
    source_slots: SlotMap | None = None
    target_slots: SlotMap | None = None
    origin: dict[str, str] = field(default_factory=dict)

    def names(self) -> dict[str, str]:
        """target joint → source joint (the nearest one for blended chain joints)."""
        return {t: d.source for t, d in self.drives.items()}

    def table(self, target_skeleton=None) -> str:
        """Printable table: slot, target joint ← source joint (blend weights for distributed chains)."""
        slot_of = self.target_slots.slot_of() if self.target_slots else {}
        order = list(target_skeleton.names) if target_skeleton is not None else list(self.drives)
        lines = []
        for t in order:
            d = self.drives.get(t)
            if d is None:
                continue
            src = d.a if d.a == d.b or d.w == 0 else f"{d.a} ↔ {d.b} ({d.w:.2f})"
            how = self.origin.get(t, "")
            lines.append(f"  {slot_of.get(t, ''):16s} {t:28s} ← {src}{'  [' + how + ']' if how != 'auto' else ''}")
        return "\n".join(lines)

    def to_toml(self, target_skeleton=None) -> str:
        """The mapping as a mapping file (``auto = false`` and every entry), to edit and pass back with --map.

        Blended chain joints are written as their nearest source joint (a file maps one joint to one).
        """
        slot_of = self.target_slots.slot_of() if self.target_slots else {}
        order = list(target_skeleton.names) if target_skeleton is not None else list(self.drives)
        lines = ["# quatrig retarget mapping: target joint = \"source joint\" (\"\" leaves a joint at its rest)",
                 "auto = false", "", "[map]"]  # fmt: skip
        for t in order:
            d = self.drives.get(t)
            if d is None:
                continue
            note = f"  # {slot_of[t]}" if t in slot_of else ""
            if d.w:
                note += f" (blend {d.a} ↔ {d.b} {d.w:.2f} in the automatic mapping)"
            lines.append(f"{_toml_key(t)} = {_toml_str(d.source)}{note}")
        return "\n".join(lines) + "\n"

    def summary(self) -> str:
        """One line: which slots were matched, which target slots stay unmapped."""
        if self.target_slots is None:
            return f"{len(self.drives)} joints mapped"
        found_s = set(self.source_slots.found()) if self.source_slots else set()
        found_t = self.target_slots.found()
        both = [s for s in found_t if s in found_s]
        missing = [s for s in found_t if s not in found_s]
        text = f"{len(both)} of {len(found_t)} target slots matched"
        if self.source_slots is not None:
            text += f" ({self.source_slots.scheme} → {self.target_slots.scheme})"
        if missing:
            text += f"; not in the source: {', '.join(missing)} (they keep their rest)"
        return text


def _toml_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _toml_key(text: str) -> str:
    import re

    return text if re.fullmatch(r"[A-Za-z0-9_-]+", text) else _toml_str(text)


def _chain_drives(src_chain, src_parent, tgt_chain) -> list[Drive]:
    """Distribute a source chain of n joints over a target chain of m joints.

    Target joint k takes the source position u = (k + 1)·n/m − 1 along the chain (−1 is the chain's parent):
    m = n maps one to one; m < n collapses (each target joint takes the top of its group, so the rotation of
    the joints below is carried in its world rotation); m > n slerps between neighbours.
    """
    n, m = len(src_chain), len(tgt_chain)
    out = []
    for k in range(m):
        if n == 0:
            out.append(Drive(src_parent, src_parent, 0.0))
            continue
        u = (k + 1) * n / m - 1.0
        lo = math.floor(u + 1e-12)
        w = u - lo
        if w < 1e-9:
            w = 0.0
        a = src_chain[lo] if lo >= 0 else src_parent
        b = src_chain[min(lo + 1, n - 1)] if w > 0 else a
        out.append(Drive(a, b, float(w)))
    return out


def auto_mapping(source, target, *, source_name: str = "source", target_name: str = "target") -> Mapping:
    """Map two humanoid skeletons through their canonical slots (see :func:`~quatrig.retarget.slots.auto_slots`).

    Raises
    ------
    NotHumanoid
        When either skeleton is not a human figure (then give a mapping).
    """
    ss = auto_slots(source, name=source_name)
    ts = auto_slots(target, name=target_name)
    drives: dict[str, Drive] = {}
    for slot in SLOTS:
        if slot in CHAIN_SLOTS:
            continue
        t, s = ts.joint(slot), ss.joint(slot)
        if t and s:
            drives[t] = Drive(s, s)
    for chain, parent_slots in (("spine", ("hips",)), ("neck", ("spine", "hips"))):
        tc = ts.slots.get(chain, ())
        sc = ss.slots.get(chain, ())
        sp = next((ss.joint(p) for p in parent_slots if ss.joint(p)), None)
        if not tc or sp is None:
            continue
        for t, d in zip(tc, _chain_drives(list(sc), sp, list(tc)), strict=True):
            drives[t] = d
    return Mapping(drives, ss, ts, {t: "auto" for t in drives})


def _check_names(pairs, source, target, where=None) -> None:
    for t, s in pairs:
        for name, sk, role in ((t, target, "target"), (s, source, "source")):
            if name is None:
                continue
            if name not in sk.names:
                import difflib

                close = difflib.get_close_matches(name, sk.names, n=4, cutoff=0.6)
                hint = f" (similar: {', '.join(close)})" if close else ""
                msg = f"no joint {name!r} in the {role} skeleton{hint}"
                if where is not None:
                    raise where(t, msg)
                raise QuatrigError(f"mapping {t!r} → {s!r}: {msg}")


def resolve_mapping(source, target, mapping="auto", *, source_name="source", target_name="target",
                    verbose: bool = False) -> Mapping:  # fmt: skip
    """Turn what the user gave into a :class:`Mapping`.

    Parameters
    ----------
    source, target : Skeleton
    mapping : 'auto', 'names', dict, Mapping, or a path to a TOML mapping file
        'auto': through the canonical slots (both must be human figures; if either is not, joints of
        equal names are mapped when there are any, else :class:`NotHumanoid` is raised);
        'names': joints of equal names; dict: target joint → source joint (None or '' unmaps), nothing
        else — or ``{'auto': True, 'map': {...}}``, as a file; a file: see the module docstring
        (``auto = true`` merges its ``[map]`` over the automatic one).
    verbose : bool
        Print the one-line summary of what the automatic mapper matched (stderr).
    """
    if isinstance(mapping, Mapping):
        return mapping
    if isinstance(mapping, str) and mapping in ("auto", "names"):
        if mapping == "auto":
            try:
                m = auto_mapping(source, target, source_name=source_name, target_name=target_name)
            except NotHumanoid as exc:
                m = _by_names(source, target)
                if not m.drives:
                    raise
                if verbose:
                    print(f"retarget: {exc.reason}: mapped {len(m.drives)} joints of equal names", file=sys.stderr)
                return m
            if verbose:
                print(f"retarget: {m.summary()}", file=sys.stderr)
            return m
        return _by_names(source, target)
    if isinstance(mapping, dict) and "map" in mapping and isinstance(mapping["map"], dict):

        def err(keys, msg):
            return QuatrigError(f"mapping {'.'.join(str(k) for k in keys)}: {msg}")

        return _from_data(mapping, source, target, err, "dict", source_name=source_name, target_name=target_name,
                          verbose=verbose)  # fmt: skip
    if isinstance(mapping, dict):
        pairs = [(str(t), (None if s in (None, "", False) else str(s))) for t, s in mapping.items()]
        _check_names(pairs, source, target)
        drives = {t: Drive(s, s) for t, s in pairs if s is not None}
        return Mapping(drives, None, None, {t: "dict" for t in drives})
    if isinstance(mapping, (str, os.PathLike)):
        return read_mapping(mapping, source, target, source_name=source_name, target_name=target_name,
                            verbose=verbose)  # fmt: skip
    raise QuatrigError(f"mapping must be 'auto', 'names', a dict or a TOML file path, got {type(mapping).__name__}")


def _by_names(source, target) -> Mapping:
    common = [n for n in target.names if n in source._index and not target.end_sites[target.index(n)]]
    drives = {n: Drive(n, n) for n in common}
    return Mapping(drives, None, None, {n: "names" for n in drives})


def read_mapping(path, source, target, **kw) -> Mapping:
    """Read a TOML mapping file (see the module docstring) against two skeletons."""
    p = os.fspath(path)
    if not os.path.exists(p):
        raise QuatrigError(f"{p}: no such mapping file")
    if os.path.getsize(p) > 1 << 20:
        raise FormatError(f"expected a small mapping file (≤ 1 MiB), found {os.path.getsize(p)} bytes", p)
    with open(p, "rb") as f:
        raw = f.read()
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise FormatError(f"expected UTF-8 text, found byte 0x{raw[e.start]:02x}", p,
                          line=raw[: e.start].count(b"\n") + 1) from None  # fmt: skip
    return loads_mapping(text, source, target, path=p, **kw)


def loads_mapping(text: str, source, target, *, path: str = "<string>", source_name="source",
                  target_name="target", verbose: bool = False) -> Mapping:  # fmt: skip
    """Parse mapping-file text (TOML) into a :class:`Mapping` (see :func:`read_mapping`)."""
    from ..io.timeline import _lookup, toml_key_lines

    try:
        import tomllib as toml
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10
        import tomli as toml  # type: ignore[no-redef]
    try:
        data = toml.loads(text)
    except toml.TOMLDecodeError as e:
        import re

        found = re.search(r"\(at line (\d+), column (\d+)\)", str(e))
        line = getattr(e, "lineno", None) or (int(found.group(1)) if found else None)
        col = getattr(e, "colno", None) or (int(found.group(2)) if found else None)
        msg = re.sub(r"\s*\(at line \d+, column \d+\)", "", getattr(e, "msg", str(e)))
        raise FormatError(f"TOML syntax: {msg}", path, line=line, column=col) from None
    lines = toml_key_lines(text)

    def err(keys, msg):
        name = ".".join(str(k) for k in keys)
        return FormatError(f"{name}: {msg}", path, line=_lookup(lines, tuple(keys)))

    return _from_data(data, source, target, err, "file", source_name=source_name, target_name=target_name,
                      verbose=verbose)  # fmt: skip


def _from_data(data, source, target, err, origin_name, *, source_name, target_name, verbose) -> Mapping:
    """Mapping from {'auto': bool, 'map': {target: source}} (a parsed file, or a dict given in Python)."""
    unknown = [k for k in data if k not in ("auto", "map")]
    if unknown:
        raise err((unknown[0],), "unknown key; a mapping file has 'auto' (true/false) and a [map] table")
    auto = data.get("auto", True)
    if not isinstance(auto, bool):
        raise err(("auto",), f"expected true or false, found {auto!r}")
    table = data.get("map", {})
    if not isinstance(table, dict):
        raise err(("map",), 'expected a table [map] of target joint = "source joint"')
    pairs = []
    for t, s in table.items():
        if s is False or s == "":
            pairs.append((t, None))
        elif isinstance(s, str):
            pairs.append((t, s))
        else:
            raise err(("map", t), f'expected a source joint name (a string, or "" to unmap), found {s!r}')

    def where(t, msg):
        return err(("map", t), msg)

    _check_names(pairs, source, target, where)
    if auto:
        m = resolve_mapping(source, target, "auto", source_name=source_name, target_name=target_name,
                            verbose=verbose)  # fmt: skip
        drives, origin = dict(m.drives), dict(m.origin)
    else:
        m = Mapping({}, None, None)
        drives, origin = {}, {}
    for t, s in pairs:
        if s is None:
            drives.pop(t, None)
            origin.pop(t, None)
        else:
            drives[t] = Drive(s, s)
            origin[t] = origin_name
    return Mapping(drives, m.source_slots, m.target_slots, origin)
