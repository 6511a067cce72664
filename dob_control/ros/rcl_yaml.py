"""
What rcl makes of the value of one ``-p NAME:=VALUE``, read with rcl's own parser.

rcl keeps the ``-p`` rules and the ``--params-file`` files of a command line in one structure:
per node and parameter one *variant*, with a slot for each type. A later value of the same type
replaces an earlier one (the last of ``-p`` and ``--params-file`` wins); a value of another type
fills its own slot beside it, and rclpy reads the first slot set in the order bool, integer,
double, string, byte array, bool array, integer array, double array, string array. So a ``-p``
of another type than the file's value (``-p axes:=[x]`` beside ``axes: [true, true, true]``,
``-p q_cutoff_hz:=abc`` beside ``q_cutoff_hz: 7.5``) is kept by rcl and never reaches the node,
in either order, while the same ``-p`` alone is refused by rclpy's type check.

`parse_value` asks rcl_yaml_param_parser (``rcl_parse_yaml_value``, what rcl calls for each
``-p``) about one value alone, so that every ``-p`` can be checked as if it came alone
(`dob_control.ros.command_line.parameter_rule_problem`). It reads the libraries rclpy has loaded;
where they cannot be found it returns None and the check is left to rclpy.
"""
from __future__ import annotations

import ctypes

RCLPY_ORDER = ('bool', 'int', 'double', 'string', 'byte_array', 'bool_array', 'int_array',
               'double_array', 'string_array')
"""The variant's slots in the order rclpy reads them (the first one set is the value)."""


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _Array(ctypes.Structure):            # rcl_{bool,int64,double,byte}_array_t
    _fields_ = [('values', ctypes.c_void_p), ('size', ctypes.c_size_t)]


class _StringArray(ctypes.Structure):      # rcutils_string_array_t
    _fields_ = [('size', ctypes.c_size_t), ('data', ctypes.POINTER(ctypes.c_char_p)),
                ('allocator', _Allocator)]


class _Variant(ctypes.Structure):          # rcl_variant_t, fields in RCLPY_ORDER
    _fields_ = [('bool', ctypes.POINTER(ctypes.c_bool)),
                ('int', ctypes.POINTER(ctypes.c_int64)),
                ('double', ctypes.POINTER(ctypes.c_double)),
                ('string', ctypes.c_char_p),
                ('byte_array', ctypes.POINTER(_Array)),
                ('bool_array', ctypes.POINTER(_Array)),
                ('int_array', ctypes.POINTER(_Array)),
                ('double_array', ctypes.POINTER(_Array)),
                ('string_array', ctypes.POINTER(_StringArray))]


_ELEMENT = {'byte_array': ctypes.c_uint8, 'bool_array': ctypes.c_bool,
            'int_array': ctypes.c_int64, 'double_array': ctypes.c_double}


class _Libraries:

    def __init__(self):
        import rclpy.impl.implementation_singleton  # noqa: F401 - loads rcl's libraries
        yaml = ctypes.CDLL('librcl_yaml_param_parser.so')
        rcutils = ctypes.CDLL('librcutils.so')
        rcutils.rcutils_get_default_allocator.restype = _Allocator
        rcutils.rcutils_reset_error.restype = None
        yaml.rcl_yaml_node_struct_init.argtypes = [_Allocator]
        yaml.rcl_yaml_node_struct_init.restype = ctypes.c_void_p
        yaml.rcl_yaml_node_struct_fini.argtypes = [ctypes.c_void_p]
        yaml.rcl_yaml_node_struct_fini.restype = None
        yaml.rcl_parse_yaml_value.argtypes = [ctypes.c_char_p] * 3 + [ctypes.c_void_p]
        yaml.rcl_parse_yaml_value.restype = ctypes.c_bool
        yaml.rcl_yaml_node_struct_get.argtypes = [ctypes.c_char_p] * 2 + [ctypes.c_void_p]
        yaml.rcl_yaml_node_struct_get.restype = ctypes.POINTER(_Variant)
        self.yaml, self.rcutils = yaml, rcutils


_LIBS: list = []


def _libraries():
    """Return the loaded libraries, or None when rcl's parser cannot be reached."""
    if not _LIBS:
        try:
            _LIBS.append(_Libraries())
        except (OSError, AttributeError, ImportError):
            _LIBS.append(None)
    return _LIBS[0]


def _read(variant: _Variant):
    for kind in RCLPY_ORDER:
        slot = getattr(variant, kind)
        if not slot:
            continue
        if kind == 'string':
            return kind, slot.decode('utf-8', 'replace')
        if kind in ('bool', 'int', 'double'):
            return kind, slot.contents.value
        if kind == 'string_array':
            arr = slot.contents
            return kind, [arr.data[i].decode('utf-8', 'replace') for i in range(arr.size)]
        arr = slot.contents
        values = ctypes.cast(arr.values, ctypes.POINTER(_ELEMENT[kind]))
        return kind, [values[i] for i in range(arr.size)]
    return None


def parse_value(text: str) -> tuple[str, object] | None:
    """
    Return ``(type, value)`` of a ``-p`` value as rcl parses it alone, or None.

    ``type`` is one of `RCLPY_ORDER` (the names of `dob_control.common.parameter_table.TYPES`, plus
    ``byte_array``), ``value`` what rclpy makes of it (``'[x]'`` -> ``('string_array',
    ['x'])``, ``'10'`` -> ``('int', 10)``, ``"'10'"`` -> ``('string', '10')``). None when
    rcl refuses the text (rcl's argument parser reports it first) or its parser cannot be
    loaded.
    """
    libs = _libraries()
    if libs is None or not text:
        return None
    params = libs.yaml.rcl_yaml_node_struct_init(libs.rcutils.rcutils_get_default_allocator())
    if not params:
        return None
    try:
        if not libs.yaml.rcl_parse_yaml_value(b'/**', b'p', text.encode(), params):
            libs.rcutils.rcutils_reset_error()
            return None
        variant = libs.yaml.rcl_yaml_node_struct_get(b'/**', b'p', params)
        return _read(variant.contents) if variant else None
    finally:
        libs.yaml.rcl_yaml_node_struct_fini(params)


__all__ = ['RCLPY_ORDER', 'parse_value']
