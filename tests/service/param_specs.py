"""A small parameter table and a registry over it, for the ParameterRegistry tests."""

from __future__ import annotations

from pathlib import Path

from service.params.registry import ParameterRegistry, ParamSpec

__all__ = ["make_specs", "registry"]


def make_specs() -> list[ParamSpec]:
    return [
        ParamSpec("GAIN", 0.5, 0.0, 1.0, "A fraction"),
        ParamSpec("LIMIT_N", 40.0, 1.0, 100.0, "A force bound, N"),
        ParamSpec("COUNT", 3, 0, 10, "A whole number", integer=True),
        ParamSpec("MODE", 1, 0, 2, "An enumeration", choices={0: "off", 1: "on", 2: "auto"}),
        ParamSpec("MAX_SMALL", 0.1, 0.0, 0.1, "Upper bound not exact in float32"),
    ]


def registry(path: Path | None = None, **kwargs: object) -> ParameterRegistry:
    return ParameterRegistry(make_specs(), path, **kwargs)  # type: ignore[arg-type]


# -- specs ---------------------------------------------------------------------------------
