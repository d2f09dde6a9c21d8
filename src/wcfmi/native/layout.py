"""The C layout of a native kernel, generated from the Python FMU's variable table (one source of truth).

``<Name>_layout.h`` declares four structs of doubles, in the order of the Python tables, so that a kernel reads
``p->m``, ``x->v``, ``u->M_L`` and writes ``y->omega_L``, and a struct is also a plain array of doubles for the
wrapper (value reference order) and for ctypes:

- ``wc_<name>_params``: every parameter of the FMU in value-reference order, Integer and Boolean ones as doubles,
  an Enumeration as the index of its item among them, from 0 (``WC_<NAME>_<PARAM>_<ITEM>``; the FMU's item
  values are 1, 2, ...: the wrapper subtracts one); a String parameter (a file path) has no field: native FMUs
  take no files;
- ``wc_<name>_state``: the fields of the Python model's ``State``;
- ``wc_<name>_inputs``, ``wc_<name>_outputs``: the model's inputs and outputs;
- ``WC_<NAME>_OUTPUTS_OF_STATE(y, x)``, when every output is the state field of its name (the model's outputs are
  its state's): the outputs ``y`` copied from the state ``x``, so that such a kernel's ``outputs()`` is one line.
"""

from __future__ import annotations

import importlib.util
import re
import sys
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from wcfmi.errors import NativeBuildError
from wcfmi.fmi.description import Variable
from wcfmi.fmi.slave import ModelSlave


@dataclass(frozen=True)
class Layout:
    """What a kernel's header declares: the C name, and the fields of its four structs."""

    name: str
    """The FMU's model name (``Wheelchair``)."""
    params: tuple[Variable, ...]
    """The parameters that have a field (value-reference order)."""
    choices: Mapping[str, tuple[str, ...]]
    """The items of each Enumeration parameter."""
    state: tuple[str, ...]
    inputs: tuple[Variable, ...]
    outputs: tuple[Variable, ...]

    @property
    def prefix(self) -> str:
        """``wc_<name>`` with the model name in snake case (``wc_caster_estimator``)."""
        return "wc_" + re.sub(r"(?<!^)(?=[A-Z])", "_", self.name).lower()


def layout_of(name: str, table: Sequence[Variable], state: Sequence[str],
              choices: Mapping[str, tuple[str, ...]]) -> Layout:
    """The layout of the FMU ``name`` with variable ``table`` (value-reference order) and model state fields."""
    params = tuple(v for v in table if v.causality == "parameter" and v.type != "String")
    return Layout(name, params, dict(choices), tuple(state),
                  tuple(v for v in table if v.causality == "input"),
                  tuple(v for v in table if v.causality == "output"))


def fmu_class(script: str | Path) -> type[ModelSlave]:
    """The ModelSlave subclass that an FMU script of ``fmus/`` defines, imported from the installed wcfmi."""
    path = Path(script)
    spec = importlib.util.spec_from_file_location(f"wcfmi_native_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise NativeBuildError(f"{path}: not an FMU script")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    found = [c for c in vars(module).values()
             if isinstance(c, type) and issubclass(c, ModelSlave) and c.__module__ == module.__name__]
    if len(found) != 1:
        raise NativeBuildError(f"{path}: expected one ModelSlave subclass, found {[c.__name__ for c in found]}")
    return found[0]


def layout_of_fmu(cls: type[ModelSlave], choices: Mapping[str, tuple[str, ...]] | None = None) -> Layout:
    """The layout of the Python FMU class ``cls``; ``choices`` adds to the items its Enumerations declare."""
    table = cls.variable_table()
    return layout_of(cls.__name__, table, cls.model.State._fields,
                     {**{v.name: v.items for v in table if v.type == "Enumeration"}, **(choices or {})})


def _comment(variable: Variable) -> str:
    unit = f" [{variable.unit}]" if variable.unit else ""
    return f"/* {variable.description}{unit} */".replace("*/ ", "* / ")


def _struct(prefix: str, kind: str, rows: Iterator[tuple[str, str]]) -> list[str]:
    lines = ["typedef struct {"]
    lines += [f"    double {name};{' ' + comment if comment else ''}" for name, comment in rows]
    return [*lines, f"}} {prefix}_{kind};", ""]


def _copies(layout: Layout) -> list[str]:
    """The macro that copies the outputs from the state, if every output is the state field of its name.

    A kernel that computes any output writes them all itself: the motor's quantized ``omega_L`` is not its state's.
    """
    if not layout.outputs or any(v.name not in layout.state for v in layout.outputs):
        return []
    lines = ["/* The outputs: each the state field of its name. */",
             f"#define {layout.prefix.upper()}_OUTPUTS_OF_STATE(y, x) \\", "    do { \\"]
    lines += [f"        (y)->{v.name} = (x)->{v.name}; \\" for v in layout.outputs]
    return [*lines, "    } while (0)", ""]


def header(layout: Layout) -> str:
    """The text of ``<Name>_layout.h``."""
    guard = f"{layout.prefix.upper()}_LAYOUT_H"
    lines = [f"/* The layout of the native {layout.name} FMU's kernel, generated by wcfmi.native.layout from the",
             " * Python FMU's variable table: do not edit. */", f"#ifndef {guard}", f"#define {guard}", ""]
    for name, options in layout.choices.items():
        if any(v.name == name for v in layout.params):
            lines += [f"#define {layout.prefix.upper()}_{name.upper()}_{re.sub(r'[^0-9A-Za-z]', '_', o).upper()} {k}"
                      for k, o in enumerate(options)]
    lines.append("")
    lines += _struct(layout.prefix, "params", ((v.name, _comment(v)) for v in layout.params))
    lines += _struct(layout.prefix, "state", ((s, "") for s in layout.state))
    lines += _struct(layout.prefix, "inputs", ((v.name, _comment(v)) for v in layout.inputs))
    lines += _struct(layout.prefix, "outputs", ((v.name, _comment(v)) for v in layout.outputs))
    lines += _copies(layout)
    return "\n".join([*lines, "#endif", ""])


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wcfmi.native.layout SCRIPT.py [OUT_DIR]``: write the kernel layout of an FMU script."""
    args = list(sys.argv[1:] if argv is None else argv)
    if not 1 <= len(args) <= 2:
        print("usage: python -m wcfmi.native.layout fmus/SCRIPT.py [OUT_DIR]", file=sys.stderr)
        return 2
    layout = layout_of_fmu(fmu_class(args[0]))
    out = Path(args[1] if len(args) > 1 else ".") / f"{layout.name}_layout.h"
    out.write_text(header(layout), encoding="utf-8")
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
