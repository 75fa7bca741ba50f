"""Open-PSA Model Exchange Format (MEF) XML: import of fault trees, and export of ours.

Read: ``define-fault-tree`` (also nested ``define-component``) and ``model-data`` holding
``define-gate`` (formulas ``and|or|not|atleast|xor|nand|nor``, nested formulas and ``constant``
allowed), ``define-basic-event`` (``float``, ``exponential`` of (lambda, time) with time a
``float`` or ``system-mission-time``, ``parameter`` references), ``define-house-event``
(``constant``) and ``define-parameter``. Anything else in a formula or expression is refused
with its file and line rather than misread. Several files form one model.

Write: :func:`write_mef` exports a :class:`FaultTree` (exponential events use the system
mission time, set by the reader's tool; lambda is per hour).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

from fault_catalog.atomic import atomic_text
from fault_catalog.errors import InputError
from fault_catalog.textfile import read_text
from fault_catalog.tree import BasicEvent, FaultTree, Gate, Origin, build_tree

_FORMULAS = {
    "and": "AND",
    "or": "OR",
    "not": "NOT",
    "atleast": "ATLEAST",
    "xor": "XOR",
    "nand": "NAND",
    "nor": "NOR",
}
_REFS = ("gate", "basic-event", "house-event", "event")
_MISSION = ("system-mission-time", "mission-time")
_SKIP = ("label", "attributes")


class _Doc:
    """An XML file parsed with expat so that every element keeps its line number."""

    def __init__(self, path: str | Path):
        self.file = str(path)
        self.lines: dict[ET.Element, int] = {}
        builder = ET.TreeBuilder()
        parser = expat.ParserCreate()

        def start(tag, attrs):
            self.lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

        parser.StartElementHandler = start
        parser.EndElementHandler = builder.end
        text = read_text(path)
        try:
            parser.Parse(text, True)  # str: expat reads it as the UTF-8 it was decoded from
        except expat.ExpatError as err:
            raise InputError(
                self.file, err.lineno, "", f"malformed XML: {expat.ErrorString(err.code)}"
            ) from None
        self.root = builder.close()

    def error(self, el: ET.Element, column: str, message: str) -> InputError:
        return InputError(self.file, self.lines.get(el, 0), column or el.tag, message)

    def origin(self, el: ET.Element) -> Origin:
        return Origin(self.file, self.lines.get(el, 0), el.tag)

    def name(self, el: ET.Element) -> str:
        name = (el.get("name") or "").strip()
        if not name:
            raise self.error(el, "name", f"<{el.tag}> needs a name attribute")
        return name


def _children(el: ET.Element) -> list[ET.Element]:
    return [c for c in el if c.tag not in _SKIP]


class _Reader:
    """Collects the definitions of one or more MEF files."""

    def __init__(self):
        self.gates: list[Gate] = []
        self.events: list[tuple[_Doc, ET.Element]] = []
        self.house: dict[str, tuple[bool, Origin]] = {}
        self.params: dict[str, tuple[_Doc, ET.Element]] = {}
        self.constants: dict[bool, str] = {}

    def read(self, doc: _Doc) -> None:
        if doc.root.tag != "opsa-mef":
            raise doc.error(doc.root, "", f"root element is <{doc.root.tag}>, expected <opsa-mef>")
        self._container(doc, doc.root)

    def _container(self, doc: _Doc, el: ET.Element) -> None:
        for c in _children(el):
            if c.tag in ("define-fault-tree", "define-component", "model-data"):
                self._container(doc, c)
            elif c.tag == "define-gate":
                self._define_gate(doc, c)
            elif c.tag == "define-basic-event":
                self.events.append((doc, c))
            elif c.tag == "define-house-event":
                self._define_house(doc, c)
            elif c.tag == "define-parameter":
                self.params[doc.name(c)] = (doc, c)
            elif c.tag.startswith("define-"):
                raise doc.error(c, "", f"<{c.tag}> is not supported (fault trees only)")

    def _define_gate(self, doc: _Doc, el: ET.Element) -> None:
        name = doc.name(el)
        body = _children(el)
        if len(body) != 1:
            raise doc.error(el, "", f"gate {name!r} needs exactly one formula, has {len(body)}")
        self._formula(doc, body[0], name)

    def _formula(self, doc: _Doc, el: ET.Element, name: str) -> str:
        """Define gate ``name`` from formula ``el`` (nested formulas become gates name.1, ...)."""
        if el.tag in _REFS or el.tag == "constant":
            inputs, kind, k = (self._argument(doc, el, name, 0),), "OR", None
        elif el.tag in _FORMULAS:
            kind = _FORMULAS[el.tag]
            inputs = tuple(self._argument(doc, a, name, i) for i, a in enumerate(_children(el), 1))
            k = None
            if kind == "ATLEAST":
                try:
                    k = int(el.get("min", ""))
                except ValueError:
                    raise doc.error(
                        el, "min", f"gate {name!r}: <atleast> needs an integer min"
                    ) from None
        else:
            raise doc.error(
                el,
                "",
                f"gate {name!r}: formula <{el.tag}> is not supported ({', '.join(_FORMULAS)})",
            )
        self.gates.append(Gate(name, kind, inputs, k, "", doc.origin(el)))
        return name

    def _argument(self, doc: _Doc, el: ET.Element, parent: str, i: int) -> str:
        if el.tag in _REFS:
            return doc.name(el)
        if el.tag == "constant":
            return self._constant(doc, el)
        return self._formula(doc, el, f"{parent}.{i}")

    def _constant(self, doc: _Doc, el: ET.Element) -> str:
        value = _boolean(doc, el)
        if value not in self.constants:
            self.constants[value] = f"__constant_{str(value).lower()}"
            self.house[self.constants[value]] = (value, doc.origin(el))
        return self.constants[value]

    def _define_house(self, doc: _Doc, el: ET.Element) -> None:
        body = _children(el)
        state = False
        if body:
            if body[0].tag != "constant":
                raise doc.error(body[0], "", "a house event's state must be <constant value=...>")
            state = _boolean(doc, body[0])
        self.house[doc.name(el)] = (state, doc.origin(el))

    def basic_event(self, doc: _Doc, el: ET.Element) -> BasicEvent:
        name = doc.name(el)
        body = _children(el)
        if len(body) != 1:
            raise doc.error(el, "", f"basic event {name!r} needs one probability expression")
        expr = self._resolve(doc, body[0])
        origin = doc.origin(el)
        if expr[1].tag == "exponential":
            edoc, ex = expr
            args = _children(ex)
            if len(args) != 2:
                raise edoc.error(ex, "", "<exponential> takes two arguments (lambda, time)")
            lam = self._value(edoc, args[0])
            tdoc, t = self._resolve(edoc, args[1])
            if lam < 0:
                raise edoc.error(args[0], "value", f"failure rate {lam:g} is negative")
            if t.tag in _MISSION:
                return BasicEvent(name, "exponential", lambda_per_h=lam, origin=origin)
            return BasicEvent(
                name, "fixed", probability=-math.expm1(-lam * self._value(tdoc, t)), origin=origin
            )
        p = self._value(*expr)
        if not 0.0 <= p <= 1.0:
            raise expr[0].error(expr[1], "value", f"probability {p:g} of {name!r} is not in [0, 1]")
        return BasicEvent(name, "fixed", probability=p, origin=origin)

    def _resolve(self, doc: _Doc, el: ET.Element, depth: int = 0) -> tuple[_Doc, ET.Element]:
        """Follow parameter references to the defining expression."""
        if el.tag != "parameter":
            return doc, el
        name = doc.name(el)
        if name not in self.params or depth > 100:
            raise doc.error(el, "name", f"parameter {name!r} is not defined (or defined in a loop)")
        pdoc, pel = self.params[name]
        body = _children(pel)
        if len(body) != 1:
            raise pdoc.error(pel, "", f"parameter {name!r} needs one expression")
        return self._resolve(pdoc, body[0], depth + 1)

    def _value(self, doc: _Doc, el: ET.Element) -> float:
        doc, el = self._resolve(doc, el)
        if el.tag in ("float", "int"):
            try:
                return float(el.get("value", ""))
            except ValueError:
                raise doc.error(
                    el, "value", f"<{el.tag}> value {el.get('value')!r} is not a number"
                ) from None
        raise doc.error(
            el, "", f"expression <{el.tag}> is not supported (float, exponential, parameter)"
        )


def _boolean(doc: _Doc, el: ET.Element) -> bool:
    raw = (el.get("value") or "").strip().lower()
    if raw not in ("true", "false"):
        raise doc.error(el, "value", f"{raw!r} is not true or false")
    return raw == "true"


def load_mef(
    paths: list[str | Path], top: str | None = None, mission_time_h: float | None = None
) -> FaultTree:
    """Read one model from one or more MEF files and check it as a fault tree."""
    reader = _Reader()
    for path in paths:
        reader.read(_Doc(path))
    events = [reader.basic_event(doc, el) for doc, el in reader.events]
    return build_tree(reader.gates, events, reader.house, top=top, mission_time_h=mission_time_h)


def _ref(ident: str, tree: FaultTree) -> ET.Element:
    kind = (
        "gate" if ident in tree.gates else "basic-event" if ident in tree.events else "house-event"
    )
    return ET.Element(kind, name=ident)


def to_mef(tree: FaultTree, name: str = "fault-tree") -> ET.Element:
    """The tree as an ``<opsa-mef>`` element."""
    root = ET.Element("opsa-mef")
    ft = ET.SubElement(root, "define-fault-tree", name=name)
    inverse = {v: k for k, v in _FORMULAS.items()}
    for gid, gate in tree.gates.items():
        g = ET.SubElement(ft, "define-gate", name=gid)
        if gate.label:
            ET.SubElement(g, "label").text = gate.label
        f = ET.SubElement(g, inverse[gate.type])
        if gate.type == "ATLEAST":
            f.set("min", str(gate.k))
        f.extend(_ref(i, tree) for i in gate.inputs)
    data = ET.SubElement(root, "model-data")
    for eid, ev in tree.events.items():
        e = ET.SubElement(data, "define-basic-event", name=eid)
        if ev.label:
            ET.SubElement(e, "label").text = ev.label
        if ev.model == "fixed":
            ET.SubElement(e, "float", value=repr(ev.probability))
        else:
            x = ET.SubElement(e, "exponential")
            ET.SubElement(x, "float", value=repr(ev.lambda_per_h))
            ET.SubElement(x, "system-mission-time")
    for hid, state in tree.house.items():
        h = ET.SubElement(data, "define-house-event", name=hid)
        ET.SubElement(h, "constant", value=str(state).lower())
    ET.indent(root)
    return root


def write_mef(tree: FaultTree, path: str | Path, name: str = "fault-tree") -> None:
    """Export the tree to an MEF XML file (atomically)."""
    text = (
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        + ET.tostring(to_mef(tree, name), encoding="unicode")
        + "\n"
    )
    atomic_text(path, text)
