"""A controller as a self-contained C99 library, from the one law source the simulator runs.

How the single source is kept: the simulator's compiled loop calls one controller sample,
:func:`t3kr_pin.sim.kernels.control_sample_for` (estimate the rate by the three-point backward
difference, form the errors, evaluate the controller's model where the law asks, run the law).
The export compiles that *same* numba function, specialised for the same law and model, inside
a generated entry point that views every array of the law's gains, the model and the state in a
plain C struct (``numba.carray`` over the struct's fields: nothing is allocated), then takes
numba's LLVM module of it, keeps only the entry point (everything else internal, dead code
removed), and has LLVM (llvmlite, the compiler numba itself uses) emit a native object. No
``pycc``, no numba runtime, no Python: the object's only external symbols are the C maths
library's, which the export checks. The generated ``t3kr_ctrl.c`` is the C interface around it
(the struct, its initial values, reset and step).

The entry point uses numba's internal calling convention (a status code, a pointer for the
return value, one for exception information, then the arguments); the export checks the
emitted function's parameter list against what the C wrapper passes and refuses otherwise.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from numba import carray, njit, types

from t3kr_pin.chain.compiled import ChainDynamics
from t3kr_pin.errors import ExportError
from t3kr_pin.jit import FASTMATH
from t3kr_pin.signals import ModelPoint
from t3kr_pin.sim import kernels as sk

__all__ = ["CExport", "export_controller", "build", "KERNEL_SYMBOL", "C_FLAGS"]

#: The exported native function (internal calling convention; called only by ``t3kr_ctrl.c``).
KERNEL_SYMBOL = "t3kr_ctrl_kernel"
#: Flags the generated Makefile (and :func:`build`) compile the C interface with.
C_FLAGS = "-std=c99 -O2 -Wall -Wextra -Werror -fPIC"
#: External symbols the kernel may keep: the C maths library (and libc's memset/memcpy, which
#: LLVM may emit for a loop that clears or copies an array). Anything else is refused.
_ALLOWED_EXTERNALS = frozenset(
    "sin cos tan asin acos atan atan2 sinh cosh tanh asinh acosh atanh exp exp2 expm1 log log2 log10 log1p "
    "pow sqrt cbrt hypot fmod floor ceil round trunc fabs copysign fmin fmax sincos memset memcpy memmove".split()
)


#: The x86-64 micro-architecture levels (psABI): baseline SSE2, then SSE4.2, AVX2 + FMA, AVX-512.
_X86_64_LEVELS = ("x86-64", "x86-64-v2", "x86-64-v3", "x86-64-v4")


@dataclass(frozen=True)
class _Field:
    """One member of the C struct: a leaf of a NamedTuple (or an array) the kernel views."""

    name: str  # C member name
    values: np.ndarray  # initial value, its shape is the member's
    ctype: str  # "double", "int64_t" or "uint8_t"
    scalar: bool  # a NamedTuple's float/int field: the kernel reads element 0
    section: str  # gains, model, configuration, state, scratch, output
    note: str = ""
    initial: bool = False  # a state member the struct starts with its value (a warm start), not zeros


@dataclass(frozen=True)
class CExport:
    """What :func:`export_controller` wrote.

    Attributes:
        directory: The library's folder.
        files: The files written, by name.
        controller: The controller's registry name (``pd``, ``erise+``...).
        law: The law's function name (``erise_step``...).
        model: A description of the baked model (``"none"`` for a law without one).
        struct_doubles: Size of ``t3kr_ctrl`` in 8-byte words.
        compile_seconds: Wall time of numba's compile and LLVM's object emission [s].
        cpu: The LLVM CPU the object was emitted for.
        externals: The object's undefined symbols (C maths library functions only).
    """

    directory: Path
    files: tuple[str, ...]
    controller: str
    law: str
    model: str
    struct_doubles: int
    compile_seconds: float
    cpu: str
    externals: tuple[str, ...] = field(default=())


def _leaves(obj, path: tuple[str, ...]):
    """``(path, array, scalar)`` for every leaf of a NamedTuple tree (arrays and numbers)."""
    if isinstance(obj, tuple) and hasattr(obj, "_fields"):
        for name in obj._fields:
            yield from _leaves(getattr(obj, name), path + (name,))
    elif isinstance(obj, np.ndarray):
        yield path, obj, False
    elif isinstance(obj, (bool, np.bool_)):
        raise ExportError(f"export: {'.'.join(path)} = {obj!r} is a boolean; the C struct holds only float and integer fields")
    elif isinstance(obj, (float, np.floating)):
        yield path, np.array([float(obj)]), True
    elif isinstance(obj, (int, np.integer)):
        yield path, np.array([int(obj)], dtype=np.int64), True
    else:
        raise ExportError(f"export: {'.'.join(path)} is a {type(obj).__name__}; expected a NamedTuple of arrays and numbers")


def _ctype(path, arr: np.ndarray) -> str:
    if arr.dtype == np.float64:
        return "double"
    if arr.dtype == np.int64:
        return "int64_t"
    if arr.dtype == np.bool_:  # numba's booleans are one byte
        return "uint8_t"
    raise ExportError(f"export: {'.'.join(path)} has dtype {arr.dtype}; expected float64, int64 or bool")


class _Builder:
    """Collects the struct members and writes the entry point's source that rebuilds each structure."""

    def __init__(self):
        self.fields: list[_Field] = []
        self.namespace: dict = {"carray": carray}
        self.lines: list[str] = []

    def _expr(self, obj, path, section):
        if isinstance(obj, tuple) and hasattr(obj, "_fields"):
            key = f"_T{len(self.namespace)}"
            self.namespace[key] = type(obj)
            parts = [self._expr(getattr(obj, f), path + (f,), section) for f in obj._fields]
            return f"{key}({', '.join(parts)})"
        ((_, arr, scalar),) = list(_leaves(obj, path))
        if arr.size == 0:  # no member (C has no empty arrays): an empty view of any pointer of the same type
            if arr.dtype != np.float64:
                raise ExportError(f"export: {'.'.join(path)} is an empty {arr.dtype} array; expected float64")
            return f"carray(qm_p, {tuple(int(s) for s in arr.shape)!r})"
        name = "_".join(path)
        arg = f"a{len(self.fields)}"
        self.fields.append(_Field(name, np.ascontiguousarray(arr).copy(), _ctype(path, arr), scalar, section))
        shape = "(1,)" if scalar else repr(tuple(int(s) for s in arr.shape))
        return f"carray({arg}, {shape})[0]" if scalar else f"carray({arg}, {shape})"

    def bind(self, var: str, obj, prefix: str, section: str, note: str = "") -> None:
        """``var = <obj rebuilt from struct members named prefix_...>`` in the entry point; ``note`` comments
        the first of its members in the header."""
        first = len(self.fields)
        self.lines.append(f"    {var} = {self._expr(obj, (prefix,), section)}")
        if note and len(self.fields) > first:
            self.fields[first] = dataclasses.replace(self.fields[first], note=note)

    def signature(self):
        P = {"double": types.CPointer(types.float64), "int64_t": types.CPointer(types.int64),
             "uint8_t": types.CPointer(types.boolean)}
        ptr = types.CPointer(types.float64)
        args = [P[f.ctype] for f in self.fields] + [types.float64, ptr, ptr, ptr, ptr, types.int32]
        return types.int32(*args)

    def source(self) -> str:
        args = ", ".join(f"a{i}" for i in range(len(self.fields)))
        body = "\n".join(self.lines)
        return (
            f"def t3kr_ctrl_entry({args}, t, qm_p, qref_p, qdref_p, qddref_p, first):\n{body}\n"
            "    n = tau.size\n"
            "    qm, qref, qdref, qddref = carray(qm_p, (n,)), carray(qref_p, (n,)), carray(qdref_p, (n,)), carray(qddref_p, (n,))\n"
            "    ok = SAMPLE(gains, state, cmodel, point, t, first != 0, qm, qdref, qref, qdref, qddref, payload, period, filt,\n"
            "                hist, v, e, ed, M, C, G, tau)\n"
            "    return 1 if ok else 0\n"
        )


@njit(cache=True)
def _t3kr_point(cmodel, q0, X0):
    """A T3KR controller model's evaluation point (scratch and pose warm start), built as the loop builds it."""
    return sk.t3kr_ctrl_begin(cmodel, q0, X0)


@njit(cache=True)
def _chain_point(cmodel, q0, P0):
    """A chain controller model's work (scratch and closure warm start), built as the loop builds it."""
    return sk.chain_ctrl_begin(cmodel, q0, P0)


def _model_of(controller, law):
    """``(cmodel, payload [kg], description, kind)`` of the controller's compiled model: a T3KR closed form
    (``"closed_form"``) or any loaded chain's :class:`~t3kr_pin.chain.compiled.ChainDynamics` (``"chain"``);
    ``cmodel`` None for a law without one."""
    if law.model_point == ModelPoint.NONE:
        return None, 0.0, "none", "closed_form"
    model = getattr(controller, "model", None)
    if isinstance(model, ChainDynamics):
        return model.data, float(model.payload), f"exact chain ({model.source})", "chain"
    form = getattr(model, "compiled_form", None)
    if form is None:
        raise ExportError(
            f"export: controller {getattr(controller, 'name', type(controller).__name__)}'s model {type(model).__name__} "
            "has no compiled form; the C export covers the T3KR closed-form models (codourey, exact) and any loaded "
            "chain's compiled dynamics (ChainDynamics)"
        )
    cf = form()
    return sk.ControllerModel(cf.geometry, cf.mass), float(cf.payload), str(getattr(model, "name", type(model).__name__)), "closed_form"


def _ir_module(disp, sig):
    """numba's LLVM module of the compiled entry point, reduced to it (all else internal, dead code gone), optimised."""
    import llvmlite.binding as ll

    cres = disp.overloads[sig.args]
    mod = ll.parse_assembly(cres.library.get_llvm_str())
    entry = cres.fndesc.mangled_name
    for fn in mod.functions:
        if not fn.is_declaration and fn.name != entry:
            fn.linkage = ll.Linkage.internal
    for gv in mod.global_variables:
        if not gv.is_declaration:
            gv.linkage = ll.Linkage.internal
    kernel = mod.get_function(entry)
    kernel.name = KERNEL_SYMBOL
    return mod


def _target_machine(cpu: str):
    import llvmlite.binding as ll

    target = ll.Target.from_default_triple()
    host = ll.get_host_cpu_name()
    # LLVM aborts the process on some unknown CPU names, so the name is checked against a list first
    choices = ["native", "generic", host] + (list(_X86_64_LEVELS) if target.triple.startswith("x86_64") else [])
    if cpu not in choices:
        raise ExportError(f"export: cpu = {cpu!r} is not a CPU the export emits for on {target.triple}; expected one of {choices}")
    if cpu == "native":
        name, features = host, ll.get_host_cpu_features().flatten()
    else:
        name, features = cpu, ""
    return target.create_target_machine(cpu=name, features=features, opt=3, reloc="pic", codemodel="default"), name


def _reduce(mod, tm) -> tuple[tuple[str, ...], list[str]]:
    """Optimise and strip ``mod`` for ``tm``; returns its external symbols (refusing any not allowed) and the
    kernel's parameter types."""
    import llvmlite.binding as ll

    mod.triple = tm.triple
    mod.data_layout = str(tm.target_data)
    pb = ll.create_pass_builder(tm, ll.create_pipeline_tuning_options(speed_level=3))
    pb.getModulePassManager().run(mod, pb)
    externals = sorted(fn.name for fn in mod.functions if fn.is_declaration and not fn.name.startswith("llvm."))
    bad = [s for s in externals if s not in _ALLOWED_EXTERNALS]
    if bad:
        raise ExportError(
            f"export: the compiled law still calls {bad} (numba's runtime or Python's); a law that allocates, raises or "
            f"calls Python cannot run without them. Expected only the C maths library: {sorted(_ALLOWED_EXTERNALS)}"
        )
    for gv in mod.global_variables:
        if " constant " not in str(gv).split("=", 1)[-1][:40]:
            raise ExportError(f"export: the compiled law keeps a writable global {gv.name!r}: two controllers could not run side by side")
    kernel = mod.get_function(KERNEL_SYMBOL)
    return tuple(externals), [str(a.type) for a in kernel.arguments]


def _object_externals(obj: bytes, ir_externals: tuple[str, ...]) -> tuple[str, ...]:
    """The object's undefined symbols (``nm -u``: LLVM lowers some intrinsics, e.g. ``llvm.cos``, to libm calls),
    checked against the C maths library; the IR's declarations when ``nm`` is missing."""
    import tempfile

    nm = shutil.which("nm")
    if nm is None:
        return ir_externals
    with tempfile.NamedTemporaryFile(suffix=".o") as f:
        f.write(obj)
        f.flush()
        proc = subprocess.run([nm, "-u", f.name], capture_output=True, text=True)
    if proc.returncode:
        return ir_externals
    names = tuple(sorted({line.split()[-1].split("@")[0] for line in proc.stdout.splitlines() if line.strip()}))
    bad = [n for n in names if n not in _ALLOWED_EXTERNALS]
    if bad:
        raise ExportError(f"export: the emitted object calls {bad}; expected only the C maths library: {sorted(_ALLOWED_EXTERNALS)}")
    return names


def export_controller(
    controller,
    out_dir,
    *,
    control_period: float,
    gear_ratio: float,
    joint_torque_limit: float,
    velocity_filter_cutoff: float = 0.0,
    pose_guess=None,
    start_angles=None,
    cpu: str = "native",
    provenance: dict | None = None,
) -> CExport:
    """Write ``controller``'s law, gains and model as a C99 library in ``out_dir``.

    Args:
        controller: A controller of :mod:`t3kr_pin.control` with a compiled law (PD, FFPD, PD+, CT,
            RISE, ERISE+, or your own :class:`~t3kr_pin.control.base.LawController`); a model-based one
            must carry a compiled model, which is baked in: a T3KR closed form (Codourey or the exact one) or any
            loaded chain's :class:`~t3kr_pin.chain.compiled.ChainDynamics` (its closure warm-started at home).
        out_dir: The folder to write (created; existing files of the same names are replaced).
        control_period: The sampling period ``T`` [s] the rate estimate divides by (0.4 ms in the paper).
        gear_ratio: The reduction ratio ``N`` (motor torque = joint torque / N), documented in the header.
        joint_torque_limit: The joint-side torque limit [N·m] the plant saturates at (documented; the
            law itself does not saturate, as in the simulator).
        velocity_filter_cutoff: Cut-off [Hz] of the first-order filter on the rate estimate (0: none),
            as :class:`~t3kr_pin.params.PlantParams` sets it.
        pose_guess: The TCP pose ``(x, y, z, ψ)`` [m, rad] (base frame) the first forward kinematics
            starts from, near where the robot starts; required for a model-based law on the T3KR (the CLI
            passes the scenario's home). Later steps start from the last pose. For a chain: its closed tree
            configuration (nq,) (default the model's home).
        start_angles: Joint angles [rad] at ``pose_guess``: the example program holds them (default zeros; a
            chain's home).
        cpu: LLVM CPU of the object: ``"native"`` (this machine's, the default), ``"generic"``, this
            machine's CPU name, or on x86-64 a micro-architecture level (``"x86-64"`` … ``"x86-64-v4"``).
            The LLVM IR is written too, to emit the object for another target.
        provenance: Extra facts for ``export.json`` (scenario, gains file...).

    Returns:
        A :class:`CExport`.

    Raises:
        ExportError: the controller has no compiled law, its model no compiled T3KR form, or the
            compiled law needs anything beyond the C maths library.
    """
    spec = controller.compiled_law() if hasattr(controller, "compiled_law") else None
    cname = getattr(controller, "name", type(controller).__name__)
    if spec is None:
        raise ExportError(f"export: controller {cname} has no compiled law (a Python-only controller cannot be exported)")
    if not (np.isfinite(control_period) and control_period > 0):
        raise ExportError(f"export: control_period = {control_period!r} s; expected a positive period")
    law, gains = spec
    arrays = [a for _, a, scalar in _leaves(gains, ("gains",)) if not scalar]
    model = getattr(controller, "model", None)
    n = model.n if model is not None else (arrays[0].shape[0] if arrays else 0)
    if n < 1:
        raise ExportError(f"export: controller {cname}'s joint count is unknown (no model and no per-joint gain)")
    cmodel, payload, model_name, kind = _model_of(controller, law)
    b = _Builder()
    b.bind("gains", gains, "gains", "gains", f"the law's {type(gains).__name__}")
    if cmodel is not None and kind == "chain":
        P0 = np.asarray(controller.model.home_tree if pose_guess is None else pose_guess, dtype=float)
        if P0.shape != (cmodel.nq,) or not np.isfinite(P0).all():
            raise ExportError(f"export: pose_guess = {pose_guess!r}; expected the chain's closed tree configuration ({cmodel.nq} values)")
        q0 = controller.model.home if start_angles is None else np.asarray(start_angles, dtype=float)
        b.bind("cmodel", cmodel, "model", "model", "the chain's arrays (t3kr_pin.chain.kernels.ChainData, SI units)")
        b.bind("point", _chain_point(cmodel, np.asarray(q0, dtype=float), P0), "point", "state",
               "the closure's warm start and scratch (t3kr_pin.chain.kernels.ChainWork)")
        # the whole work starts as built: the closed configuration, its kinematics and the validity flags
        b.fields = [dataclasses.replace(f, initial=True) if f.name.startswith("point_") else f for f in b.fields]
        start_angles = q0
    elif cmodel is not None:
        if pose_guess is None:
            raise ExportError(f"export: controller {cname} evaluates a model: give pose_guess, the TCP pose (x, y, z, psi) [m, rad] near the start")
        X0 = np.asarray(pose_guess, dtype=float)
        if X0.shape != (4,) or not np.isfinite(X0).all():
            raise ExportError(f"export: pose_guess = {pose_guess!r}; expected 4 finite values (x, y, z [m], psi [rad])")
        b.bind("cmodel", cmodel, "model", "model", "closed-form T3KR: geometry [m, rad], mass constants [kg, kg m^2, m/s^2]")
        b.bind("point", _t3kr_point(cmodel, np.zeros(n), X0), "point", "state", "the model's scratch (kinematics, Jacobians)")
        b.fields = [dataclasses.replace(f, note="the pose [m, rad] its forward kinematics starts from: the last one", initial=True)
                    if f.name == "point_X" else f for f in b.fields]
    else:
        b.lines.append("    cmodel = 0.0\n    point = 0.0")
    b.bind("state", np.zeros(law.state_length(n)), "law_state", "state", "the law's state vector")
    b.bind("hist", np.zeros((2, n)), "est_hist", "state", "the two previous measured angles [rad]")
    b.bind("v", np.zeros(n), "est_rate", "state", "the estimated rate [rad/s]")
    q_start = np.zeros(n) if start_angles is None else np.asarray(start_angles, dtype=float)
    if q_start.shape != (n,) or not np.isfinite(q_start).all():
        raise ExportError(f"export: start_angles = {start_angles!r}; expected {n} finite joint angles [rad]")
    filt = 0.0 if not velocity_filter_cutoff else float(1.0 - np.exp(-2.0 * np.pi * velocity_filter_cutoff * control_period))
    b.bind("payload", float(payload), "payload", "configuration", "the carried payload the model assumes [kg]")
    b.bind("period", float(control_period), "period", "configuration", "the control period T [s]")
    b.bind("filt", filt, "rate_filter", "configuration", "the rate filter's weight 1 - exp(-2 pi f_c T) (0: none)")
    for var, shape in (("e", (n,)), ("ed", (n,)), ("M", (n, n)), ("C", (n, n)), ("G", (n,))):
        b.bind(var, np.zeros(shape), f"scratch_{var}", "scratch")
    b.bind("tau", np.zeros(n), "tau", "output", "the last commanded joint torque [N m]")
    src = b.source()
    sample = sk.control_sample_for(law.step, law.model_point, kind)
    ns = dict(b.namespace, SAMPLE=sample)
    t0 = time.perf_counter()
    exec(compile(src, f"<t3kr export {cname}>", "exec"), ns)
    sig = b.signature()
    disp = njit(sig, error_model="numpy", fastmath=FASTMATH, cache=False)(ns["t3kr_ctrl_entry"])
    tm, cpu_name = _target_machine(cpu)
    mod = _ir_module(disp, sig)
    externals, params = _reduce(mod, tm)
    expected = ["ptr", "ptr"] + ["ptr"] * len(b.fields) + ["double"] + ["ptr"] * 4 + ["i32"]
    if params != expected:
        raise ExportError(f"export: numba's compiled entry point takes ({', '.join(params)}); the C wrapper passes ({', '.join(expected)})")
    obj = tm.emit_object(mod)
    externals = _object_externals(obj, externals)
    seconds = time.perf_counter() - t0
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    facts = {
        "controller": cname, "law": law.step.py_func.__name__, "model": model_name, "dof": n,
        "control_period_s": control_period, "gear_ratio": gear_ratio, "joint_torque_limit_Nm": joint_torque_limit,
        "velocity_filter_cutoff_Hz": velocity_filter_cutoff, "start_angles_rad": q_start.tolist(), "cpu": cpu_name, "externals": list(externals),
        "exported": datetime.now(UTC).isoformat(timespec="seconds"), **(provenance or {}),
    }
    files = {
        "t3kr_ctrl_kernel.o": obj,
        "t3kr_ctrl_kernel.ll": str(mod),
        "t3kr_ctrl.h": _header(b.fields, facts),
        "t3kr_ctrl.c": _wrapper(b.fields, facts),
        "example.c": _EXAMPLE,
        "bench.c": _BENCH,
        "Makefile": _MAKEFILE.replace("@CFLAGS@", C_FLAGS),
        "README.md": _readme(facts),
        "export.json": json.dumps(facts, indent=2) + "\n",
    }
    for name, content in files.items():
        (out / name).write_bytes(content if isinstance(content, bytes) else content.encode())
    size = sum(f.values.size for f in b.fields)
    return CExport(out, tuple(files), cname, facts["law"], model_name, size, seconds, cpu_name, externals)


def build(directory, targets=("lib", "example", "bench"), cc: str | None = None) -> Path:
    """Build an export with the system C compiler (its Makefile); returns the folder.

    Args:
        directory: The export's folder.
        targets: The Makefile's targets: ``lib`` (``libt3kr_ctrl.a`` and ``.so``), ``example``, ``bench``.
        cc: The C compiler (default ``cc``, else ``gcc`` or ``clang`` on the ``PATH``).

    Raises:
        ExportError: no C compiler or ``make`` on the machine, or the build failed (its output in the message).
    """
    directory = Path(directory)
    cc = cc or shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None or shutil.which("make") is None:
        raise ExportError("export: building needs a C compiler (cc) and make; install them (e.g. apt install build-essential)")
    proc = subprocess.run(["make", "-s", "-C", str(directory), f"CC={cc}", *targets], capture_output=True, text=True)
    if proc.returncode:
        raise ExportError(f"export: make in {directory} failed:\n{proc.stdout}{proc.stderr}")
    return directory


# ---- generated C ------------------------------------------------------------------------------
def _c_number(x) -> str:
    x = float(x)
    if np.isnan(x):
        return "NAN"
    if np.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return x.hex() if x != int(x) or abs(x) >= 2**53 else f"{x:.1f}"


def _member(f: _Field) -> str:
    dims = "" if f.scalar else "".join(f"[{s}]" for s in f.values.shape)
    return f"{f.ctype} {f.name}{dims};"


_SECTIONS = {
    "gains": "Gains of the law (joint side; a feedback scale equal to the gear ratio puts them on the motor side)",
    "model": "The controller's model (closed-form T3KR)",
    "configuration": "Configuration: set before reset if it changes",
    "state": "State: set by reset, advanced by step",
    "scratch": "Scratch: written by every step, meaningless between calls",
    "output": "Output",
}


def _header(fields: list[_Field], facts: dict) -> str:
    n = facts["dof"]
    lines, section = [], None
    for f in fields:
        if f.section != section:
            section = f.section
            lines.append(f"    /* ---- {_SECTIONS[section]} ---- */")
        lines.append(f"    {_member(f):<40} /* {f.note} */" if f.note else f"    {_member(f)}")
    members = "\n".join(lines)
    return f"""/* t3kr_ctrl.h: the {facts['controller']} controller ({facts['law']}, model: {facts['model']}) exported by t3kr-pin.
 *
 * Units, joint side (after the reduction gear): angles [rad], rates [rad/s], accelerations [rad/s^2],
 * torques [N m], time [s]. Gear ratio N = {facts['gear_ratio']:g}: the motor torque is tau / N. The plant saturates
 * at +-{facts['joint_torque_limit_Nm']:g} N m joint side; the law itself does not (tau is what SimResult.tau_cmd records).
 * Control period T = {facts['control_period_s'] * 1e3:g} ms: call t3kr_ctrl_step once per period; the rate is estimated from
 * the measured angles by the three-point backward difference (3 q_k - 4 q_k-1 + q_k-2) / (2 T){', then filtered' if facts['velocity_filter_cutoff_Hz'] else ''}.
 *
 * No allocation, no global state: each t3kr_ctrl is self-contained (two may run side by side),
 * t3kr_ctrl_step is reentrant on distinct structs. Not thread-safe on one struct.
 */
#ifndef T3KR_CTRL_H
#define T3KR_CTRL_H

#include <stdint.h>

#define T3KR_CTRL_DOF {n}
#define T3KR_CTRL_PERIOD {facts['control_period_s']!r} /* [s] */
#define T3KR_CTRL_GEAR_RATIO {facts['gear_ratio']!r}
#define T3KR_CTRL_JOINT_TORQUE_LIMIT {facts['joint_torque_limit_Nm']!r} /* [N m], joint side */
/* The joint angles [rad] the export started from (the scenario's home): what example.c holds. */
#define T3KR_CTRL_START_ANGLES {{{", ".join(repr(float(x)) for x in facts['start_angles_rad'])}}}

/* Return codes of t3kr_ctrl_reset and t3kr_ctrl_step. */
enum {{
    T3KR_CTRL_OK = 0,
    T3KR_CTRL_MODEL_FAILED = 1,     /* the model's forward kinematics did not converge: tau keeps the last command; stop */
    T3KR_CTRL_NONFINITE_TORQUE = 2, /* the law's torque is not finite: stop */
    T3KR_CTRL_INTERNAL_ERROR = 3    /* the compiled kernel reported an error (not expected: it raises nothing) */
}};

/* A plain struct: gains, model, law and estimator state. Fill it with t3kr_ctrl_init. */
typedef struct t3kr_ctrl {{
{members}
}} t3kr_ctrl;

/* The exported gains and model, state cleared. */
void t3kr_ctrl_init(t3kr_ctrl *c);

/* Start at time t0 [s] from the measured angles q_meas [rad], the robot moving at the reference rate qd_ref
 * (the estimator's history is extrapolated backwards at that rate) and the law's state initialised; computes
 * the torque at t0 (read it with t3kr_ctrl_torque). Returns a T3KR_CTRL_ code. */
int t3kr_ctrl_reset(t3kr_ctrl *c, double t0, const double q_meas[{n}], const double q_ref[{n}], const double qd_ref[{n}],
                    const double qdd_ref[{n}]);

/* One control period at time t [s]: measured angles q_meas [rad], reference angles, rates and accelerations;
 * writes the commanded joint torque tau [N m]. Returns a T3KR_CTRL_ code. */
int t3kr_ctrl_step(t3kr_ctrl *c, double t, const double q_meas[{n}], const double q_ref[{n}], const double qd_ref[{n}],
                   const double qdd_ref[{n}], double tau[{n}]);

/* The last commanded joint torque [N m] (after reset: the torque at t0). */
void t3kr_ctrl_torque(const t3kr_ctrl *c, double tau[{n}]);

/* The controller's name ("{facts['controller']}") and sizeof(t3kr_ctrl) (for bindings). */
const char *t3kr_ctrl_name(void);
unsigned long t3kr_ctrl_size(void);

#endif /* T3KR_CTRL_H */
"""


def _initializer(f: _Field) -> str:
    """The C initialiser of a member: a number, or nested braces in row-major order."""
    number = _c_number if f.ctype == "double" else (lambda x: str(int(x)))

    def nest(a):
        return number(a) if np.ndim(a) == 0 else "{" + ", ".join(nest(x) for x in a) + "}"

    return number(f.values[0]) if f.scalar else nest(f.values)


def _wrapper(fields: list[_Field], facts: dict) -> str:
    n = facts["dof"]
    args = ", ".join(("&c->" + f.name) if f.scalar else (f"&c->{f.name}" + "[0]" * f.values.ndim) for f in fields)
    protos = ", ".join(f"{f.ctype} *" for f in fields)
    init = "\n".join(f"    .{f.name} = {_initializer(f)}," for f in fields if f.section in ("gains", "model", "configuration") or f.initial)
    return f"""/* t3kr_ctrl.c: the C interface of the exported {facts['controller']} controller (generated by t3kr-pin; do not edit).
 * The law itself is t3kr_ctrl_kernel.o: the simulator's compiled controller sample, emitted by LLVM. */
#include "t3kr_ctrl.h"

#include <math.h>
#include <stddef.h>

/* numba's internal calling convention: status, return value, exception information, then the arguments. */
extern int32_t {KERNEL_SYMBOL}(int32_t *ok, void **exc, {protos}, double t, const double *q_meas,
                                const double *q_ref, const double *qd_ref, const double *qdd_ref, int32_t first);

static const t3kr_ctrl initial = {{
{init}
}};

void t3kr_ctrl_init(t3kr_ctrl *c) {{ *c = initial; }}

static int run(t3kr_ctrl *c, double t, const double *q_meas, const double *q_ref, const double *qd_ref,
               const double *qdd_ref, int32_t first) {{
    int32_t ok = 0;
    void *exc = NULL;
    int j;
    if ({KERNEL_SYMBOL}(&ok, &exc, {args}, t, q_meas, q_ref, qd_ref, qdd_ref, first) != 0) return T3KR_CTRL_INTERNAL_ERROR;
    if (!ok) return T3KR_CTRL_MODEL_FAILED;
    for (j = 0; j < {n}; ++j)
        if (!isfinite(c->tau[j])) return T3KR_CTRL_NONFINITE_TORQUE;
    return T3KR_CTRL_OK;
}}

int t3kr_ctrl_reset(t3kr_ctrl *c, double t0, const double q_meas[{n}], const double q_ref[{n}], const double qd_ref[{n}],
                    const double qdd_ref[{n}]) {{
    return run(c, t0, q_meas, q_ref, qd_ref, qdd_ref, 1);
}}

int t3kr_ctrl_step(t3kr_ctrl *c, double t, const double q_meas[{n}], const double q_ref[{n}], const double qd_ref[{n}],
                   const double qdd_ref[{n}], double tau[{n}]) {{
    int status = run(c, t, q_meas, q_ref, qd_ref, qdd_ref, 0);
    t3kr_ctrl_torque(c, tau);
    return status;
}}

void t3kr_ctrl_torque(const t3kr_ctrl *c, double tau[{n}]) {{
    int j;
    for (j = 0; j < {n}; ++j) tau[j] = c->tau[j];
}}

const char *t3kr_ctrl_name(void) {{ return "{facts['controller']}"; }}

unsigned long t3kr_ctrl_size(void) {{ return (unsigned long)sizeof(t3kr_ctrl); }}
"""


_MAKEFILE = """# Builds the exported controller: libt3kr_ctrl.a, libt3kr_ctrl.so, the example and the timing program.
CC ?= cc
CFLAGS ?= @CFLAGS@
LDLIBS = -lm

all: lib example bench
lib: libt3kr_ctrl.a libt3kr_ctrl.so

t3kr_ctrl.o: t3kr_ctrl.c t3kr_ctrl.h
\t$(CC) $(CFLAGS) -c t3kr_ctrl.c -o $@

libt3kr_ctrl.a: t3kr_ctrl.o t3kr_ctrl_kernel.o
\tar rcs $@ $^

libt3kr_ctrl.so: t3kr_ctrl.o t3kr_ctrl_kernel.o
\t$(CC) -shared -o $@ $^ $(LDLIBS)

example: example.c libt3kr_ctrl.a
\t$(CC) $(CFLAGS) -o $@ example.c libt3kr_ctrl.a $(LDLIBS)

bench: bench.c libt3kr_ctrl.a
\t$(CC) $(CFLAGS) -D_POSIX_C_SOURCE=199309L -o $@ bench.c libt3kr_ctrl.a $(LDLIBS)

clean:
\trm -f t3kr_ctrl.o libt3kr_ctrl.a libt3kr_ctrl.so example bench

.PHONY: all lib clean
"""

_EXAMPLE = """/* example.c: hold the start angles for 1 s, the robot at rest there; print the torque every 0.1 s.
 * At rest on the reference, the feedback is zero: a model-based law commands its model's gravity torque. */
#include <stdio.h>

#include "t3kr_ctrl.h"

int main(void) {
    t3kr_ctrl c;
    double q[T3KR_CTRL_DOF] = T3KR_CTRL_START_ANGLES, qd[T3KR_CTRL_DOF] = {0}, qdd[T3KR_CTRL_DOF] = {0};
    double tau[T3KR_CTRL_DOF];
    int k, j, status;
    t3kr_ctrl_init(&c);
    status = t3kr_ctrl_reset(&c, 0.0, q, q, qd, qdd); /* measured = reference */
    for (k = 1; status == T3KR_CTRL_OK && k <= 2500; ++k) {
        status = t3kr_ctrl_step(&c, k * T3KR_CTRL_PERIOD, q, q, qd, qdd, tau);
        if (k % 250 == 0) {
            printf("t = %.3f s  tau =", k * T3KR_CTRL_PERIOD);
            for (j = 0; j < T3KR_CTRL_DOF; ++j) printf(" %+.6f", tau[j]);
            printf(" N m\\n");
        }
    }
    if (status != T3KR_CTRL_OK) fprintf(stderr, "%s: status %d\\n", t3kr_ctrl_name(), status);
    return status;
}
"""

_BENCH = """/* bench.c: time t3kr_ctrl_step over N calls (default 1e6) on a moving reference: p50, p99, p99.99, max [us];
 * then as many empty intervals (two clock reads), whose max is the machine's interruptions, not the code.
 * Memory is locked and the thread asks for SCHED_FIFO, as a real-time loop would (it says whether it got it);
 * 10^4 untimed calls come first. */
#include <math.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/mman.h>
#include <time.h>

#include "t3kr_ctrl.h"

static int cmp(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* the reference and measurement of call k: 1 Hz, 0.05 rad about the start angles, 10 urad of measurement wobble */
static void sample(long k, double *t, double *q, double *qd, double *qdd, double *meas) {
    static const double q0[T3KR_CTRL_DOF] = T3KR_CTRL_START_ANGLES;
    double w = 2.0 * 3.141592653589793;
    int j;
    *t = (k % 2500) * T3KR_CTRL_PERIOD;
    for (j = 0; j < T3KR_CTRL_DOF; ++j) {
        q[j] = q0[j] + 0.05 * sin(w * *t + j);
        qd[j] = 0.05 * w * cos(w * *t + j);
        qdd[j] = -0.05 * w * w * sin(w * *t + j);
        meas[j] = q[j] + 1e-5 * cos(7.0 * k + j);
    }
}

int main(int argc, char **argv) {
    long n = argc > 1 ? atol(argv[1]) : 1000000L, k, m = 0;
    double *dt = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1)), sink = 0.0, tau[T3KR_CTRL_DOF] = {0};
    double *empty = malloc(sizeof(double) * (size_t)(n > 0 ? n : 1));
    long over = 0, over_empty = 0;
    struct sched_param sp;
    int fifo, r;
    t3kr_ctrl c;
    if (!dt || !empty || n < 1) return 2;
    mlockall(MCL_CURRENT | MCL_FUTURE);
    sp.sched_priority = 80;
    fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
    t3kr_ctrl_init(&c);
    for (k = -10000; k < n; ++k) { /* every 2500 calls (1 s) a reset; the first 10^4 calls are not timed */
        double t, q[T3KR_CTRL_DOF], qd[T3KR_CTRL_DOF], qdd[T3KR_CTRL_DOF], meas[T3KR_CTRL_DOF], t0, t1;
        sample(k + 10000, &t, q, qd, qdd, meas);
        if ((k + 10000) % 2500 == 0) {
            if (t3kr_ctrl_reset(&c, t, meas, q, qd, qdd) != T3KR_CTRL_OK) return 1;
            continue;
        }
        t0 = now();
        r = t3kr_ctrl_step(&c, t, meas, q, qd, qdd, tau);
        t1 = now();
        if (r != T3KR_CTRL_OK) return 1;
        if (k >= 0) dt[m++] = t1 - t0;
        sink += tau[0];
    }
    /* the machine's own interruptions: the same number of empty intervals (two clock reads), timed alike */
    for (k = 0; k < m; ++k) {
        double t0 = now();
        empty[k] = now() - t0;
    }
    qsort(dt, (size_t)m, sizeof(double), cmp);
    qsort(empty, (size_t)m, sizeof(double), cmp);
    for (k = 0; k < m; ++k) over += dt[k] > 50e-6;
    for (k = 0; k < m; ++k) over_empty += empty[k] > 50e-6;
    printf("%s: %ld steps: p50 %.3f us, p99 %.3f us, p99.99 %.3f us, max %.3f us, %ld over 50 us "
           "(%s; checksum %.6g)\\n", t3kr_ctrl_name(), m, 1e6 * dt[m / 2], 1e6 * dt[(long)(0.99 * m)],
           1e6 * dt[(long)(0.9999 * m)], 1e6 * dt[m - 1], over, fifo ? "SCHED_FIFO" : "normal scheduling", sink);
    printf("empty interval: p50 %.3f us, p99.99 %.3f us, max %.3f us, %ld over 50 us\\n", 1e6 * empty[m / 2],
           1e6 * empty[(long)(0.9999 * m)], 1e6 * empty[m - 1], over_empty);
    free(empty);
    free(dt);
    return 0;
}
"""


def _readme(facts: dict) -> str:
    return f"""# {facts['controller']} controller, exported by t3kr-pin

The law `{facts['law']}` with the gains and model (`{facts['model']}`) it was exported with, as C99:

- `t3kr_ctrl.h`: the interface (units, the control period {facts['control_period_s'] * 1e3:g} ms, the gear ratio {facts['gear_ratio']:g}).
- `t3kr_ctrl.c`: the struct's initial values, reset and step.
- `t3kr_ctrl_kernel.o`: the law, compiled for `{facts['cpu']}` by LLVM from the simulator's own numba function;
  `t3kr_ctrl_kernel.ll` is its LLVM IR, to emit it for another target:
  `llc -O3 -filetype=obj -relocation-model=pic -mtriple=<triple> t3kr_ctrl_kernel.ll -o t3kr_ctrl_kernel.o`.
- `example.c`, `bench.c`: a minimal loop, and a timing program (`./bench 1000000`).

```
make            # libt3kr_ctrl.a, libt3kr_ctrl.so, example, bench (needs only a C compiler and libm)
./example
```

In your real-time loop, once per period:

```c
t3kr_ctrl c;
t3kr_ctrl_init(&c);
t3kr_ctrl_reset(&c, t0, q_meas, q_ref, qd_ref, qdd_ref);
/* every period */
if (t3kr_ctrl_step(&c, t, q_meas, q_ref, qd_ref, qdd_ref, tau) != T3KR_CTRL_OK) {{ /* stop the robot */ }}
```

`export.json` records what was exported and from what.
"""
