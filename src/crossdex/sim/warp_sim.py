"""One MuJoCo Warp model + data with ``nworld`` worlds, exposed to torch without copies.

``step()`` advances every world by ``substeps`` physics steps and refreshes kinematics. On CUDA the substep
loop is captured once into a CUDA graph and replayed; on the CPU (``device="cpu"``) it runs eagerly. With
``defer_setup=True`` the caller first compiles several models' kernels together (:meth:`kernel_pass`,
:func:`crossdex.sim.precompile.compile_kernels`) and then calls :meth:`setup`. Buffers are sized
per world explicitly (``nconmax``, ``njmax``): MuJoCo Warp ignores the XML ``<size>``. A buffer that runs full
drops contacts or constraints silently apart from a printed warning; :meth:`take_overflow` and :meth:`buffer_usage`
let the env count such worlds and report how full the buffers got.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import mujoco
import mujoco_warp as mjw
import numpy as np
import torch
import warp as wp


_STREAMS: dict[int, torch.cuda.Stream] = {}
_WARP_STREAMS: dict[int, wp.Stream] = {}  # Warp's handle of each, kept for the process (shared_warp_stream)

# Bits of MuJoCo Warp's per-world ``Data.overflow``: a full buffer (contacts or constraints were dropped) versus a
# solver that stopped at its iteration limit (the step is still valid, only less converged).
BUFFER_OVERFLOW = int(mjw.OverflowType.NEFC | mjw.OverflowType.NJMAX_NNZ | mjw.OverflowType.BROADPHASE
                      | mjw.OverflowType.NARROWPHASE | mjw.OverflowType.CCD | mjw.OverflowType.EPA_HORIZON
                      | mjw.OverflowType.CONTACT_MATCH | mjw.OverflowType.NVMAX)
SOLVER_LIMIT = int(mjw.OverflowType.ITERATIONS | mjw.OverflowType.LS_ITERATIONS)


def shared_cuda_stream(ordinal: int) -> torch.cuda.Stream:
    """One non-default CUDA stream per device, made torch's current stream and used by every Warp launch.

    Torch writes into Warp arrays and Warp kernels then read them: on one stream they are ordered without
    extra synchronization, and unlike the legacy default stream it can be captured into a CUDA graph.
    """
    if ordinal not in _STREAMS:
        _STREAMS[ordinal] = torch.cuda.Stream(device=ordinal)
        torch.cuda.set_stream(_STREAMS[ordinal])
    return _STREAMS[ordinal]


def shared_warp_stream(ordinal: int) -> wp.Stream:
    """Warp's handle of :func:`shared_cuda_stream`, one per device for the whole process.

    A Warp stream made from a foreign handle registers that handle with Warp and unregisters it when it is freed,
    whatever other Warp streams wrap it; one per model would leave the models of a later env with a handle Warp no
    longer knows once an earlier env is freed ("Warp error: unknown stream" when a step graph is captured).
    """
    if ordinal not in _WARP_STREAMS:
        _WARP_STREAMS[ordinal] = wp.stream_from_torch(shared_cuda_stream(ordinal))
    return _WARP_STREAMS[ordinal]


class WarpSim:
    def __init__(self, mjm: mujoco.MjModel, nworld: int, *, substeps: int, nconmax: int, njmax: int,
                 device: str = "cpu", batch_sizes: dict[str, int] | None = None, own_stream: bool = False,
                 defer_setup: bool = False):
        self.mjm, self.nworld, self.substeps = mjm, nworld, substeps
        # the model fields with one row per world (the rest are shared by all worlds)
        self.world_fields = tuple(name for name, size in (batch_sizes or {}).items() if size == nworld)
        self.wp_device = wp.get_device(device)
        self.torch_device = torch.device("cpu" if self.wp_device.is_cpu else f"cuda:{self.wp_device.ordinal}")
        with wp.ScopedDevice(self.wp_device):
            self.model = mjw.put_model(mjm, batch_sizes=batch_sizes)
            # Solver limits are counted (take_overflow), not printed: on a GPU they print once per world and step.
            self.model.opt.warn_overflow = int(self.model.opt.warn_overflow) & ~SOLVER_LIMIT
            self.data = mjw.put_data(mjm, mujoco.MjData(mjm), nworld=nworld, nconmax=nconmax, njmax=njmax)
        # Read every step by the env's buffer monitor: views made once (like the env's views of qpos, ctrl, ...).
        self._overflow, self._nacon, self._nefc = (self.view(a) for a in (self.data.overflow, self.data.nacon,
                                                                          self.data.nefc))
        self._graphs: dict[str, object] = {}
        self._stream = self._torch_stream = None
        self._inline = False  # inside an outer capture (inline_kernels): kernels launch one by one
        self._passed = False  # kernel_pass ran (it may have changed the data)
        if not self.wp_device.is_cpu:
            self._torch_stream = shared_warp_stream(self.wp_device.ordinal)
            # own_stream: this model's graphs run on a stream of their own, ordered after torch's work and joined
            # back into it (step(join=False) + join() lets several models' kernels overlap on one GPU).
            self._stream = wp.Stream(self.wp_device) if own_stream else self._torch_stream
        if not defer_setup:
            self.setup()

    def _graph_fns(self) -> dict[str, Callable[[], None]]:
        return {"step": self._substeps, "kinematics": self._kinematics}

    def kernel_pass(self) -> None:
        """Launch every kernel the graphs and a reset use, on this model's device and stream (what
        :func:`crossdex.sim.precompile.compile_kernels` records; run for real it changes the data: :meth:`setup`
        restores it)."""
        self._passed = True
        with wp.ScopedDevice(self.wp_device), wp.ScopedStream(self._stream):
            for fn in self._graph_fns().values():
                fn()
            mjw.reset_data(self.model, self.data)

    def setup(self) -> None:
        """Make the model ready to step from its default state: on CUDA capture the graphs (which resets the data),
        on the CPU reset the data if a kernel pass ran."""
        if not self.wp_device.is_cpu:
            self._capture_graphs()
        elif self._passed:
            with wp.ScopedDevice(self.wp_device):
                mjw.reset_data(self.model, self.data)

    def _capture_graphs(self) -> None:
        """Run each graph's kernels once (so they are compiled and loaded), restore the data, then capture."""
        fns = self._graph_fns()
        self._after_torch()
        with wp.ScopedDevice(self.wp_device), wp.ScopedStream(self._stream):
            for fn in fns.values():
                fn()
            mjw.reset_data(self.model, self.data)
            for name, fn in fns.items():
                with wp.ScopedCapture(stream=self._stream) as capture:
                    fn()
                self._graphs[name] = capture.graph
        self.join()

    def _after_torch(self) -> None:
        """Order this model's stream after the work torch has queued (its writes into the model's arrays)."""
        if self._stream is not self._torch_stream:
            self._stream.wait_stream(self._torch_stream)

    def join(self) -> None:
        """Make torch's stream wait for this model's queued work (no-op on the CPU or on torch's own stream)."""
        if self._stream is not self._torch_stream:
            self._torch_stream.wait_stream(self._stream)

    def view(self, array: wp.array) -> torch.Tensor:
        """A zero-copy torch view of a Warp array (writes go straight to the simulator)."""
        return wp.to_torch(array)

    def take_overflow(self) -> torch.Tensor:
        """The per-world overflow bits (``BUFFER_OVERFLOW`` / ``SOLVER_LIMIT``) since the last call, then cleared.

        MuJoCo Warp only ever sets these bits (``reset_data`` clears them), so clearing them here makes each call
        report the steps in between.
        """
        bits = self._overflow.clone()
        self._overflow.zero_()
        return bits

    def buffer_usage(self) -> dict[str, torch.Tensor]:
        """How full the contact and constraint buffers are now: ``contacts`` (all worlds together, out of
        ``naconmax``) and ``max_constraints`` (the fullest world, out of ``njmax``); device tensors, no sync."""
        return {"contacts": self._nacon[0], "max_constraints": self._nefc.max()}

    @property
    def capacity(self) -> dict[str, int]:
        """The sizes :meth:`buffer_usage` is measured against."""
        return {"naconmax": int(self.data.naconmax), "njmax": int(self.data.njmax)}

    def write_model_fields(self, fields: dict[str, np.ndarray]) -> None:
        """Copy per-world values ``(nworld, ...)`` into batched model fields, in place (graphs stay valid).

        Each field must have been batched to ``nworld`` rows (``batch_sizes``); values are reshaped to the Warp
        layout (e.g. ``geom_aabb`` ``(nworld, ngeom, 6)`` -> ``(nworld, ngeom, 2, 3)``).
        """
        for name, values in fields.items():
            view = self.view(getattr(self.model, name))
            if view.shape[0] != self.nworld:
                raise ValueError(f"model field {name!r} has {view.shape[0]} rows, not one per world "
                                 f"({self.nworld}); pass it in batch_sizes")
            view.copy_(torch.as_tensor(values).reshape(view.shape).to(view.dtype))

    def world_model(self, world: int) -> mujoco.MjModel:
        """A copy of the MuJoCo model with world ``world``'s values of every per-world field (mount offsets,
        friction, masses, object variants): what C MuJoCo needs to recompute that world (the inverse of
        :meth:`write_model_fields`' reshape)."""
        m = copy.copy(self.mjm)
        for name in self.world_fields:
            field = getattr(m, name)
            field[...] = self.view(getattr(self.model, name))[world].cpu().numpy().reshape(field.shape)
        return m

    def _substeps(self) -> None:
        for _ in range(self.substeps):
            mjw.step(self.model, self.data)
        # mjw.step computes positions before integrating; refresh them so body and site poses match qpos.
        mjw.kinematics(self.model, self.data)

    def _kinematics(self) -> None:
        mjw.kinematics(self.model, self.data)

    @contextmanager
    def inline_kernels(self) -> Iterator["WarpSim"]:
        """Inside, while torch captures a CUDA graph on its stream (``crossdex.sim.step_graph``): ``step`` and
        ``kinematics`` launch their kernels one by one, each under an external Warp capture of its stream, instead
        of launching this model's own graphs (which a capturing stream refuses)."""
        self._inline = True
        try:
            yield self
        finally:
            self._inline = False

    def _run(self, name: str, fn, join: bool = True) -> None:
        with wp.ScopedDevice(self.wp_device):
            if self.wp_device.is_cpu:
                fn()
                return
            self._after_torch()
            if self._inline:  # the stream is capturing (after _after_torch, an own stream too): tell Warp
                # sync_enter=False: waiting on Warp's previous current stream, which is not capturing, would make the
                # capture depend on uncaptured work (CUDA error 905, seen on an H200 on 2026-12-21)
                with wp.ScopedStream(self._stream, sync_enter=False), wp.ScopedCapture(stream=self._stream,
                                                                                       external=True):
                    fn()
            else:
                wp.capture_launch(self._graphs[name], stream=self._stream)
            if join:
                self.join()

    def step(self, join: bool = True) -> None:
        """``substeps`` physics steps in every world, then fresh kinematics (body and site poses).

        ``join=False`` leaves the work on this model's own stream (``own_stream``); call :meth:`join` before
        torch reads the results. Without an own stream (or on the CPU) it makes no difference.
        """
        self._run("step", self._substeps, join)

    def kinematics(self) -> None:
        """Recompute body and site poses from qpos (after writing states, e.g. at reset)."""
        self._run("kinematics", self._kinematics)

    def recapture(self) -> None:
        """Capture the graphs again (after replacing, not writing into, any model or data array)."""
        if self._stream is not None:
            self._graphs.clear()
            self._capture_graphs()

    def synchronize(self) -> None:
        wp.synchronize_device(self.wp_device)
