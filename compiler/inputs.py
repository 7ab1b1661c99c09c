"""Fill the compiled function's parameters for one tick (numeric, pinocchio).

:class:`TickInputs` runs the controller's model (a pinocchio model that may carry
inertial errors — the simulator keeps the true one) once per tick and asks every
parameter's input record (:mod:`lexstack.compiler.records`) for its value. The
controller calls :meth:`TickInputs.pack` every tick.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from .records import TickState
from .robots import RobotModel, check_controller_model
from .stack import CompiledStack


def perturbed_model(robot: RobotModel, mass_error: np.ndarray | None = None,
                    com_error: np.ndarray | None = None) -> pin.Model:
    """A copy of the robot's pinocchio model with per-body relative mass errors (nb,) and CoM
    offsets (nb, 3, body frame, m). Rotational inertia about the CoM scales with the mass."""
    model = robot.model.copy()
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        scale = 1.0 + (mass_error[j - 1] if mass_error is not None else 0.0)
        lever = np.asarray(inertia.lever) + (com_error[j - 1] if com_error is not None else 0.0)
        model.inertias[j] = pin.Inertia(inertia.mass * scale, lever, np.asarray(inertia.inertia) * scale)
    return model


class TickInputs:
    """Computes the packed parameter vector of a compiled stack from state, sensors and references:
    each parameter's :class:`~lexstack.compiler.records.TickInput` record gives its value."""

    def __init__(self, compiled: CompiledStack, robot: RobotModel, model: pin.Model | None = None):
        self.compiled = compiled
        self.robot = robot
        self.model = model if model is not None else robot.model
        check_controller_model(robot, self.model)
        compiled.check_controller_model(self.model)
        self.data = self.model.createData()
        self.torque = compiled.mode == "torque"
        self._zero_v = np.zeros(self.model.nv)
        frames = sorted({f for slot in compiled.params for f in slot.input.frames_read()})
        self._frame_ids = {f: robot.frame_id(f) for f in frames}
        self.com_initial: np.ndarray | None = None
        self.initial_pose: dict = {}
        #: the controller's own evaluation buffer of the compiled rows (see :meth:`evaluate`)
        self.rows = compiled.evaluator()
        self._buffer = self.rows.packed
        # (reader, target, flat) per parameter: the record's reader of its value, and a view of the
        # buffer shaped like the value (1-D for vectors, column-major rows × cols for matrices), so a
        # tick copies each value once. Parameters whose records are fixed within a run are filled at
        # the first tick after a reset (or a change of model), the others every tick
        self._slots, self._run_slots = [], []
        self._in_place: list[tuple] = []        # (parameter index, its (reader, target, flat)) of in-place records
        # the per-tick slots no row depends on (CompiledStack.params_read): evaluate does not fill them
        # (every record reads what it needs itself, so none relies on another's having run); pack does
        self._unread: set[int] = set()
        read = compiled.params_read
        for index, slot in enumerate(compiled.params):
            flat = self.rows.slot_view(index)
            target = flat if slot.rows == 1 or slot.cols == 1 else flat.reshape((slot.rows, slot.cols), order="F")
            entry = (slot.input.reader(self._frame_ids), target, flat)
            (self._run_slots if slot.input.fixed_in_run() else self._slots).append(entry)
            if not read[index]:
                self._unread.add(id(entry[0]))
            if self.torque and slot.input.in_place():
                self._in_place.append((index, entry))
        #: the per-tick slots :meth:`evaluate` copies (not the bound ones, nor the unread)
        self._tick_slots = [e for e in self._slots if id(e[0]) not in self._unread]
        self._run_filled = False
        self._memo: dict = {}
        #: the decision vector x of the last solved tick (the controller sets it; None after a reset
        #: or a tick that solved nothing) — what :class:`~lexstack.compiler.records.PreviousSolution` reads
        self.previous: np.ndarray | None = None
        #: the last joint velocity commands sent, newest first (velocity mode; the controller keeps them)
        self.commands: list[np.ndarray] | None = None
        #: what records keep from tick to tick within a run (e.g. the last skin readings); cleared at reset
        self._run: dict = {}

    def set_model(self, model: pin.Model) -> None:
        """Use another controller model (e.g. one with inertial errors for a trial).

        Raises :class:`~lexstack.compiler.stack.ModelMismatchError` when the stack baked the
        inertias of another model into its rows at compile time, and
        :class:`~lexstack.compiler.robots.ControllerModelError` when it is not a model of the robot or
        has inertial values no body can have."""
        check_controller_model(self.robot, model)
        self.compiled.check_controller_model(model)
        self.model = model
        self.data = model.createData()
        self._memo = {}
        self._run_filled = False

    def reset(self, q: np.ndarray) -> None:
        """Things fixed at the start of a run: the initial CoM and frame poses (and no previous
        solution)."""
        self.previous = None
        self._run = {}
        self._run_filled = False
        self.com_initial = np.array(pin.centerOfMass(self.model, self.data, q))
        pin.framesForwardKinematics(self.model, self.data, q)
        self.initial_pose = {f: (self.data.oMf[fid].translation.copy(), self.data.oMf[fid].rotation.copy())
                             for f, fid in self._frame_ids.items()}

    def _state(self, q, v, sensors, refs, targets) -> TickState:
        model, data = self.model, self.data
        M = None
        if self.torque:
            # what the torque-mode records read, in five passes that compute nothing else (together
            # 0.6x the time of computeAllTerms on Talos, the same values; tests/test_balance_properties.py):
            # the upper triangle of M and the joint Jacobians (CRBA, world convention; the compiled
            # rows read only that triangle), h = C v + g, the joint placements, velocities and the
            # accelerations of v̇ = 0 (what J̇v is read from), the frames, and the CoM with its Jacobian
            # from the placements and joint Jacobians already there (no kinematics pass of its own)
            pin.crba(model, data, q, pin.Convention.WORLD)
            pin.nonLinearEffects(model, data, q, v)
            pin.forwardKinematics(model, data, q, v, self._zero_v)
            pin.updateFramePlacements(model, data)
            pin.jacobianCenterOfMass(model, data, False)
            M = data.M
        return TickState(q, v, sensors, refs, targets, M, model, data, self._frame_ids, self.initial_pose,
                         self.com_initial, self._memo, self.previous, self._run, self.commands)

    def values(self, q: np.ndarray, v: np.ndarray, sensors: dict[str, np.ndarray],
               refs: dict[str, tuple[np.ndarray, np.ndarray]],
               targets: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, np.ndarray]:
        """Every parameter by name."""
        t = self._state(q, v, sensors, refs, targets)
        return {slot.name: slot.input.value(t) for slot in self.compiled.params}

    def pack(self, q, v, sensors, refs, targets) -> np.ndarray:
        """The packed parameter vector (column-major matrices), filled slot by slot (every slot,
        the ones :meth:`evaluate` reads in place too)."""
        t = self._state(q, v, sensors, refs, targets)
        if not self._run_filled:
            self._start_run(t)
        _fill(self._slots, t)
        return self._buffer

    def evaluate(self, q, v, sensors, refs, targets):
        """This tick's rows, in the controller's own buffer (:attr:`rows`, a
        :class:`~lexstack.compiler.stack.RowsEvaluator`): the same as evaluating :meth:`pack`'s
        vector, but the parameters that are pinocchio data members the tick updates in place (M,
        h, the CoM and its Jacobian, the joint Jacobians, frame positions and rotations in torque
        mode: records whose ``in_place`` is true) are read where they lie instead of copied, and the
        ones no row depends on are not filled. Returns the per-level rows (views, valid until the next
        evaluation)."""
        t = self._state(q, v, sensors, refs, targets)
        if not self._run_filled:
            self._start_run(t)
        _fill(self._tick_slots, t)
        return self.rows.evaluate()

    def _start_run(self, t: TickState) -> None:
        """The first tick after a reset or a change of model: fill the parameters fixed within the
        run, and bind the in-place ones to this data's arrays (a value that cannot be read in place
        — another layout — is copied every tick instead, which gives the same rows)."""
        _fill(self._run_slots, t)
        self.rows.unbind()
        bound = set()
        for index, (read, _, _) in self._in_place:
            value = read(t)
            if self.rows.bindable(index, value):
                self.rows.bind(index, value)
                bound.add(id(read))
        self._tick_slots = [e for e in self._slots if id(e[0]) not in bound and id(e[0]) not in self._unread]
        self._run_filled = True


def _fill(slots, t: TickState) -> None:
    """Write each (reader, target view, flat view) slot's value for this tick into the buffer."""
    for read, target, flat in slots:
        value = read(t)
        try:
            target[...] = value
        except ValueError:          # a value of another shape that ravels to the parameter's
            flat[:] = np.ravel(value, order="F")
