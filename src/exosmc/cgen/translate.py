"""Scalar Python kernels translated to C99: the kernels' own source, not a second formulation.

The subset is what the package's kernels are written in (:mod:`exosmc.control.laws`,
:mod:`exosmc.model.rbd_kernels`): functions of float64 arrays and scalars; assignments (chained,
augmented, tuple), ``for ... in range``, ``if``/``elif``/``else``, ``return`` of a scalar or a
tuple of scalars; arithmetic, comparisons, ``and``/``or``/``not``, conditional expressions; ``abs``,
``min``, ``max``, ``float``, ``int``, ``math`` functions and constants; array indexing (``a[i]``,
``a[i, j]``, ``a.shape[k]``, slices ``a[i:]``, ``a[:j]``, ``a[i:j]`` as views); the lane accessors of
:mod:`exosmc.simd` (``get``, ``get2``, ``put``, ``cosine``, ``sine``, ``inverse_root``) in their scalar
meaning, and :func:`exosmc.elementary.sine_cosine` as the C library's ``sin`` and ``cos`` (its bits
where that library is the code it follows, glibc on x86-64 with FMA); module constants; and calls to other kernels, translated in turn, specialised by the kinds
of their arguments. Anything else is refused with :class:`TranslationError`, naming the function and
the line.

The C keeps the Python's order of operations, one IEEE operation for one: compiled without
floating-point contraction (``-std=c99`` or ``-ffp-contract=off``) it computes the same bits as
Numba's compilation of the same source (which never contracts without fastmath), given the same
``libm``. ``x ** 2`` with an integer literal 2 is ``x * x`` in both; a power of a float exponent is ``pow``;
other integer powers are refused (Numba multiplies them out, ``pow`` rounds once).

Arrays travel as a pointer and their extents: a 1-D argument ``a`` is ``double *a, long a_n0``, a
2-D one ``double *a, long a_n0, long a_n1`` (row-major). Tuples are returned through pointers.
"""

from __future__ import annotations

import ast
import inspect
import math
import textwrap
from dataclasses import dataclass, field

#: Scalar kinds; an array kind is ``("array", ndim)``.
DOUBLE, LONG, BOOL = "double", "long", "bool"
_C_TYPE = {DOUBLE: "double", LONG: "long", BOOL: "int"}
#: math functions with a C99 function of the same meaning.
_MATH = {"sqrt", "exp", "log", "log1p", "expm1", "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh",
         "cosh", "tanh", "asinh", "acosh", "atanh", "floor", "ceil", "fabs", "copysign", "hypot", "fmod"}
_MATH_PREDICATES = {"isnan": "isnan", "isfinite": "isfinite", "isinf": "isinf"}
_MATH_CONSTANTS = {"pi": repr(math.pi), "e": repr(math.e), "nan": "NAN", "inf": "INFINITY", "tau": repr(math.tau)}
_BINARY = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
_COMPARE = {ast.Lt: "<", ast.LtE: "<=", ast.Gt: ">", ast.GtE: ">=", ast.Eq: "==", ast.NotEq: "!="}
#: The simd accessors, in their scalar meaning (exosmc.simd).
SIMD = ("get", "get2", "put", "cosine", "sine", "inverse_root")
#: Helpers every translation unit may call.
HELPERS = {
    "exosmc_inverse_root": "static double exosmc_inverse_root(double s) { return s > 0.0 ? 1.0 / sqrt(s) : NAN; }",
    "exosmc_min": "static double exosmc_min(double a, double b) { return b < a ? b : a; }",
    "exosmc_max": "static double exosmc_max(double a, double b) { return b > a ? b : a; }",
    "exosmc_lmin": "static long exosmc_lmin(long a, long b) { return b < a ? b : a; }",
    "exosmc_lmax": "static long exosmc_lmax(long a, long b) { return b > a ? b : a; }",
}


HELPERS_NAMES = ("exosmc_inverse_root", "exosmc_min", "exosmc_max", "exosmc_lmin", "exosmc_lmax")
#: Names a local may not have in C (keywords, the <math.h> names, ours): such a local gets a ``_v`` suffix.
RESERVED = frozenset("""auto break case char const continue default do double else enum extern float for goto if
inline int long register restrict return short signed sizeof static struct switch typedef union unsigned void
volatile while _Bool _Complex _Imaginary NAN INFINITY HUGE_VAL isnan isfinite isinf signbit fpclassify
pow fmin fmax labs""".split()) | _MATH | set(HELPERS_NAMES)


class _Rename(ast.NodeTransformer):
    """Locals and parameters whose names C reserves get a ``_v`` suffix."""

    def __init__(self, names):
        self.names = names

    def visit_Name(self, node):
        if node.id in self.names:
            node.id += "_v"
        return node

    def visit_arg(self, node):
        if node.arg in self.names:
            node.arg += "_v"
        return node


def _renamed(function_node):
    bound = {a.arg for a in function_node.args.args}
    bound |= {n.id for n in ast.walk(function_node) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
    clash = bound & RESERVED
    return _Rename(clash).visit(function_node) if clash else function_node


class TranslationError(ValueError):
    """A construct outside the subset: names the function and the line."""


def is_array(kind) -> bool:
    return isinstance(kind, tuple) and kind[0] == "array"


def _promote(a, b):
    if a == b:
        return a
    if is_array(a) or is_array(b):
        raise TypeError(f"cannot unify {a} and {b}")
    if DOUBLE in (a, b):
        return DOUBLE
    return LONG


def c_literal(value) -> str:
    """A C literal of a Python number, exact (``repr`` round-trips a double)."""
    if isinstance(value, bool):
        return "1" if value else "0"
    if isinstance(value, int):
        return f"{value}L" if abs(value) > 2**31 - 1 else str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "NAN"
        if math.isinf(value):
            return "INFINITY" if value > 0 else "(-INFINITY)"
        text = repr(value)
        return text if any(c in text for c in ".en") else text + ".0"
    raise TypeError(f"no C literal for {value!r}")


def python_function(function):
    """The Python function behind a compiled kernel (a Numba dispatcher's ``py_func``)."""
    return getattr(function, "py_func", function)


@dataclass
class Value:
    """An expression's C text and kind; an array value also has its extents' C text."""

    code: str
    kind: object
    dims: tuple = ()


@dataclass
class CFunction:
    """A translated function: its C name, the kinds it was specialised for, what it returns
    (None, a scalar kind, or a tuple of scalar kinds) and its text."""

    name: str
    args: tuple
    returns: object
    text: str = ""


@dataclass
class Unit:
    """A translation unit: every function translated so far, in the order C needs them."""

    prefix: str
    functions: dict = field(default_factory=dict)
    order: list = field(default_factory=list)
    helpers: set = field(default_factory=set)

    def function(self, function, args: tuple) -> CFunction:
        """``function`` (Python or compiled) translated for argument kinds ``args``."""
        py = python_function(function)
        key = (py, args)
        if key in self.functions:
            found = self.functions[key]
            if found.text == "":
                raise TranslationError(f"{py.__qualname__}: recursion is not supported")
            return found
        variant = sum(1 for (f, _) in self.functions if f is py)
        name = f"{self.prefix}_{py.__name__.lstrip('_')}" + (f"_{variant}" if variant else "")
        if any(f.name == name for f in self.functions.values()):  # two modules, one function name
            name = f"{self.prefix}_{py.__module__.rsplit('.', 1)[-1]}_{py.__name__.lstrip('_')}"
        placeholder = CFunction(name, args, None)
        self.functions[key] = placeholder
        translated = _FunctionTranslator(self, py, args, name).translate()
        self.functions[key] = translated
        self.order.append(translated)
        return translated

    def text(self) -> str:
        """The helpers used, then every function, callees first, each ``static``."""
        helpers = [HELPERS[name] for name in HELPERS if name in self.helpers]
        return "\n".join(helpers) + "\n\n" + "\n".join(f.text for f in self.order)


def _c_params(names, kinds) -> list:
    out = []
    for name, kind in zip(names, kinds):
        if is_array(kind):
            out.append(f"double *{name}")
            out += [f"long {name}_n{d}" for d in range(kind[1])]
        else:
            out.append(f"{_C_TYPE[kind]} {name}")
    return out


class _FunctionTranslator:
    def __init__(self, unit: Unit, function, args: tuple, name: str):
        self.unit, self.function, self.args, self.c_name = unit, function, args, name
        source = textwrap.dedent(inspect.getsource(function))
        tree = ast.parse(source)
        if not isinstance(tree.body[0], ast.FunctionDef):
            raise TranslationError(f"{function.__qualname__}: not a function definition")
        self.node = _renamed(tree.body[0])
        self.line0 = function.__code__.co_firstlineno - 1
        self.globals = function.__globals__
        self.params = [a.arg for a in self.node.args.args]
        if len(self.params) != len(args):
            raise TranslationError(f"{function.__qualname__}: called with {len(args)} arguments, takes "
                                   f"{len(self.params)}")
        self.kinds = dict(zip(self.params, args))
        self.locals: dict = {}
        self.returns = None
        self.temps = 0
        self.lines: list = []
        self.depth = 1

    # -- errors ------------------------------------------------------------------------------------
    def fail(self, node, what: str):
        line = self.line0 + getattr(node, "lineno", 1)
        raise TranslationError(f"{self.function.__module__}.{self.function.__qualname__} (line {line}): {what}")

    # -- kinds -------------------------------------------------------------------------------------
    def kind_of(self, name: str):
        if name in self.kinds:
            return self.kinds[name]
        if name in self.locals:
            return self.locals[name]
        return None

    def declare(self, node, name: str, kind) -> None:
        """Note that ``name`` holds a ``kind``: a local's kind is the widest it is given; a
        parameter (a C local too) may be assigned only values of its own kind."""
        if name in self.kinds:
            mine = self.kinds[name]
            if is_array(mine) or is_array(kind):
                if mine != kind:
                    self.fail(node, f"parameter {name!r} ({mine}) assigned a {kind}")
            elif _promote(mine, kind) != mine:
                self.fail(node, f"parameter {name!r} ({mine}) assigned a {kind}")
            return
        old = self.locals.get(name)
        self.locals[name] = kind if old is None else _promote(old, kind)

    def temp(self, kind) -> str:
        name = f"tmp_{self.temps}"
        self.temps += 1
        self.locals[name] = kind
        return name

    # -- driver ------------------------------------------------------------------------------------
    def translate(self) -> CFunction:
        # two passes: the first settles every local's kind (an int promoted to double by a later
        # assignment is a double throughout), the second writes the C with them
        body = [s for s in self.node.body if not (isinstance(s, ast.Expr) and isinstance(s.value, ast.Constant))]
        for _ in range(2):
            self.lines, self.temps, self.depth = [], 0, 1
            self.statements(body)
        params = _c_params(self.params, self.args)
        if isinstance(self.returns, tuple):
            params += [f"{_C_TYPE[k]} *ret_{i}" for i, k in enumerate(self.returns)]
            result = "void"
        else:
            result = "void" if self.returns is None else _C_TYPE[self.returns]
        head = [f"static {result} {self.c_name}({', '.join(params) or 'void'})", "{"]
        declarations = []
        for name, kind in self.locals.items():
            if is_array(kind):
                declarations.append(f"    double *{name} = 0;")
                declarations += [f"    long {name}_n{d} = 0;" for d in range(kind[1])]
            else:
                declarations.append(f"    {_C_TYPE[kind]} {name} = 0;")
        uses = [f"(void){p};" for p in self.params]
        uses += [f"(void){p}_n{d};" for p, k in zip(self.params, self.args) if is_array(k) for d in range(k[1])]
        uses += [f"(void){name};" for name, kind in self.locals.items()]
        uses += [f"(void){name}_n{d};" for name, kind in self.locals.items() if is_array(kind) for d in range(kind[1])]
        text = "\n".join(head + declarations + ["    " + " ".join(uses)] + self.lines + ["}", ""])
        return CFunction(self.c_name, self.args, self.returns, text)

    def emit(self, line: str) -> None:
        self.lines.append("    " * self.depth + line)

    # -- statements --------------------------------------------------------------------------------
    def statements(self, body) -> None:
        for statement in body:
            self.statement(statement)

    def statement(self, node) -> None:
        if isinstance(node, ast.Assign):
            self.assign(node)
        elif isinstance(node, ast.AugAssign):
            self.augassign(node)
        elif isinstance(node, ast.For):
            self.for_loop(node)
        elif isinstance(node, ast.If):
            self.if_statement(node)
        elif isinstance(node, ast.Return):
            self.return_statement(node)
        elif isinstance(node, ast.Expr):
            if isinstance(node.value, ast.Constant):
                return
            if not isinstance(node.value, ast.Call):
                self.fail(node, "an expression statement that is not a call")
            value = self.call(node.value, statement=True)
            if value is not None and value.code:
                self.emit(value.code + ";")
        elif isinstance(node, ast.Pass):
            return
        else:
            self.fail(node, f"{type(node).__name__} is not supported")

    def assign(self, node) -> None:
        for target in node.targets[:-1]:  # a = b = value: the last target first, then the others from it
            if not isinstance(target, ast.Name):
                self.fail(node, "chained assignment to something other than names")
        last = node.targets[-1]
        if isinstance(last, ast.Tuple):
            if len(node.targets) != 1:
                self.fail(node, "chained tuple assignment")
            self.tuple_assign(node, last, node.value)
            return
        value = self.expression(node.value)
        self.store(node, last, value)
        for target in node.targets[:-1]:
            self.store(node, target, Value(self.target_code(last), value.kind, value.dims)
                       if not is_array(value.kind) else value)

    def target_code(self, target) -> str:
        if isinstance(target, ast.Name):
            return target.id
        return self.subscript(target).code

    def store(self, node, target, value: Value) -> None:
        if isinstance(target, ast.Name):
            name = target.id
            if is_array(value.kind):
                self.declare(node, name, value.kind)
                self.emit(f"{name} = {value.code};")
                for d, extent in enumerate(value.dims):
                    self.emit(f"{name}_n{d} = {extent};")
                return
            self.declare(node, name, value.kind)
            kind = self.kind_of(name)
            self.emit(f"{name} = {self.cast(value, kind)};")
        elif isinstance(target, ast.Subscript):
            place = self.subscript(target)
            self.emit(f"{place.code} = {self.cast(value, DOUBLE)};")
        else:
            self.fail(node, f"assignment to {type(target).__name__}")

    def cast(self, value: Value, kind) -> str:
        if kind == DOUBLE and value.kind in (LONG, BOOL):
            return f"(double)({value.code})"
        return value.code

    def tuple_assign(self, node, target, value_node) -> None:
        names = target.elts
        if isinstance(value_node, ast.Tuple):
            if len(value_node.elts) != len(names):
                self.fail(node, "tuple assignment of unequal lengths")
            values = [self.expression(v) for v in value_node.elts]
            temps = []
            for value in values:  # every right side first, as Python evaluates them
                if is_array(value.kind):
                    self.fail(node, "tuple assignment of arrays")
                name = self.temp(value.kind)
                self.emit(f"{name} = {value.code};")
                temps.append(Value(name, value.kind))
            for element, value in zip(names, temps):
                self.store(node, element, value)
            return
        if isinstance(value_node, ast.Call):
            called = self.call(value_node, outputs=len(names))
            for element, value in zip(names, called):
                self.store(node, element, value)
            return
        self.fail(node, "tuple assignment from something other than a tuple or a call")

    def augassign(self, node) -> None:
        op = _BINARY.get(type(node.op))
        if op is None:
            self.fail(node, f"augmented {type(node.op).__name__}")
        value = self.expression(node.value)
        if isinstance(node.target, ast.Name):
            kind = self.kind_of(node.target.id)
            if kind is None:
                self.fail(node, f"{node.target.id!r} used before it is assigned")
            result = _promote(kind, value.kind if value.kind != BOOL else LONG)
            if op == "/":
                result = DOUBLE
            self.declare(node, node.target.id, result)
            self.emit(f"{node.target.id} {op}= {value.code};")
        else:
            place = self.subscript(node.target)
            self.emit(f"{place.code} {op}= {value.code};")

    def for_loop(self, node) -> None:
        if node.orelse:
            self.fail(node, "for ... else")
        call = node.iter
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Name) and call.func.id == "range"):
            self.fail(node, "a loop over something other than range()")
        if not isinstance(node.target, ast.Name):
            self.fail(node, "a loop target that is not a name")
        args = [self.expression(a) for a in call.args]
        if any(a.kind not in (LONG, BOOL) for a in args):
            self.fail(node, "range() of a non-integer")
        start, stop, step = ("0", args[0].code, 1) if len(args) == 1 else (args[0].code, args[1].code, 1)
        if len(args) == 3:
            step_node = call.args[2]
            step = _constant_int(step_node)
            if step is None or step == 0:
                self.fail(node, "range() with a step that is not a non-zero integer literal")
        name = node.target.id
        self.declare(node, name, LONG)
        compare = "<" if step > 0 else ">"
        increment = f"{name} += {step}" if step != 1 else f"{name}++"
        self.block(f"for ({name} = {start}; {name} {compare} {stop}; {increment}) {{", node.body)
        self.emit("}")

    def block(self, opener: str, body) -> None:
        """``opener`` (``if (..) {``, ``} else {``, ``for (..) {``), then ``body`` one level in."""
        self.emit(opener)
        self.depth += 1
        self.statements(body)
        self.depth -= 1

    def if_statement(self, node) -> None:
        self.block(f"if ({self.expression(node.test).code}) {{", node.body)
        orelse = node.orelse
        while len(orelse) == 1 and isinstance(orelse[0], ast.If):  # elif
            branch = orelse[0]
            self.block(f"}} else if ({self.expression(branch.test).code}) {{", branch.body)
            orelse = branch.orelse
        if orelse:
            self.block("} else {", orelse)
        self.emit("}")

    def return_statement(self, node) -> None:
        if node.value is None:
            self.set_returns(node, None)
            self.emit("return;")
            return
        if isinstance(node.value, ast.Tuple):
            values = [self.expression(v) for v in node.value.elts]
            if any(is_array(v.kind) for v in values):
                self.fail(node, "returning an array")
            kinds = tuple(DOUBLE if v.kind == DOUBLE else LONG for v in values)
            self.set_returns(node, kinds)
            kinds = self.returns
            temps = []
            for value, kind in zip(values, kinds):
                name = self.temp(kind)
                self.emit(f"{name} = {self.cast(value, kind)};")
                temps.append(name)
            for i, name in enumerate(temps):
                self.emit(f"*ret_{i} = {name};")
            self.emit("return;")
            return
        value = self.expression(node.value)
        if is_array(value.kind):
            self.fail(node, "returning an array")
        self.set_returns(node, DOUBLE if value.kind == DOUBLE else LONG)
        self.emit(f"return {self.cast(value, self.returns)};")

    def set_returns(self, node, kinds) -> None:
        if self.returns is None:
            self.returns = kinds
        elif isinstance(kinds, tuple) and isinstance(self.returns, tuple) and len(kinds) == len(self.returns):
            self.returns = tuple(_promote(a, b) for a, b in zip(self.returns, kinds))
        elif kinds is not None and not isinstance(kinds, tuple) and not isinstance(self.returns, tuple):
            self.returns = _promote(self.returns, kinds)
        elif kinds != self.returns:
            self.fail(node, "returns of different shapes")

    # -- expressions -------------------------------------------------------------------------------
    def expression(self, node) -> Value:
        if isinstance(node, ast.Constant):
            if isinstance(node.value, bool):
                return Value(c_literal(node.value), BOOL)
            if isinstance(node.value, int):
                return Value(c_literal(node.value), LONG)
            if isinstance(node.value, float):
                return Value(c_literal(node.value), DOUBLE)
            self.fail(node, f"constant {node.value!r}")
        if isinstance(node, ast.Name):
            return self.name(node)
        if isinstance(node, ast.Attribute):
            return self.attribute(node)
        if isinstance(node, ast.BinOp):
            return self.binary(node)
        if isinstance(node, ast.UnaryOp):
            operand = self.expression(node.operand)
            if isinstance(node.op, ast.USub):
                return Value(f"(-{operand.code})", operand.kind if operand.kind != BOOL else LONG)
            if isinstance(node.op, ast.UAdd):
                return operand
            if isinstance(node.op, ast.Not):
                return Value(f"(!{operand.code})", BOOL)
            self.fail(node, f"unary {type(node.op).__name__}")
        if isinstance(node, ast.Compare):
            parts, left = [], self.expression(node.left)
            for op, right_node in zip(node.ops, node.comparators):
                right = self.expression(right_node)
                symbol = _COMPARE.get(type(op))
                if symbol is None:
                    self.fail(node, f"comparison {type(op).__name__}")
                parts.append(f"({left.code} {symbol} {right.code})")
                left = right
            return Value("(" + " && ".join(parts) + ")", BOOL)
        if isinstance(node, ast.BoolOp):
            symbol = " && " if isinstance(node.op, ast.And) else " || "
            values = [self.expression(v) for v in node.values]
            return Value("(" + symbol.join(v.code for v in values) + ")", BOOL)
        if isinstance(node, ast.IfExp):
            test, body, orelse = (self.expression(n) for n in (node.test, node.body, node.orelse))
            kind = _promote(body.kind if body.kind != BOOL else LONG, orelse.kind if orelse.kind != BOOL else LONG)
            return Value(f"({test.code} ? {self.cast(body, kind)} : {self.cast(orelse, kind)})", kind)
        if isinstance(node, ast.Call):
            value = self.call(node)
            if value is None:
                self.fail(node, "a call that returns nothing, used as a value")
            return value
        if isinstance(node, ast.Subscript):
            return self.subscript(node)
        self.fail(node, f"{type(node).__name__} is not supported")

    def name(self, node) -> Value:
        kind = self.kind_of(node.id)
        if kind is not None:
            if is_array(kind):
                return Value(node.id, kind, tuple(f"{node.id}_n{d}" for d in range(kind[1])))
            return Value(node.id, kind)
        if node.id in ("True", "False"):
            return Value("1" if node.id == "True" else "0", BOOL)
        value = self.globals.get(node.id, None)
        if isinstance(value, bool):
            return Value(c_literal(value), BOOL)
        if isinstance(value, int):
            return Value(c_literal(value), LONG)
        if isinstance(value, float):
            return Value(c_literal(value), DOUBLE)
        self.fail(node, f"name {node.id!r} is not a local, a parameter or a numeric module constant")

    def attribute(self, node) -> Value:
        if isinstance(node.value, ast.Name) and node.value.id == "math" and node.attr in _MATH_CONSTANTS:
            return Value(_MATH_CONSTANTS[node.attr], DOUBLE)
        if isinstance(node.value, ast.Name):
            module = self.globals.get(node.value.id)
            value = getattr(module, node.attr, None) if inspect.ismodule(module) else None
            if isinstance(value, (int, float)) and not isinstance(value, bool):
                return Value(c_literal(value), LONG if isinstance(value, int) else DOUBLE)
        self.fail(node, f"attribute {ast.unparse(node)!r}")

    def binary(self, node) -> Value:
        left, right = self.expression(node.left), self.expression(node.right)
        for side in (left, right):
            if is_array(side.kind):
                self.fail(node, "arithmetic on arrays")
        lk = LONG if left.kind == BOOL else left.kind
        rk = LONG if right.kind == BOOL else right.kind
        if isinstance(node.op, ast.Pow):
            exponent = _constant_int(node.right)
            if exponent == 2:  # Numba: x * x; C: pow(x, 2.0) is the same rounding, but say what it is
                if not isinstance(node.left, (ast.Name, ast.Constant)):
                    self.fail(node, "x ** 2 of an expression (write it with a name)")
                return Value(f"({left.code} * {left.code})", _promote(lk, rk))
            if exponent is not None or (lk == LONG and rk == LONG):
                # Numba multiplies out an integer power; pow() rounds once: they may differ in the last bit
                self.fail(node, "an integer power other than x ** 2 (write it as products, or a float exponent)")
            return Value(f"pow({self.cast(left, DOUBLE)}, {self.cast(right, DOUBLE)})", DOUBLE)
        if isinstance(node.op, ast.Div):
            return Value(f"({self.cast(left, DOUBLE)} / {self.cast(right, DOUBLE)})", DOUBLE)
        symbol = _BINARY.get(type(node.op))
        if symbol is None:
            self.fail(node, f"operator {type(node.op).__name__}")
        return Value(f"({left.code} {symbol} {right.code})", _promote(lk, rk))

    def subscript(self, node) -> Value:
        base = node.value
        if isinstance(base, ast.Attribute) and base.attr == "shape":  # a.shape[k]
            array = self.expression(base.value)
            if not is_array(array.kind):
                self.fail(node, ".shape of a scalar")
            axis = _constant_int(node.slice)
            if axis is None or not 0 <= axis < array.kind[1]:
                self.fail(node, ".shape[k] with k not a literal axis")
            return Value(array.dims[axis], LONG)
        array = self.expression(base)
        if not is_array(array.kind):
            self.fail(node, "indexing a scalar")
        index = node.slice
        if isinstance(index, ast.Slice):
            return self.slice(node, array, index)
        if isinstance(index, ast.Tuple):
            if array.kind[1] != 2 or len(index.elts) != 2:
                self.fail(node, "an index of the wrong rank")
            i, j = (self.expression(e) for e in index.elts)
            return Value(f"{array.code}[({i.code}) * {array.dims[1]} + ({j.code})]", DOUBLE)
        if array.kind[1] != 1:
            self.fail(node, "a row of a 2-D array (index it with [i, j])")
        i = self.expression(index)
        if i.kind not in (LONG, BOOL):
            self.fail(node, "a non-integer index")
        return Value(f"{array.code}[{i.code}]", DOUBLE)

    def slice(self, node, array: Value, index) -> Value:
        if array.kind[1] != 1 or index.step is not None:
            self.fail(node, "a slice of a 2-D array or with a step")
        start = self.expression(index.lower).code if index.lower is not None else "0"
        stop = self.expression(index.upper).code if index.upper is not None else array.dims[0]
        # NumPy clips a slice to the array; the kernels' slices lie inside it
        return Value(f"({array.code} + ({start}))", array.kind, (f"(({stop}) - ({start}))",))

    # -- calls -------------------------------------------------------------------------------------
    def call(self, node, statement: bool = False, outputs: int | None = None):
        func = node.func
        if node.keywords:
            self.fail(node, "keyword arguments")
        if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) and func.value.id == "math":
            args = [self.expression(a) for a in node.args]
            if func.attr in _MATH:
                return Value(f"{func.attr}({', '.join(self.cast(a, DOUBLE) for a in args)})", DOUBLE)
            if func.attr in _MATH_PREDICATES:
                return Value(f"{_MATH_PREDICATES[func.attr]}({self.cast(args[0], DOUBLE)})", BOOL)
            self.fail(node, f"math.{func.attr}")
        if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) \
                and inspect.ismodule(self.globals.get(func.value.id)):  # module.kernel(...)
            name, target = func.attr, getattr(self.globals[func.value.id], func.attr, None)
        elif isinstance(func, ast.Name):
            name = func.id
            target = self.globals.get(name)
        else:
            self.fail(node, f"a call of {ast.unparse(func)!r}")
        if name in ("abs", "min", "max", "float", "int") and target is None:
            return self.builtin(node, name)
        if name in SIMD and getattr(target, "__module__", "").endswith("simd"):
            return self.simd(node, name, statement)
        if name == "sine_cosine" and getattr(target, "__module__", "").endswith("elementary"):
            if outputs != 2 or len(node.args) != 1:
                self.fail(node, "sine_cosine(x) but as s, c = sine_cosine(x)")
            angle = self.temp(DOUBLE)
            self.emit(f"{angle} = {self.cast(self.expression(node.args[0]), DOUBLE)};")
            return [Value(f"sin({angle})", DOUBLE), Value(f"cos({angle})", DOUBLE)]
        if target is None or not callable(target):
            self.fail(node, f"call of {name!r}: not a kernel of the package")
        args = [self.expression(a) for a in node.args]
        kinds = tuple(a.kind if a.kind != BOOL else LONG for a in args)
        callee = self.unit.function(target, kinds)
        parts = []
        for a in args:
            parts.append(a.code)
            parts += list(a.dims)
        if isinstance(callee.returns, tuple):
            if outputs is None or outputs != len(callee.returns):
                self.fail(node, f"{name} returns {len(callee.returns)} values: unpack them all")
            temps = [self.temp(k) for k in callee.returns]
            self.emit(f"{callee.name}({', '.join(parts + ['&' + t for t in temps])});")
            return [Value(t, k) for t, k in zip(temps, callee.returns)]
        text = f"{callee.name}({', '.join(parts)})"
        if callee.returns is None:
            if not statement:
                self.fail(node, f"{name} returns nothing")
            return Value(text, None)
        return Value(text, callee.returns)

    def builtin(self, node, name: str) -> Value:
        args = [self.expression(a) for a in node.args]
        if name == "abs" and len(args) == 1:
            if args[0].kind == DOUBLE:
                return Value(f"fabs({args[0].code})", DOUBLE)
            return Value(f"labs({args[0].code})", LONG)
        if name in ("min", "max") and len(args) == 2:
            kind = _promote(*(LONG if a.kind == BOOL else a.kind for a in args))
            helper = f"exosmc_{'l' if kind == LONG else ''}{name}"
            self.unit.helpers.add(helper)
            return Value(f"{helper}({', '.join(self.cast(a, kind) for a in args)})", kind)
        if name == "float" and len(args) == 1:
            return Value(f"((double)({args[0].code}))", DOUBLE)
        if name == "int" and len(args) == 1:
            return Value(f"((long)({args[0].code}))", LONG)
        self.fail(node, f"{name}() with {len(args)} arguments")

    def simd(self, node, name: str, statement: bool):
        args = [self.expression(a) for a in node.args]
        if name == "get":
            return Value(f"{args[0].code}[{args[1].code}]", DOUBLE)
        if name == "get2":
            return Value(f"{args[0].code}[({args[1].code}) * {args[0].dims[1]} + ({args[2].code})]", DOUBLE)
        if name == "put":
            if not statement:
                self.fail(node, "put() used as a value")
            self.emit(f"{args[0].code}[{args[1].code}] = {self.cast(args[2], DOUBLE)};")
            return Value("", None)
        if name == "cosine":
            return Value(f"cos({self.cast(args[0], DOUBLE)})", DOUBLE)
        if name == "sine":
            return Value(f"sin({self.cast(args[0], DOUBLE)})", DOUBLE)
        self.unit.helpers.add("exosmc_inverse_root")
        return Value(f"exosmc_inverse_root({self.cast(args[0], DOUBLE)})", DOUBLE)


def _constant_int(node):
    """The value of an integer literal (or of ``-literal``), else None."""
    if isinstance(node, ast.Constant) and isinstance(node.value, int) and not isinstance(node.value, bool):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
        inner = _constant_int(node.operand)
        return None if inner is None else -inner
    return None
