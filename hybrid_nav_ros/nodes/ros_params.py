"""Bridge between ``param_field`` dataclasses (control.params) and ROS 2 parameters.

One :class:`DataclassParameters` per node declares every field of one or more frozen
parameter dataclasses as ROS parameters and keeps a validated instance of each in step with
them (controller.md §8.7):

* Declaration: each field gets a ``ParameterDescriptor`` whose description carries the unit
  and the interval text; a ``FloatingPointRange``/``IntegerRange`` when both bounds are finite
  (ROS ranges are closed, so open bounds such as η ∈ (0, 1) are enforced by the callback);
  ``read_only`` when the field's metadata says ``dynamic=False``. A ``prefix`` (e.g.
  ``'scan.'``) lets several dataclasses live on one node.
* Start-up: the declared values (defaults, overridden by ``--params-file``/``-p``/
  ``parameter_overrides``) are read back into the dataclass, whose own validation
  (cross-field rules included) runs; a bad value raises :class:`ParameterError`.
* Live updates: an on-set callback builds the candidate instance from the current one plus
  the change and rejects the whole update with the error text as ``reason``, so nothing
  changes; the post-set callback (called only when every callback accepted) stores the
  candidate, which the node picks up with :meth:`Binding.take_update` on its next tick.
* Rules across sets (:meth:`DataclassParameters.add_check`), e.g. the gate's stop margin
  against the controller's margin, run at start and on every live update with each set's
  candidate (or current) value, so an update breaking one is rejected with its reason.

Int vs double (decision): an integer is accepted for a double field and widened exactly
(``k: 1`` in YAML, ``-p k:=1`` or ``ros2 param set ... k 1`` all give 1.0), because YAML
authors routinely write ``1`` and ROS would otherwise crash the node at declare time
(controller.md §8.7). The stored parameter is always a DOUBLE, so ``describe_parameters``
keeps reporting the real type. Nothing else is converted: a bool or string for a number, or
a double for an integer field, is rejected with a message naming the field and its type.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Callable, Generic, Iterable, TypeVar

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ..control.params import FieldInfo, check_fields, describe
from ..errors import ParameterError

T = TypeVar('T')

_ROS_TYPE = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


def descriptor_for(info: FieldInfo, name: str) -> ParameterDescriptor:
    """The ROS descriptor of one field: type, description with unit and range, bounds."""
    if info.type not in _ROS_TYPE:
        raise TypeError(f'{name}: no ROS parameter type for {info.type.__name__}')
    text = info.description
    if info.type in (int, float):
        text = f'{text} [{info.unit}], range {info.range_text()}'
    elif info.unit and info.unit != '1':
        text = f'{text} [{info.unit}]'
    desc = ParameterDescriptor(name=name, type=_ROS_TYPE[info.type], description=text,
                               read_only=not info.dynamic)
    bounded = info.low is not None and info.high is not None
    if bounded and info.type is float:
        desc.floating_point_range = [FloatingPointRange(
            from_value=float(info.low), to_value=float(info.high), step=0.0)]
    elif bounded and info.type is int:
        desc.integer_range = [IntegerRange(
            from_value=math.ceil(info.low), to_value=math.floor(info.high), step=1)]
    return desc


@dataclass
class Binding(Generic[T]):
    """One dataclass declared on a node: its prefix, current value and pending update."""

    prefix: str
    value: T
    _pending: bool = False

    @property
    def infos(self) -> dict[str, FieldInfo]:
        """Full ROS parameter name → field metadata."""
        return {self.prefix + i.name: i for i in describe(type(self.value))}

    def store(self, new: T) -> None:
        """Make ``new`` (already validated) current and pending for :meth:`take_update`."""
        self.value = new
        self._pending = True

    def take_update(self) -> T | None:
        """The validated instance set since the last call, or None if nothing changed."""
        if not self._pending:
            return None
        self._pending = False
        return self.value

    def candidate(self, parameters: Iterable[Parameter]) -> T | None:
        """Current value with those of ``parameters`` that belong here; None if none do.

        Runs the dataclass's own validation (construction) plus :func:`check_fields`;
        raises :class:`ParameterError` with the full ROS name of the offending field.
        """
        infos = self.infos
        changes = {p.name[len(self.prefix):]: _to_field_value(infos[p.name], p.name, p.value)
                   for p in parameters if p.name in infos}
        if not changes:
            return None
        try:
            new = dataclasses.replace(self.value, **changes)
            check_fields(new)
        except ParameterError as err:
            raise ParameterError(self.prefix + err.name, err.rule, err.value) from None
        return new


class DataclassParameters:
    """All dataclass-backed parameters of one node, with one set of set-callbacks.

    rclpy concatenates the lists returned by several pre-set callbacks, so the int→double
    widening must be a single callback per node; hence one object manages every binding.
    """

    def __init__(self, node: Node) -> None:
        self._node = node
        self._bindings: list[Binding] = []
        self._checks: list[tuple[tuple[Binding, ...], Callable[..., None]]] = []
        #: Reason of the last rejected live update (for diagnostics), None if none yet.
        self.last_rejection: str | None = None
        node.add_pre_set_parameters_callback(self._widen_integers)
        node.add_on_set_parameters_callback(self._validate)
        node.add_post_set_parameters_callback(self._apply)

    def declare(self, defaults: T, prefix: str = '') -> Binding[T]:
        """Declare every field of ``defaults``' dataclass under ``prefix`` and read them back.

        ``defaults`` supplies the default values (e.g. a profile); parameter overrides from
        the command line or a params file take precedence. Raises :class:`ParameterError`
        when the resulting instance is invalid or a value has the wrong type.
        """
        values: dict[str, Any] = {}
        for info in describe(type(defaults)):
            name = prefix + info.name
            default = getattr(defaults, info.name)
            values[info.name] = self._declare_one(info, name, default)
        try:
            value = type(defaults)(**values)
            check_fields(value)
        except ParameterError as err:
            raise ParameterError(prefix + err.name, err.rule, err.value) from None
        binding = Binding(prefix, value)
        self._bindings.append(binding)
        return binding

    def add_check(self, bindings: tuple[Binding, ...], check: Callable[..., None]) -> None:
        """A rule across parameter sets: ``check(*values)`` with the values of ``bindings``
        raises :class:`ParameterError` when they do not fit together. Run now on the declared
        values (raising, so a bad start fails) and on every live update with the candidates.
        """
        check(*(b.value for b in bindings))
        self._checks.append((tuple(bindings), check))

    def _declare_one(self, info: FieldInfo, name: str, default: Any) -> Any:
        """Declare one parameter; an integer override of a double field is widened."""
        descriptor = descriptor_for(info, name)
        default = _to_field_value(info, name, default)
        node = self._node
        try:
            value = node.declare_parameter(name, default, descriptor).value
        except InvalidParameterTypeException:
            value = self._override_value(name)
            value = _to_field_value(info, name, value)
            node.declare_parameter(name, value, descriptor, ignore_override=True)
        return _to_field_value(info, name, value)

    def _override_value(self, name: str) -> Any:
        """The raw override of ``name``, read through a temporary dynamically-typed declaration."""
        probe = self._node.declare_parameter(
            name, None, ParameterDescriptor(dynamic_typing=True))
        self._node.undeclare_parameter(name)
        return probe.value

    # -- the three set-callbacks ----------------------------------------------------------
    def _widen_integers(self, parameters: list[Parameter]) -> list[Parameter]:
        """Pre-set: integer values for double fields become doubles (exact widening)."""
        doubles = {n for b in self._bindings for n, i in b.infos.items() if i.type is float}
        return [Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                if p.name in doubles and p.type_ == Parameter.Type.INTEGER else p
                for p in parameters]

    def _validate(self, parameters: list[Parameter]) -> SetParametersResult:
        """On-set: reject the whole update if any binding's candidate is invalid."""
        try:
            candidates = {id(b): b.candidate(parameters) for b in self._bindings}
            for bindings, check in self._checks:
                check(*(b.value if candidates[id(b)] is None else candidates[id(b)]
                        for b in bindings))
        except ParameterError as err:
            self.last_rejection = str(err)
            self._node.get_logger().warning(f'rejected parameter update: {err}')
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    def _apply(self, parameters: list[Parameter]) -> None:
        """Post-set (all callbacks accepted): store the new instances for the next tick."""
        for binding in self._bindings:
            new = binding.candidate(parameters)
            if new is not None:
                binding.store(new)


def _to_field_value(info: FieldInfo, name: str, value: Any) -> Any:
    """Check a ROS value's type against the field; widen int → float (see module doc)."""
    if info.type is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if info.type is int and isinstance(value, bool):
        ok = False
    else:
        ok = isinstance(value, info.type)
    if not ok:
        hint = ' (write e.g. 1.0 in YAML)' if info.type is float else ''
        raise ParameterError(name, f'expected a {_TYPE_WORD[info.type]}{hint}', value)
    return value


_TYPE_WORD = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}
