"""Errors of the pure core; each names the offending field and the rule it broke."""


class HybridNavError(ValueError):
    """Base class of every error the core raises for bad input."""


class ParameterError(HybridNavError):
    """A parameter value or a combination violates a rule of controller.md §2/§3.5."""

    def __init__(self, name: str, rule: str, value: object = None) -> None:
        self.name = name
        self.rule = rule
        self.value = value
        shown = '' if value is None else f' (got {value!r})'
        super().__init__(f'parameter {name!r}: {rule}{shown}')


class WorldError(HybridNavError):
    """A world file is missing a key, is malformed, or violates the world rules."""

    def __init__(self, source: str, field: str, problem: str) -> None:
        self.source = source
        self.field = field
        self.problem = problem
        super().__init__(f'{source}: {field}: {problem}')
