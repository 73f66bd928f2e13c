"""One Model Exchange instance of the HER FMU, for linearization and model evaluation.

The continuous states are ``x, y, alpha, vx, vy, omega`` (the plant's ``HerState.q``);
``fmi2GetDirectionalDerivative`` gives the Jacobians (the FMU computes them by central differences
of its own model, see fmu/README.md). Built on :class:`her_cosim.instance.FMUInstance`.
"""

from __future__ import annotations

import ctypes
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi2 import fmi2Discard, fmi2EventInfo

from .errors import FMUError, HerError
from .instance import FMUInstance

__all__ = ["ModelExchangePlant", "STATES", "INPUTS", "SignalError"]

#: Continuous states of the FMU's Model Exchange face (HerState.q), in order.
STATES = ("x", "y", "alpha", "vx", "vy", "omega")
#: Inputs of the plant (N.m).
INPUTS = ("T1", "T2")


class SignalError(HerError):
    """A state vector of the wrong length or a name that is not a Real variable of the FMU."""


class ModelExchangePlant(FMUInstance):
    """One Model Exchange instance of the HER FMU, initialised and in continuous-time mode.

    Parameters
    ----------
    params : Mapping[str, Any] | None
        FMU parameters by name (as for :class:`her_cosim.plant.Plant`).
    fmu : Path | str | None
        The FMU file (default :func:`her_cosim.fmu.fmu_path`).
    instance_name : str
        FMI instance name.

    Raises
    ------
    ParameterError
        An unknown parameter name or a value of the wrong type.
    FMUError
        The FMU has no Model Exchange face or the variables named in :data:`STATES`, or a call
        failed (Discard or worse); the message holds what the FMU logged.

    Notes
    -----
    ``set_point(q, u)`` sets the six states and the two torques; ``derivatives()``, ``outputs()``
    and ``jacobian()`` then evaluate the model there. Evaluations never integrate anything: the
    FMU's outputs and derivatives are a pure function of (states, inputs).
    """

    interface = "modelExchange"
    _raise_from = fmi2Discard  # an evaluation that is discarded has no value to return

    def __init__(self, params: Mapping[str, Any] | None = None, fmu: Path | str | None = None,
                 instance_name: str = "her-me") -> None:
        super().__init__(params, fmu, instance_name)
        if self._std.version != 2:
            raise FMUError(f"{self.fmu_file}: ModelExchangePlant drives the FMI 2.0 FMU "
                           "(build/fmu/HER.fmu); the FMI 3.0 ME face is run through fmpy")
        for name in (*STATES, *INPUTS, *(f"der({s})" for s in STATES)):
            if name not in self.variables:
                raise FMUError(f"{self.fmu_file}: the FMU has no variable {name!r}")
        self._state_vr = [self.variables[s].valueReference for s in STATES]
        self._der_vr = [self.variables[f"der({s})"].valueReference for s in STATES]
        self._input_vr = (ctypes.c_uint * 2)(*[self.variables[n].valueReference for n in INPUTS])
        self._u = (ctypes.c_double * 2)()
        self._x = (ctypes.c_double * 6)()
        self._dx = (ctypes.c_double * 6)()
        self._instantiate()
        try:
            self._set_params()
            self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            self._call("fmi2EnterInitializationMode")
            self._call("fmi2ExitInitializationMode")
            self._call("fmi2NewDiscreteStates", ctypes.byref(fmi2EventInfo()))
            self._call("fmi2EnterContinuousTimeMode")
            self.q0 = self.states()
            self.F_hold = float(self.get_real(["F_hold"])[0])
        except BaseException:
            self.close()
            raise

    def _vrs(self, names: Sequence[str]) -> Any:
        out = []
        for n in names:
            v = self.variables.get(n)
            if v is None or v.type != "Real":
                raise SignalError(f"{n!r} is not a Real variable of the FMU")
            out.append(v.valueReference)
        return (ctypes.c_uint * len(out))(*out)

    # ----------------------------------------------------------------------------------------------

    def set_point(self, q: Sequence[float], u: Sequence[float]) -> None:
        """Set the continuous states and the torques.

        Parameters
        ----------
        q : sequence of 6 floats
            States in :data:`STATES` order (m, rad, m/s, rad/s).
        u : sequence of 2 floats
            Torques T1, T2 (N.m).

        Raises
        ------
        SignalError
            ``q`` does not hold 6 values.
        """
        q = [float(v) for v in q]
        if len(q) != 6:
            raise SignalError(f"an operating point has 6 states, not {len(q)}")
        self._x[:] = q
        self._call("fmi2SetContinuousStates", self._x, 6)
        self._u[:] = [float(u[0]), float(u[1])]
        n0 = self._nlog
        self._check("fmi2SetReal(T1, T2)", self._f["fmi2SetReal"](self.component, self._input_vr, 2,
                                                                   self._u), n0)

    def states(self) -> np.ndarray:
        """The current continuous states.

        Returns
        -------
        numpy.ndarray
            Six values in :data:`STATES` order (m, m, rad, m/s, m/s, rad/s).
        """
        x = (ctypes.c_double * 6)()
        self._call("fmi2GetContinuousStates", x, 6)
        return np.array(x[:])

    def derivatives(self) -> np.ndarray:
        """dq/dt at the current point (fmi2GetDerivatives).

        Returns
        -------
        numpy.ndarray
            Six values in :data:`STATES` order (m/s, m/s, rad/s, m/s2, m/s2, rad/s2).
        """
        self._call("fmi2GetDerivatives", self._dx, 6)
        return np.array(self._dx[:])

    def get_real(self, names: Sequence[str]) -> np.ndarray:
        """Real variables by name at the current point.

        Parameters
        ----------
        names : sequence of str
            Variable names (docs/signals.md).

        Returns
        -------
        numpy.ndarray
            Their values (SI).

        Raises
        ------
        SignalError
            A name that is not a Real variable.
        """
        vrs = self._vrs(names)
        values = (ctypes.c_double * len(vrs))()
        self._call("fmi2GetReal", vrs, len(vrs), values)
        return np.array(values[:], dtype=float)

    def outputs(self) -> dict[str, float]:
        """Every output by name at the current point.

        Returns
        -------
        dict[str, float]
            Real outputs and Boolean ones as 0.0/1.0 (SI units).
        """
        md = self.model_description
        real = [v for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
        boo = [v for v in md.modelVariables if v.causality == "output" and v.type == "Boolean"]
        r_vr = (ctypes.c_uint * len(real))(*[v.valueReference for v in real])
        b_vr = (ctypes.c_uint * len(boo))(*[v.valueReference for v in boo])
        rv, bv = (ctypes.c_double * len(real))(), (ctypes.c_int * len(boo))()
        self._call("fmi2GetReal", r_vr, len(real), rv)
        self._call("fmi2GetBoolean", b_vr, len(boo), bv)
        out = {v.name: float(x) for v, x in zip(real, rv)}
        out.update({v.name: 1.0 if b else 0.0 for v, b in zip(boo, bv)})
        return out

    def jacobian(self, unknowns: Sequence[str], knowns: Sequence[str]) -> np.ndarray:
        """Partial derivatives by fmi2GetDirectionalDerivative, one column per known.

        Parameters
        ----------
        unknowns : sequence of str
            Real outputs or derivatives (``"der(vx)"``).
        knowns : sequence of str
            States or inputs.

        Returns
        -------
        numpy.ndarray
            ``d unknowns / d knowns``, shape ``(len(unknowns), len(knowns))``.

        Raises
        ------
        SignalError
            A name that is not a Real variable.
        """
        uvr, kvr = self._vrs(unknowns), self._vrs(knowns)
        nu = len(uvr)
        out = np.empty((nu, len(kvr)))
        seed = (ctypes.c_double * 1)(1.0)
        col = (ctypes.c_double * max(1, nu))()
        for j, k in enumerate(kvr):
            self._call("fmi2GetDirectionalDerivative", uvr, nu, (ctypes.c_uint * 1)(k), 1, seed,
                       col)
            out[:, j] = col[:nu]
        return out

    def __enter__(self) -> ModelExchangePlant:
        return self
