"""Base class of the orbatt FMU slaves: ports from a table, units, errors."""
import math
import threading
from operator import itemgetter
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Status
from pythonfmu.variables import Boolean, Real

from orbatt_core import CoreError, __version__ as CORE_VERSION
from orbatt_core.interfaces import MODELS, output_dependencies
from orbatt_core.ranges import check_parameters
from orbatt_core.units import unit_exponents

_CAUSALITY = {"parameter": Fmi2Causality.parameter, "input": Fmi2Causality.input,
              "output": Fmi2Causality.output}
_VARIABILITY = {"fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable,
                "continuous": Fmi2Variability.continuous, "discrete": Fmi2Variability.discrete}


class UnitReal(Real):
    """pythonfmu ``Real`` that also writes the ``unit`` attribute (pythonfmu has none)."""

    def __init__(self, name, unit="", **kwargs):
        super().__init__(name, **kwargs)
        self.unit = unit

    def to_xml(self):
        node = super().to_xml()
        if self.unit:
            node.find("Real").set("unit", self.unit)
        return node


#: the PortSlave created last in each thread, for the FMU's life-cycle library to take
#: (fmu_sources/native/lifecycle.c: its fast path calls this object's get_real, set_real and
#: do_step directly; pythonfmu creates the object in the thread that calls fmi2Instantiate)
_created = threading.local()


def _claim():
    """The PortSlave this thread created last (None if none), forgotten once taken."""
    slave = getattr(_created, "slave", None)
    _created.slave = None
    return slave


class PortSlave(Fmi2Slave):
    """An FMU slave whose variables come from a port table.

    Subclasses set ``PORTS`` (a tuple of :class:`orbatt_core.interfaces.Port`),
    ``MODEL_DESCRIPTION`` and implement :meth:`setup` (called at the end of
    initialisation), :meth:`advance` (one communication step) and, for
    direct-feedthrough models, :meth:`compute` (outputs from inputs, called
    lazily when an output is read after an input changed).
    """
    PORTS = ()
    MODEL_DESCRIPTION = ""
    #: True when outputs depend directly on inputs (computed when read).
    FEEDTHROUGH = False
    #: Names of output vectors computed by :meth:`compute_lazy` only when read.
    LAZY_OUTPUTS = ()
    #: The model's kernel (optional): a class with ``__slots__`` whose instance, :attr:`kernel` (made
    #: with the slave), holds what the model's step or outputs need and has ``step(t, h, x)`` (a
    #: stateful model: advance from t to t + h [s] with the inputs ``x`` held, return the outputs at
    #: t + h) or ``outputs(x)`` (a :attr:`FEEDTHROUGH` model: the outputs from the inputs ``x``;
    #: called again with the same inputs it gives the same outputs). ``x`` has one entry per name
    #: of :attr:`KERNEL_INPUTS` (a tuple of 3 for a vector ``name[1..3]``, the value of a scalar),
    #: the result one per name of :attr:`KERNEL_OUTPUTS` (a tuple of 3 for a vector, a number).
    #: The slave's :meth:`advance` is then ``self.put_kernel_outputs(self.kernel.step(t, h,
    #: self.kernel_inputs()))`` (or its :meth:`compute` the same with ``outputs``), and the FMU's
    #: life-cycle library calls the kernel itself (:meth:`_kernel`).
    #: Slots, because the slave's own attributes are many: read in the slave, each costs a
    #: dictionary lookup that Python does not specialise (about 300 instructions per read).
    KERNEL = None
    KERNEL_INPUTS = ()
    KERNEL_OUTPUTS = ()

    author = "orbatt developers"
    license = "MIT"
    version = CORE_VERSION

    def __init_subclass__(cls, **kwargs):
        """A slave of a project model names it once, as its class name (which pythonfmu makes the
        FMU's model name): its ``PORTS`` and ``MODEL_DESCRIPTION`` come from that model's registry
        entry (:data:`orbatt_core.interfaces.MODELS`) unless the class sets them itself, as a
        model outside the registry must."""
        super().__init_subclass__(**kwargs)
        spec = MODELS.get(cls.__name__)
        if spec is not None:
            if "PORTS" not in cls.__dict__:
                cls.PORTS = spec.ports
            if "MODEL_DESCRIPTION" not in cls.__dict__:
                cls.MODEL_DESCRIPTION = spec.description

    def check_parameters(self):
        """Check the parameter values against the ranges of the model named by the class
        (:func:`orbatt_core.ranges.check_parameters`); raises ``ParameterError``."""
        check_parameters(type(self).__name__, self.PORTS, self.v)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.MODEL_DESCRIPTION
        self.v = [p.start for p in self.PORTS]
        self.index = {p.name: i for i, p in enumerate(self.PORTS)}
        self._dirty = True
        self._ready = False
        self._failed = None
        self._init_failed = None
        self._in_init = False
        self._vec_ix = {}      # name -> itemgetter of name[1..3]
        self._put_ix = {}      # name -> where put() writes it (see _slot)
        self._block_ix = {}    # tuple of names -> slice put_block() writes, or None (see _block)
        self._runs = {}        # tuple of value references -> slice or None (see _run)
        # outputs computed only when read (LAZY_OUTPUTS vector names), e.g. diagnostics
        self._lazy_vrs = frozenset(i for i, p in enumerate(self.PORTS)
                                   if p.name.split("[")[0] in self.LAZY_OUTPUTS)
        self._lazy_stale = True
        self._output_vrs = frozenset(i for i, p in enumerate(self.PORTS) if p.causality == "output")
        # all output values as one tuple in one C call (the first index twice: itemgetter
        # of a single index would return the bare value)
        outs = sorted(self._output_vrs)
        self._outputs_of = itemgetter(*outs, *outs[:1]) if outs else (lambda v: ())
        self._output_list = tuple(outs)     # the indices of _outputs_of's values, in order
        self._kernel_in = tuple(self._refs((n,)) for n in self.KERNEL_INPUTS)      # per name, its refs
        self._kernel_out = tuple(self._refs((n,)) for n in self.KERNEL_OUTPUTS)
        self._kernel_in_of = tuple(itemgetter(*g) for g in self._kernel_in)    # a 3-tuple, or a value
        self.kernel = self.KERNEL() if self.KERNEL is not None else None
        for i, p in enumerate(self.PORTS):
            kw = dict(causality=_CAUSALITY[p.causality],
                      variability=_VARIABILITY[p.effective_variability],
                      description=p.description,
                      getter=(lambda i=i: self.v[i]),
                      setter=(None if p.causality == "output" else (lambda x, i=i: self._set(i, x))))
            if p.causality == "output":
                kw["initial"] = Fmi2Initial.exact
            if p.type == "Boolean":
                self.register_variable(Boolean(p.name, start=p.start, **kw))
            else:
                self.register_variable(UnitReal(p.name, unit=p.unit, start=p.start, **kw))
        _created.slave = self

    # ------------------------------------------------------------ helpers
    def _refs(self, names):
        """The value references of ``names`` (vectors of three or scalars), in order."""
        out = []
        for name in names:
            out += [self.index[name]] if name in self.index else [self.index[f"{name}[{n}]"] for n in (1, 2, 3)]
        return tuple(out)

    def kernel_inputs(self):
        """The kernel's ``x``: per name of :attr:`KERNEL_INPUTS`, a tuple of 3 or a value."""
        v = self.v
        return tuple(get(v) for get in self._kernel_in_of)

    def put_kernel_outputs(self, values):
        """Store a kernel's result, one entry per name of :attr:`KERNEL_OUTPUTS` (:meth:`put`)."""
        names = self.KERNEL_OUTPUTS
        if len(values) != len(names):
            raise CoreError(f"the kernel gave {len(values)} values for the {len(names)} outputs "
                            f"{', '.join(names)}")
        for name, value in zip(names, values):
            self.put(name, value)

    def vec(self, name):
        """Tuple of the values of ``name[1..3]``."""
        try:
            return self._vec_ix[name](self.v)
        except KeyError:
            self._vec_ix[name] = itemgetter(*(self.index[f"{name}[{n}]"] for n in (1, 2, 3)))
            return self._vec_ix[name](self.v)

    def vecs(self, *names):
        """Tuples of the values of ``name[1..3]`` for each of ``names``, read in one C call.

        ``a, b = self.vecs("a", "b")`` is ``a, b = self.vec("a"), self.vec("b")``
        for the hot paths (the inputs of a step or of an evaluation).
        """
        try:
            get = self._vec_ix[names]
        except KeyError:
            get = self._vec_ix[names] = itemgetter(*(self.index[f"{n}[{k}]"] for n in names for k in (1, 2, 3)))
        it = iter(get(self.v))
        return zip(it, it, it)          # consecutive groups of three

    def mat(self, name):
        """3×3 tuple of rows of ``name[i,j]``."""
        ix = self.index
        return tuple(tuple(self.v[ix[f"{name}[{i},{j}]"]] for j in (1, 2, 3)) for i in (1, 2, 3))

    def put(self, name, values):
        """Write values to ``name[1..3]`` (or to a scalar when ``values`` is a float)."""
        try:
            slot = self._put_ix[name]
        except KeyError:
            slot = self._put_ix.setdefault(name, self._slot(name))
        if slot.__class__ is slice:
            # hot path: a 3-tuple from the core in one slice assignment (a slice assignment
            # of any other length would resize the list)
            if values.__class__ is not tuple or len(values) != 3:
                values = [float(values[0]), float(values[1]), float(values[2])]
            self.v[slot] = values
        elif slot.__class__ is int:
            self.v[slot] = float(values)
        else:
            v = self.v
            for i, x in zip(slot, values):
                v[i] = float(x)

    def put_block(self, names, values):
        """Write ``values``: the values of ``names`` (vectors of three or scalars), one after the other.

        ``self.put_block(("sigma", "omega"), sigma + omega)`` is ``self.put("sigma", sigma);
        self.put("omega", omega)`` in one list slice assignment when the ports of ``names`` are
        consecutive and ``values`` is a tuple of the right length (the hot path: a step's
        outputs); otherwise one :meth:`put` per name.
        """
        try:
            where = self._block_ix[names]
        except KeyError:
            where = self._block_ix.setdefault(names, self._block(names))
        if where is not None and values.__class__ is tuple and len(values) == where.stop - where.start:
            self.v[where] = values
            return
        k = 0
        for name in names:
            if name in self.index:
                self.put(name, values[k])
                k += 1
            else:
                self.put(name, values[k:k + 3])
                k += 3

    def _block(self, names):
        """slice(a, b) when the ports of ``names`` (in order) are a, a+1, …, b−1, else None."""
        ix = self._refs(names)
        return slice(ix[0], ix[0] + len(ix)) if ix == tuple(range(ix[0], ix[0] + len(ix))) else None

    def _slot(self, name):
        """Where ``put`` writes ``name``: a slice for contiguous ``name[1..3]``, the index of a scalar, or the 3 indices."""
        if name in self.index:
            return self.index[name]
        i, j, k = (self.index[f"{name}[{n}]"] for n in (1, 2, 3))
        return slice(i, i + 3) if (j, k) == (i + 1, i + 2) else (i, j, k)

    def _set(self, i, x):
        self.v[i] = x
        self._dirty = True

    # ------------------------------------------------------------ to override
    def setup(self):
        """Build derived quantities from parameters (end of initialisation)."""

    def compute(self):
        """Outputs from the current inputs (direct feedthrough models)."""

    def advance(self, t, h):
        """Advance the internal state from t to t + h [s]."""

    def compute_lazy(self):
        """Outputs listed in LAZY_OUTPUTS, from the current state."""

    # ------------------------------------------------------------ FMI life cycle
    # No exception may leave a method called by pythonfmu: pythonfmu 0.7's
    # PySlaveInstance::handle_py_exception releases the slave's class, instance and
    # log queue (cleanPyObject) and the destructor releases them again, which corrupts
    # the host interpreter (later segfaults in any FMU of the process). Errors are
    # logged with fmi2Error status and reported through do_step's return value.
    def _fail(self, exc):
        what = exc if isinstance(exc, CoreError) else f"internal error {type(exc).__name__}: {exc}"
        msg = f"{self.modelName} '{self.instance_name}': {what}"
        self.log(msg, Fmi2Status.error)
        return msg

    def enter_initialization_mode(self):
        self._in_init = True

    def _preview(self):
        """Outputs read in initialization mode, from the parameters and inputs set so far.

        Masters such as libcosim and ECOS read outputs during initialization (e.g.
        to pass the guidance command to the gate at t = 0). Errors are not final
        here (parameters may still be coming): the last valid outputs are kept and
        exit_initialization_mode reports any error for good.
        """
        saved = self.v[:]
        try:
            self.setup()
            if self.FEEDTHROUGH:
                self.compute()
            self._check_outputs()
        except Exception:
            self._restore_outputs(saved)
        self._dirty = False

    def exit_initialization_mode(self):
        self._in_init = False
        self._dirty = True
        try:
            self.setup()
            self._ready = True
            self._refresh()
        except Exception as exc:
            # pythonfmu has no error status here and raising is unsafe (see _fail):
            # log the one-line message now and fail every fmi2DoStep with it.
            self._ready = False
            self._init_failed = self._fail(exc)

    def _refresh(self):
        if self.FEEDTHROUGH and self._dirty:
            # the outputs alone, in one C call (hot path: a copy of all the values cost more)
            saved = self._outputs_of(self.v)
            try:
                self.compute()
                self._check_outputs()
            except Exception:
                v = self.v                     # keep the last valid outputs, never NaN
                for i, x in zip(self._output_list, saved):
                    v[i] = x
                raise
        self._dirty = False

    def _restore_outputs(self, saved):
        v = self.v
        for i in self._output_vrs:
            v[i] = saved[i]

    def _check_outputs(self):
        v = self.v
        # hot path: one sum is non-finite when any output is (a finite sum can only
        # hide nothing; an overflowing sum of finite values falls through to the loop)
        if math.isfinite(sum(self._outputs_of(v))):
            return
        for i in self._output_vrs:
            if not math.isfinite(v[i]):
                raise CoreError(f"output {self.PORTS[i].name} is not finite")

    def do_step(self, current_time, step_size):
        failed = self._init_failed or self._failed
        if failed:
            self.log(failed, Fmi2Status.error)
            return False
        try:
            self.advance(current_time, step_size)
            self._lazy_stale = True
            if self.FEEDTHROUGH:
                # stateless: outputs are recomputed when next read
                self._dirty = True
            else:
                self._check_outputs()
        except Exception as exc:
            self._fail(exc)
            return False
        return True

    def get_real(self, vrs):
        if self._dirty:
            if self._in_init:
                self._preview()
            elif self._ready and self.FEEDTHROUGH:
                try:
                    self._refresh()
                except Exception as exc:
                    # pythonfmu turns an exception here into fmi2Fatal and drops its text, so:
                    # log the error (fmi2Error category), keep the last valid outputs (never NaN)
                    # and fail the next fmi2DoStep with the same message.
                    self._failed = self._fail(exc)
                    self._dirty = False
        if self._lazy_stale and self._lazy_vrs and self._ready and not self._lazy_vrs.isdisjoint(vrs):
            self.compute_lazy()
            self._lazy_stale = False
        run = self._runs.get(tuple(vrs), False)
        if run is False:
            run = self._run(vrs)
        if run is not None:
            return self.v[run]
        v = self.v
        return [v[i] for i in vrs]

    def set_real(self, vrs, values):
        run = self._runs.get(tuple(vrs), False)
        if run is False:
            run = self._run(vrs)
        v = self.v
        if run is not None and len(values) == len(vrs):
            v[run] = values
        else:
            for i, x in zip(vrs, values):
                v[i] = x
        self._dirty = True
        self._failed = None    # new inputs: the next read recomputes and re-checks

    def _direct(self, vrs):
        """How the FMU's life-cycle library may serve fmi2GetReal and fmi2SetReal of the value
        references ``vrs`` itself, on ``self.v`` (fmu_sources/native/lifecycle.c asks once per
        tuple of value references), doing what :meth:`get_real` and :meth:`set_real` do
        without the Python call: 0, never (a class that overrides either method, references
        outside the variables, reads of :attr:`LAZY_OUTPUTS`, computed on reading); otherwise
        a write stores float values into ``self.v`` and sets ``_dirty = True`` and
        ``_failed = None``, and a read takes ``self.v[i]`` when :meth:`get_real` would compute
        nothing first: while ``_dirty`` is false (1, a :attr:`FEEDTHROUGH` slave), or
        ``_in_init`` is false (2, any other). So ``self.v`` is never rebound nor resized."""
        cls = type(self)
        n = len(self.v)
        if not (cls.get_real is PortSlave.get_real and cls.set_real is PortSlave.set_real
                and all(i.__class__ is int and 0 <= i < n for i in vrs) and self._lazy_vrs.isdisjoint(vrs)):
            return 0
        return 1 if self.FEEDTHROUGH else 2

    def _direct_step(self):
        """1 when the FMU's life-cycle library may serve fmi2DoStep itself, doing what
        :meth:`do_step` does (fmu_sources/native/lifecycle.c asks once per slave object): a
        :attr:`FEEDTHROUGH` slave that overrides neither :meth:`do_step` nor :meth:`advance`
        (a stateless model: its outputs are computed when read); else 0. It then, while neither
        ``_init_failed`` nor ``_failed`` is set (else it calls :meth:`do_step`), sets
        ``_lazy_stale`` and ``_dirty`` to True (and, for 2, :meth:`ClockedSlave._direct_step`,
        the kernel's time)."""
        cls = type(self)
        return int(bool(self.FEEDTHROUGH and cls.do_step is PortSlave.do_step and cls.advance is PortSlave.advance))

    def _kernel(self):
        """How the FMU's life-cycle library may call the model's :attr:`KERNEL` itself
        (fmu_sources/native/lifecycle.c asks once per slave object): None, never; or
        ``(kind, function, input_refs, output_refs, all_output_refs)``, the refs of inputs and
        outputs per name (a vector's three consecutive ones, or one).

        Either kind needs a slave that overrides none of :meth:`_check_outputs`, :meth:`put`,
        :meth:`put_kernel_outputs` and :meth:`kernel_inputs` (and whose :meth:`advance` or
        :meth:`compute` is the kernel's, as :attr:`KERNEL` says: that cannot be checked).

        * kind 1, ``kernel.step`` of a stateful slave that does not override :meth:`do_step`:
          fmi2DoStep, when no error is pending (``_init_failed``,
          ``_failed``), calls ``step(t, h, x)`` with ``x`` the inputs, stores the result as
          :meth:`put_kernel_outputs` does (calls it when the result is not one tuple of 3 per
          vector and one number per scalar), sets ``_lazy_stale`` and checks that every output
          (``all_output_refs``) is finite: what :meth:`do_step` does. An exception goes to
          :meth:`_kernel_error`, an output not finite to :meth:`_kernel_rejected`.
        * kind 2, ``kernel.outputs`` of a :attr:`FEEDTHROUGH` slave that overrides neither
          :meth:`get_real` nor :meth:`_refresh`, whose :attr:`KERNEL_OUTPUTS` are all its
          outputs: fmi2GetReal of outputs after new inputs, when ``_ready`` and not
          ``_in_init``, calls ``outputs(x)``; all finite, it stores them and sets ``_dirty`` to
          False, what :meth:`_refresh` does; otherwise (an exception, a value not finite, a
          result of another shape) it calls :meth:`get_real`, which computes the same again
          and reports the error."""
        cls, k = type(self), self.kernel
        outs, ins = self._kernel_out, self._kernel_in
        if k is None or not outs or not all(len(g) == 1 or g == (g[0], g[0] + 1, g[0] + 2) for g in outs):
            return None
        every = sorted(i for g in outs for i in g)
        base = all(getattr(cls, m) is getattr(PortSlave, m)
                   for m in ("_check_outputs", "put", "put_kernel_outputs", "kernel_inputs"))
        if (base and self.FEEDTHROUGH and hasattr(k, "outputs") and cls.get_real is PortSlave.get_real
                and cls._refresh is PortSlave._refresh and every == sorted(self._output_vrs)):
            return (2, k.outputs, ins, outs, self._output_list)
        if base and not self.FEEDTHROUGH and hasattr(k, "step") and cls.do_step is PortSlave.do_step:
            return (1, k.step, ins, outs, self._output_list)
        return None

    def _init_flags(self):
        """True when ``_in_init``, ``_ready`` and ``_init_failed`` change only in
        :meth:`enter_initialization_mode` and :meth:`exit_initialization_mode` (the class overrides
        neither): the FMU's life-cycle library then reads them after those calls only
        (fmu_sources/native/lifecycle.c asks once per slave object)."""
        cls = type(self)
        return (cls.enter_initialization_mode is PortSlave.enter_initialization_mode
                and cls.exit_initialization_mode is PortSlave.exit_initialization_mode)

    def _kernel_store(self, values):
        """Store a step kernel's result that is not one tuple of 3 per vector and one number per
        scalar (fmu_sources/native/lifecycle.c): what :meth:`advance` does with it."""
        self.put_kernel_outputs(values)

    def _kernel_error(self, exc):
        """The step kernel raised ``exc`` (fmu_sources/native/lifecycle.c): what :meth:`do_step`
        does then (False: fmi2Discard)."""
        if not isinstance(exc, Exception):
            raise exc
        self._fail(exc)
        return False

    def _kernel_rejected(self):
        """The step kernel's outputs (stored) are not all finite (fmu_sources/native/lifecycle.c):
        what :meth:`do_step` does then (False: fmi2Discard; True if they all are after all)."""
        try:
            self._check_outputs()
        except Exception as exc:
            self._fail(exc)
            return False
        return True

    def _run(self, vrs):
        """slice(a, b) when ``vrs`` is a, a+1, …, b−1 within the variables, else None.

        Masters get and set the same few runs of value references at every step (a
        vector or a block of vectors): a run is read or written as one list slice.
        The answer is cached per tuple of value references (up to 64 of them).
        """
        key = tuple(vrs)
        n = len(key)
        a = key[0] if n else 0
        run = slice(a, a + n) if n and key == tuple(range(a, a + n)) and a + n <= len(self.v) else None
        if len(self._runs) < 64:
            self._runs[key] = run
        return run

    # ------------------------------------------------------------ XML
    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        units = sorted({p.unit for p in self.PORTS if p.unit})
        if units:
            ud = Element("UnitDefinitions")
            for u in units:
                node = SubElement(ud, "Unit", {"name": u})
                SubElement(node, "BaseUnit", {k: str(e) for k, e in unit_exponents(u).items()})
            # FMI 2.0 schema order: CoSimulation, UnitDefinitions, ..., ModelVariables
            pos = list(root).index(root.find("CoSimulation")) + 1
            root.insert(pos, ud)
        self._write_dependencies(root)
        return root

    def _write_dependencies(self, root):
        """Each ``ModelStructure/Outputs/Unknown`` of a registry model gets ``dependencies``: the
        indices of the inputs it reads directly (:func:`orbatt_core.interfaces.output_dependencies`,
        from the model's ``feeds``), ``""`` for an output from the state only (FMI 2.0 §2.2.8:
        without the attribute an output depends on every input). Its outputs are ``initial="exact"``,
        so there are no ``InitialUnknowns`` to match."""
        if type(self).__name__ not in MODELS or MODELS[type(self).__name__].ports is not self.PORTS:
            return
        deps = output_dependencies(type(self).__name__)
        index = {sv.get("name"): i for i, sv in enumerate(root.find("ModelVariables"), start=1)}
        name_of = {i: n for n, i in index.items()}
        for unknown in root.findall("ModelStructure/Outputs/Unknown"):
            reads = deps[name_of[int(unknown.get("index"))]]
            unknown.set("dependencies", " ".join(str(index[n]) for n in reads))


class Clock:
    """The time ``t`` [s] of a :class:`ClockedSlave`: its :attr:`~PortSlave.KERNEL`, or the base
    class of its kernel (``class MyKernel(Clock): __slots__ = (...)``), so that the kernel reads it."""
    __slots__ = ("t",)


class ClockedSlave(PortSlave):
    """A :class:`PortSlave` that keeps its own time ``self.t`` [s]: the start time of
    fmi2SetupExperiment, then t + h after each fmi2DoStep(t, h) (ThrustGate, the navigation
    FMUs: FEEDTHROUGH models whose outputs depend on the time they are read at). The time lives
    in its kernel (a :class:`Clock`), ``kernel.t``."""
    KERNEL = Clock

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.kernel.t = 0.0
        self.logic = None

    @property
    def t(self):
        """[s] the slave's time (``kernel.t``)."""
        return self.kernel.t

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.kernel.t = float(start_time)

    def advance(self, t, h):
        self.kernel.t = t + h

    def _direct_step(self):
        """2 when the FMU's life-cycle library may serve fmi2DoStep itself, doing what
        :meth:`do_step` does (see :meth:`PortSlave._direct_step`) and what :meth:`advance` does:
        ``kernel.t = t + h``; else :meth:`PortSlave._direct_step`."""
        cls = type(self)
        if (self.FEEDTHROUGH and cls.do_step is PortSlave.do_step and cls.advance is ClockedSlave.advance
                and isinstance(self.kernel, Clock)):
            return 2
        return super()._direct_step()
