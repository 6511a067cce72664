"""
A `dob_control.common.parameter_table.ParameterTable` on an rclpy node: declare, validate, apply.

The one generic step every node uses (docs/reference.md §5.3):

- `declare` declares each row with a ``ParameterDescriptor`` built from it (description with
  the unit, ``floating_point_range`` / ``integer_range`` from ``bounds``, read-only,
  ``additional_constraints`` for what a range cannot say), so ``ros2 param describe`` shows
  the table; rclpy then refuses a value outside the range or of another type itself.
- `bind` registers the table's checks with rclpy: ``on_set`` (``add_on_set_parameters_callback``)
  only validates the candidate set (the node's current values with the changes on top) and
  refuses with ``refused: <reason>; nothing changed``; ``post_set``
  (``add_post_set_parameters_callback``) applies an accepted set. Side effects live only in
  the node's ``apply``.
"""
from __future__ import annotations

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rcl_interfaces.msg import ParameterType as PT

from dob_control.common.parameter_table import Parameter, ParameterError, ParameterTable

_TYPES = {'bool': PT.PARAMETER_BOOL, 'int': PT.PARAMETER_INTEGER,
          'double': PT.PARAMETER_DOUBLE, 'string': PT.PARAMETER_STRING,
          'bool_array': PT.PARAMETER_BOOL_ARRAY, 'int_array': PT.PARAMETER_INTEGER_ARRAY,
          'double_array': PT.PARAMETER_DOUBLE_ARRAY,
          'string_array': PT.PARAMETER_STRING_ARRAY}


def descriptor(p: Parameter) -> ParameterDescriptor:
    """
    Build the ROS descriptor of one row.

    Ranges are the row's ``bounds`` as they stand: a rule between parameters (the
    controller's ``q_cutoff_hz`` below the Nyquist rate ``rate_hz / 2``) is the table's
    check, refused with its own reason, not a narrowed range (refused first, in rclpy's
    words).
    """
    d = ParameterDescriptor(name=p.name, type=_TYPES[p.type],
                            description=p.full_description(), read_only=p.read_only,
                            additional_constraints=p.constraints_text())
    if p.dynamic_typing:
        d.dynamic_typing = True
        d.type = PT.PARAMETER_NOT_SET
    elif p.bounds is not None and p.type == 'double':
        d.floating_point_range = [FloatingPointRange(
            from_value=float(p.bounds[0]),
            to_value=float(p.bounds[1]), step=0.0)]
    elif p.bounds is not None and p.type == 'int':
        d.integer_range = [IntegerRange(from_value=int(p.bounds[0]),
                                        to_value=int(p.bounds[1]), step=0)]
    return d


def _ros_value(p: Parameter, value):
    """Return a default in the Python type rclpy infers the declared type from."""
    if p.type == 'double':
        return float(value)
    if p.type == 'double_array':
        return [float(v) for v in value]
    if p.is_array:
        return list(value)
    return value


def declare(node, table: ParameterTable, defaults: dict | None = None) -> dict:
    """
    Declare every row of `table` on `node`; return the values the node starts with.

    `defaults` replaces the table's defaults (a preset's). A value outside the descriptor or
    of the wrong type raises rclpy's ``ParameterException`` (``run_node`` prints it as one
    line and exits 2).
    """
    d = table.defaults() if defaults is None else defaults
    for p in table:
        if node.has_parameter(p.name):        # e.g. a preset declared first
            continue
        node.declare_parameter(p.name, _ros_value(p, d[p.name]), descriptor(p))
    return values(node, table)


def _python(value):
    """Return rclpy's array values (array('d'), numpy) as plain lists."""
    if value is not None and not isinstance(value, (bool, int, float, str)):
        return list(value)
    return value


def values(node, table: ParameterTable, changes=()) -> dict:
    """Return the node's values of `table`, with `changes` (rclpy Parameters) on top."""
    out = {name: _python(node.get_parameter(name).value) for name in table.names}
    for p in changes:
        if p.name in table:                # use_sim_time and rclpy's own are not ours
            out[p.name] = _python(p.value)
    return out


class Binding:
    """
    Validate in ``on_set``, apply in ``post_set``.

    Parameters
    ----------
    node : rclpy.node.Node
    table : ParameterTable
    validate : callable(dict) -> object
        Checks a complete candidate value set (default: ``table.validate``) and returns what
        ``apply`` needs (raises ParameterError to refuse).
    apply : callable(object, dict)
        Called after rclpy stored an accepted set, with `validate`'s result and the changed
        values ``{name: value}`` of this table.
    extra_checks : callable(list of rclpy Parameter) -> str or None
        A reason to refuse parameters outside the table (``use_sim_time``).

    """

    def __init__(self, node, table: ParameterTable, apply, validate=None, extra_checks=None):
        self.node = node
        self.table = table
        self._validate = validate or table.validate
        self._apply = apply
        self._extra = extra_checks
        self._accepted = None
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _on_set(self, params) -> SetParametersResult:
        why = self._extra(params) if self._extra else None
        if why is None:
            try:
                self._accepted = self._validate(values(self.node, self.table, params))
                return SetParametersResult(successful=True)
            except ParameterError as err:
                why = str(err)
        reason = f'refused: {why}; nothing changed'
        self.node.get_logger().warning(reason)
        return SetParametersResult(successful=False, reason=reason)

    def _post_set(self, params) -> None:
        changed = {p.name: _python(p.value) for p in params if p.name in self.table}
        accepted, self._accepted = self._accepted, None
        if accepted is not None:
            self._apply(accepted, changed)


__all__ = ['Binding', 'declare', 'descriptor', 'values']
