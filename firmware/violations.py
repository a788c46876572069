"""The firmware rules and a finding against one of them."""

from __future__ import annotations

import enum
from dataclasses import dataclass


class Rule(enum.StrEnum):
    """A firmware rule (cross_compile.py's docstring says what each one requires)."""

    ALLOC = "alloc"
    VLA = "vla"
    RECURSION = "recursion"
    LOOPS = "loops"
    GLOBALS = "globals"
    REENTRANT = "reentrant"
    FLOAT = "float"


# `where` of the findings that are about a set rather than one file or function
OBJECTS = "objects"   # the objects together: their external references, their call graph
SOURCE = "source"     # the runtime's source-level call graph (clang AST, before inlining)


@dataclass(frozen=True)
class Violation:
    """One breach of `rule`: where (a file, file:function[:line], an image, OBJECTS or SOURCE) and what."""

    rule: Rule
    where: str
    detail: str

    def __str__(self) -> str:
        return f"{self.rule}: {self.where}: {self.detail}"


def passed(violations: list[Violation]) -> dict[str, bool]:
    """{rule name: no violation of it}, for every rule."""
    return {r.value: not any(v.rule is r for v in violations) for r in Rule}
