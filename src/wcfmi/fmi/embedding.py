"""How an FMU embeds wcfmi: the installed package it copies, and the imports renamed to the copy's name.

Both sides need it: the builder (:mod:`wcfmi.fmi.builder`) writes the copy, the in-process runner
(:mod:`wcfmi.master.pyslave`) compares a copy with the installed files; the runtime imports nothing of the builder.
"""

from __future__ import annotations

import re
from pathlib import Path

import wcfmi

PACKAGE_ROOT = Path(wcfmi.__file__).parent
"""The wcfmi package whose runtime part is copied into every FMU."""


def rewrite_imports(source: str, package: str, origin: str = "wcfmi") -> str:
    """``from <origin>.x import y`` / ``import <origin>.x`` statements of ``source`` retargeted to ``package``."""
    pattern = rf"^(?P<indent>[ \t]*)(?P<kw>from|import)[ \t]+{re.escape(origin)}(?=[\s.]|$)"
    return re.sub(pattern, lambda m: f"{m['indent']}{m['kw']} {package}", source, flags=re.MULTILINE)
