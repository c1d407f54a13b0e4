"""The FMU's ``modelDescription.xml`` (FMI 2.0 and 3.0) and the FMI 3 build description.

Typed data in (:class:`~reducedmech.fmu.variables.Layout`), deterministic XML out:
ElementTree escapes every attribute (a spec's description or a name is never pasted in
as text), attributes keep the order they are set in, and no date is written.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass

__all__ = ["Description", "model_description", "build_description", "LOG_CATEGORIES"]

#: The logger's categories: a generated function's failure (with fmiError or fmiDiscard)
#: and the dead-centre and branch events.
LOG_CATEGORIES = (("logStatusError", "a call failed (fmiError)"),
                  ("logStatusDiscard", "a generated function refused the state (fmiDiscard)"),
                  ("logEvents", "dead-centre and assembly-branch events"))


@dataclass(frozen=True)
class Description:
    """What the XML says besides the variables. ``token``: the FMI 2 guid / FMI 3
    instantiation token; ``sources``: the C files of ``sources/`` (compiled ones);
    ``stop_time``, ``tolerance``: the default experiment."""

    model_name: str
    identifier: str
    description: str
    tool: str
    token: str
    sources: tuple
    stop_time: float
    tolerance: float


def _xml_text(text):
    """``text`` with the characters XML 1.0 cannot hold (control characters, even as
    references) replaced by U+FFFD; ElementTree escapes the rest."""
    if text is None:
        return None
    return "".join(ch if ch in "\t\n\r" or 0x20 <= ord(ch) < 0xD800 or 0xE000 <= ord(ch) < 0xFFFE
                   or ord(ch) >= 0x10000 else "\ufffd" for ch in str(text))


def _num(value) -> str:
    return repr(float(value))


def _root(tag, attrs) -> ET.Element:
    return ET.Element(tag, {k: _xml_text(v) for k, v in attrs.items() if v is not None})


def _text(root) -> str:
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _common_head(root, desc):
    cats = ET.SubElement(root, "LogCategories")
    for name, text in LOG_CATEGORIES:
        ET.SubElement(cats, "Category", {"name": name, "description": text})
    ET.SubElement(root, "DefaultExperiment", {"startTime": "0.0", "stopTime": _num(desc.stop_time),
                                              "tolerance": _num(desc.tolerance)})


def _var_attrs(v) -> dict:
    a = {"name": _xml_text(v.name), "valueReference": str(v.vr), "description": _xml_text(v.description) or None,
         "causality": v.causality, "variability": v.variability, "initial": v.initial}
    return {k: val for k, val in a.items() if val is not None}


def _fmi2(layout, desc) -> ET.Element:
    n_ind = 1 if layout.has_indicator else 0
    root = _root("fmiModelDescription", {
        "fmiVersion": "2.0", "modelName": desc.model_name, "guid": desc.token, "description": desc.description or None,
        "generationTool": desc.tool, "variableNamingConvention": "flat", "numberOfEventIndicators": str(n_ind)})
    for kind, extra in (("ModelExchange", {}), ("CoSimulation", {"canHandleVariableCommunicationStepSize": "true"})):
        el = ET.SubElement(root, kind, {"modelIdentifier": desc.identifier, **extra,
                                        "canNotUseMemoryManagementFunctions": "true"})
        files = ET.SubElement(el, "SourceFiles")
        for f in desc.sources:
            ET.SubElement(files, "File", {"name": f})
    _common_head(root, desc)
    mv = ET.SubElement(root, "ModelVariables")
    for v in layout.variables:
        sv = ET.SubElement(mv, "ScalarVariable", _var_attrs(v))
        real = {}
        if v.derivative is not None:
            real["derivative"] = str(v.derivative + 1)  # the state's 1-based index; index = vr + 1
        if v.start is not None:
            real["start"] = _num(v.start)
        ET.SubElement(sv, "Real", real)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in layout.variables if v.causality == "output"]
    derivs = [v for v in layout.variables if v.derivative is not None]
    for tag, group in (("Outputs", outputs), ("Derivatives", derivs),
                       ("InitialUnknowns", sorted(outputs + derivs, key=lambda v: v.vr))):
        el = ET.SubElement(ms, tag)
        for v in group:
            ET.SubElement(el, "Unknown", {"index": str(v.vr + 1)})
    return root


def _fmi3(layout, desc) -> ET.Element:
    root = _root("fmiModelDescription", {
        "fmiVersion": "3.0", "modelName": desc.model_name, "instantiationToken": desc.token,
        "description": desc.description or None, "generationTool": desc.tool, "variableNamingConvention": "flat"})
    ET.SubElement(root, "ModelExchange", {"modelIdentifier": desc.identifier, "needsCompletedIntegratorStep": "true"})
    ET.SubElement(root, "CoSimulation", {"modelIdentifier": desc.identifier,
                                         "canHandleVariableCommunicationStepSize": "true"})
    _common_head(root, desc)
    mv = ET.SubElement(root, "ModelVariables")
    for v in layout.variables:
        a = _var_attrs(v)
        if v.start is not None:
            a["start"] = _num(v.start)
        if v.derivative is not None:
            a["derivative"] = str(v.derivative)
        ET.SubElement(mv, "Float64", a)
    ms = ET.SubElement(root, "ModelStructure")
    outputs = [v for v in layout.variables if v.causality == "output"]
    derivs = [v for v in layout.variables if v.derivative is not None]
    for tag, group in (("Output", outputs), ("ContinuousStateDerivative", derivs),
                       ("InitialUnknown", sorted(outputs + derivs, key=lambda v: v.vr)),
                       ("EventIndicator", [v for v in layout.variables if v.name == "dead_centre_margin"])):
        for v in group:
            ET.SubElement(ms, tag, {"valueReference": str(v.vr)})
    return root


def model_description(layout, desc: Description, version: int) -> str:
    """``modelDescription.xml`` of FMI ``version`` (2 or 3) as text."""
    return _text(_fmi2(layout, desc) if version == 2 else _fmi3(layout, desc))


def build_description(desc: Description) -> str:
    """``sources/buildDescription.xml`` of an FMI 3 FMU: one C99 file set."""
    root = ET.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    conf = ET.SubElement(root, "BuildConfiguration", {"modelIdentifier": desc.identifier})
    files = ET.SubElement(conf, "SourceFileSet", {"language": "C99"})
    for f in desc.sources:
        ET.SubElement(files, "SourceFile", {"name": f})
    return _text(root)
