"""Designs and plant files outside Python: a MATLAB/Octave ``.mat`` file and the plant file's JSON Schema.

:func:`write_mat` writes a design as a MATLAB 5 ``.mat`` file (``scipy.io.savemat``) that holds
the bundle's document (:func:`cpsdesign.bundle.io.to_document`) as structs, one top-level variable
per section (``plant``, ``gains``, ``detectors``, ``stealthy``, ``modes``, ``traditional``,
``plant_file``) and ``cpsdesign`` (the file's ``format``, the ``bundle_format``, the
``generator`` and the plant file's ``mode_names``). Every system is a struct with ``A, B, C,
D, Ts`` and the cell arrays ``InputName`` and ``OutputName`` (python-control's labels,
``r_y[0]``, ...), so that ``ss(s.A, s.B, s.C, s.D, s.Ts, 'InputName', s.InputName, 'OutputName',
s.OutputName)`` rebuilds it in MATLAB or Octave; each mode also carries its two objective
systems (``objective_theta_a``, ``objective_r_y``) and ``traditional`` its ``objective``; a plant
sampled from a continuous-time source has it as ``plant.continuous``, a system struct with ``Ts = 0``.
Numbers (thresholds, levels gamma, counts) are double scalars, matrices double arrays, lists of
text cell arrays. Field names are valid MATLAB identifiers (:func:`matlab_identifier`): the
modes keep their plant-file order in ``modes``, and ``cpsdesign.mode_names`` gives each one's
plant-file name. The layout is documented in ``docs/matlab.md``.

:func:`plant_json_schema` is the JSON Schema of the plant file: pydantic's
``model_json_schema`` of :class:`cpsdesign.plantfile.schema.PlantDocument` (structure only, like the schema
itself; the checks of meaning are :mod:`cpsdesign.plantfile.read`'s).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

from .. import __version__
from . import outpath

__all__ = ["JSON_SCHEMA_DIALECT", "MAT_FORMAT", "MATLAB_KEYWORDS", "MATLAB_NAME_MAX", "mat_document",
           "matlab_identifier", "plant_json_schema", "write_mat"]

#: The ``format`` of the ``.mat`` files written here (``cpsdesign.format`` in the file).
MAT_FORMAT = "cpsdesign-mat/1"
#: Longest MATLAB identifier (``namelengthmax``).
MATLAB_NAME_MAX = 63
#: MATLAB's reserved words (``iskeyword``): not valid as field names.
MATLAB_KEYWORDS = frozenset({
    "break", "case", "catch", "classdef", "continue", "else", "elseif", "end", "for", "function",
    "global", "if", "otherwise", "parfor", "persistent", "return", "spmd", "switch", "try", "while"})
#: The JSON Schema dialect of :func:`plant_json_schema`: draft-07, which the YAML language server of
#: editors validates (pydantic's schema uses no later keyword; it is equally valid under 2020-12).
JSON_SCHEMA_DIALECT = "http://json-schema.org/draft-07/schema#"

#: Signal names of the stored systems whose python-control objects carry none of their own:
#: (section holding the system, its key) -> (input, output) base names; ``"u;y"`` is ``[u; y]``.
_SIGNALS = {
    ("", "plant"): ("u", "y"),
    ("plant", "continuous"): ("u", "y"),
    ("attack", "R"): ("r_yu", "r_bar"),
    ("attack", "post_filter"): ("r_yu", "r_bar"),
    ("stealthy_additive", "Q_Psi"): ("v", "r_PDD"),
    ("stealthy_additive", "Gamma"): ("r_y", "r_PDD"),
    ("stealthy_additive", "post_filter"): ("r_PDD", "r_bar_PDD"),
    ("stealthy", "Psi"): ("u;y", "r_yu"),
}
_SYSTEM_KEYS = frozenset({"A", "B", "C", "D", "dt"})


# ---------------------------------------------------------------------------------------
# JSON Schema


def plant_json_schema() -> dict[str, Any]:
    """The JSON Schema of the plant file, for editors and other validators.

    It is pydantic's ``model_json_schema`` of :class:`cpsdesign.plantfile.schema.PlantDocument`: the
    structure of the plant file (keys, numbers, the forms of an LTI parameter), not the checks of
    meaning (dimensions, definiteness, stability) that :func:`cpsdesign.load_plant` adds. It is
    declared as draft-07 (:data:`JSON_SCHEMA_DIALECT`), with its definitions under
    ``definitions``, and means the same under draft 2020-12. A mapping with constrained keys (the
    mode names) admits no other key, as in the plant file.

    Returns
    -------
    dict
        The schema, with ``$schema`` and a ``title``; ``json.dumps`` writes it.
    """
    from pydantic.json_schema import GenerateJsonSchema
    from pydantic_core import core_schema

    from ..plantfile.schema import PLANT_TAGS, PlantDocument

    class Generator(GenerateJsonSchema):
        def dict_schema(self, schema):
            # pydantic writes a mapping with constrained keys (the mode names) as patternProperties
            # alone, which lets any other key through; the plant file does not.
            out = super().dict_schema(schema)
            if "patternProperties" in out:
                out.setdefault("additionalProperties", False)
            return out

        def tagged_union_schema(self, schema):
            # The alternative tagged "synthesize_word" is the word 'synthesize', which the model turns
            # into {synthesize: {}} before validating: its JSON Schema is the word (pydantic would
            # give the object form a second time).
            if set(schema["choices"]) == set(PLANT_TAGS):
                # The plant's two forms: a plant with the key 'continuous' is continuous-time. As
                # if/then/else, a validator reports errors inside the form (anyOf would report 'plant').
                continuous, discrete = (self.generate_inner(schema["choices"][t]) for t in PLANT_TAGS[::-1])
                return {"if": {"type": "object", "required": ["continuous"]}, "then": continuous, "else": discrete}
            if "synthesize_word" in schema["choices"]:
                word = core_schema.literal_schema(["synthesize"])
                schema = {**schema, "choices": {**schema["choices"], "synthesize_word": word}}
            return super().tagged_union_schema(schema)

    body = PlantDocument.model_json_schema(schema_generator=Generator, ref_template="#/definitions/{model}")
    body["definitions"] = body.pop("$defs", {})
    head = {"$schema": JSON_SCHEMA_DIALECT, "title": "cpsdesign plant file",
            "description": "A cpsdesign plant file (docs/plant-file.md); generated by "
                           f"'cpsdesign schema' (cpsdesign {__version__})."}
    return {**head, **{k: v for k, v in body.items() if k not in head}}


# ---------------------------------------------------------------------------------------
# MATLAB names


def matlab_identifier(name: str, taken: set[str] | frozenset[str] = frozenset()) -> str:
    """A valid MATLAB identifier for ``name`` that is not in ``taken``.

    Each run of characters other than letters and digits that holds one other than ``_`` becomes
    one ``_``, and leading or
    trailing ``_`` are dropped (``'|K|_normalized'`` -> ``'K_normalized'``, ``'fast-mode'`` ->
    ``'fast_mode'``); a name that does not then start with a letter gets the prefix ``x``, a
    reserved word the suffix ``_``; at most :data:`MATLAB_NAME_MAX` characters; a name already
    in ``taken`` gets the suffix ``_2``, ``_3``, ...

    Parameters
    ----------
    name : str
    taken : set of str
        Identifiers already used in the same struct.

    Returns
    -------
    str
    """
    base = re.sub(r"[^A-Za-z0-9]*[^A-Za-z0-9_][^A-Za-z0-9]*", "_", name).strip("_")
    if not base or not ("a" <= base[0].lower() <= "z"):
        base = "x" + base
    if base in MATLAB_KEYWORDS:
        base += "_"
    base = base[:MATLAB_NAME_MAX]
    out, k = base, 1
    while out in taken:
        k += 1
        suffix = f"_{k}"
        out = base[:MATLAB_NAME_MAX - len(suffix)] + suffix
    return out


# ---------------------------------------------------------------------------------------
# Design -> MATLAB document


def _labels(spec: str | list[str], n: int, sizes: dict[str, int]) -> list[str]:
    """Signal names: a list as given, ``"u;y"`` as ``[u; y]``, a base name ``b`` as ``b[0], ..., b[n-1]``."""
    if not isinstance(spec, str):
        return list(spec)
    if spec == "u;y":
        return [f"u[{i}]" for i in range(sizes["u"])] + [f"y[{i}]" for i in range(sizes["y"])]
    return [f"{spec}[{i}]" for i in range(n)]


def _cell(items: list[Any]):
    """A column cell array (savemat writes an object array as one)."""
    import numpy as np

    cell = np.empty((len(items), 1), dtype=object)
    for i, item in enumerate(items):
        cell[i, 0] = item
    return cell


def _table(rows: list[list[Any]]):
    """A 2-D cell array of rows of equal length."""
    import numpy as np

    cell = np.empty((len(rows), len(rows[0])), dtype=object)
    for i, row in enumerate(rows):
        for j, item in enumerate(row):
            cell[i, j] = item
    return cell


def _is_numbers(value: list) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)


def _is_matrix(value: list) -> bool:
    return bool(value) and all(isinstance(r, list) and r and _is_numbers(r) for r in value) \
        and len({len(r) for r in value}) == 1


class _Converter:
    """Converts the bundle document to savemat's types, naming each system's signals by where it is
    stored: ``names[(section, key)]`` (python-control's default ``u[i]``, ``y[i]`` elsewhere)."""

    def __init__(self, names: dict[tuple[str, str], tuple[Any, Any]], sizes: dict[str, int]):
        self.names, self.sizes = names, sizes

    def __call__(self, value: Any, parent: str = "", key: str = "") -> Any:
        import numpy as np

        if isinstance(value, dict):
            if _SYSTEM_KEYS <= set(value):
                return self.system(value, parent, key)
            out: dict[str, Any] = {}
            for k, v in value.items():
                if v is not None:
                    out[matlab_identifier(str(k), set(out))] = self(v, key, str(k))
            return out
        if isinstance(value, bool) or isinstance(value, str):
            return value
        if isinstance(value, (int, float)):
            return float(value)
        if isinstance(value, list):
            if _is_matrix(value):
                return np.asarray(value, dtype=float)
            if value and _is_numbers(value):
                return np.asarray(value, dtype=float).reshape(1, -1)
            if value and all(isinstance(r, list) for r in value) and len({len(r) for r in value}) == 1:
                return _table([[self(v) for v in r] for r in value])  # rows of mixed items
            return _cell([self(v) for v in value])
        raise TypeError(f"{parent}.{key}: cannot store a {type(value).__name__} in a .mat file")

    def system(self, doc: dict[str, Any], parent: str, key: str) -> dict[str, Any]:
        """The struct of a stored system ``{A, B, C, D, dt, ...}``: ``A, B, C, D, Ts, InputName,
        OutputName`` and the record's other keys."""
        import numpy as np

        D = np.asarray(doc["D"], dtype=float).reshape(len(doc["D"]), -1)
        p, m = D.shape
        n = len(doc["A"])
        inputs, outputs = self.names.get((parent, key), ("u", "y"))
        out: dict[str, Any] = {
            "A": np.asarray(doc["A"], dtype=float).reshape(n, n), "B": np.asarray(doc["B"], dtype=float).reshape(n, m),
            "C": np.asarray(doc["C"], dtype=float).reshape(p, n), "D": D, "Ts": float(doc["dt"]),
            "InputName": _cell(_labels(inputs, m, self.sizes)), "OutputName": _cell(_labels(outputs, p, self.sizes))}
        for k, v in doc.items():
            if k not in _SYSTEM_KEYS and v is not None:
                out[matlab_identifier(k, set(out))] = self(v, key, k)
        return out


def _signal_names(d) -> dict[tuple[str, str], tuple[Any, Any]]:
    """(section, key) -> (input names, output names) of the stored systems: :data:`_SIGNALS`, and the
    labels of the design's own named systems (the same in every mode)."""
    names: dict[tuple[str, str], tuple[Any, Any]] = dict(_SIGNALS)
    systems = {("traditional", "Q"): d.traditional.Q, ("traditional", "objective"): d.traditional.objective}
    for m in d.modes.values():
        for key in ("Q_r1", "Q_r2", "Q_uMC", "objective_theta_a", "objective_r_y"):
            if systems.get(("mode", key)) is None:
                systems[("mode", key)] = getattr(m, key)
    for where, system in systems.items():
        if system is not None:
            names[where] = (list(system.input_labels), list(system.output_labels))
    return names


def mat_document(d) -> dict[str, Any]:
    """The variables of the ``.mat`` file of design ``d`` (see the module docstring).

    Parameters
    ----------
    d : cpsdesign.synthesis.pipeline.Design

    Returns
    -------
    dict
        Top-level variable name -> value, as ``scipy.io.savemat`` takes them (structs as dicts,
        matrices as float arrays, cell arrays as object arrays).
    """
    from ..lti.systems import ss_to_dict
    from . import io as bundle

    doc = bundle.to_document(d)
    if doc["plant"].get("continuous") is not None:
        doc["plant"]["continuous"]["dt"] = 0.0  # MATLAB's Ts = 0: the continuous-time source
    for name, m in d.modes.items():
        for key in ("objective_theta_a", "objective_r_y"):
            if getattr(m, key) is not None:
                doc["modes"][name][key] = ss_to_dict(getattr(m, key))
    if d.traditional.objective is not None:
        doc["traditional"]["objective"] = ss_to_dict(d.traditional.objective)
    convert = _Converter(_signal_names(d), {"u": d.plant.n_u, "y": d.plant.n_y})
    fields: set[str] = set()
    modes: dict[str, Any] = {}
    for name, m in doc["modes"].items():
        field = matlab_identifier(name, fields)
        fields.add(field)
        modes[field] = convert(m, "modes", "mode")
    out: dict[str, Any] = {
        "cpsdesign": {"format": MAT_FORMAT, "bundle_format": doc["format"], "generator": doc["generator"],
                      "mode_names": _cell(list(doc["modes"]))},
        "modes": modes,
    }
    for section in ("plant_file", "plant", "gains", "detectors", "stealthy", "traditional", "moving_target"):
        if doc.get(section) is not None:
            out[section] = convert(doc[section], "", section)
    return out


# ---------------------------------------------------------------------------------------
# Files


def write_mat(d, path: str | Path, *, force: bool = False) -> list[str]:
    """Write design ``d`` as a MATLAB/Octave ``.mat`` file (MATLAB 5 format), atomically.

    Parameters
    ----------
    d : cpsdesign.synthesis.pipeline.Design
    path : path
        The file to write (``.mat`` is not appended).
    force : bool
        Replace an existing file.

    Returns
    -------
    list of str
        The top-level variables written, in the file's order.

    Raises
    ------
    OutputExistsError
        If ``path`` exists and ``force`` is false.
    InputError
        If ``path`` is a directory.
    OutputError
        If ``path`` cannot be written (the operating system's reason).

    Examples
    --------
    In MATLAB or Octave (with its control package), after ``write_mat(d, "design.mat")``::

        s = load('design.mat');
        q = s.modes.nominal.Q_uMC;
        Q = ss(q.A, q.B, q.C, q.D, q.Ts, 'InputName', q.InputName, 'OutputName', q.OutputName);
    """
    from scipy.io import savemat

    variables = mat_document(d)
    outpath.replace_file(path, lambda tmp: savemat(tmp, variables, long_field_names=True, do_compression=True,
                                                 oned_as="row"), force=force)
    return list(variables)
