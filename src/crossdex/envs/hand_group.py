"""One hand's share of the batch: its compiled scene, its MuJoCo Warp worlds and the index maps into them."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
import torch

from crossdex.hands import HandCfg
from crossdex.hands.slots import OBS_FINGERS, obs_tip_indices
from crossdex.scene.builder import build_scene_spec
from crossdex.scene.config import SceneCfg
from crossdex.scene.variants import VARIANT_FIELDS, VariantScene, allocate_worlds, build_variant_scene
from crossdex.sim import WarpSim

NUM_ARM = 6  # the arm's joints, the first actions of every hand
NUM_OBS_TIPS = len(OBS_FINGERS)  # thumb, index, middle, ring slots, filled for 3 to 5 fingers (crossdex.hands.slots)
MASS_FIELDS = ("body_mass", "body_inertia", "body_subtreemass")  # batched per world (mass randomization)


class HandGroup:
    """``num_envs`` worlds of ``hand`` with one of ``objects`` each; tensors are zero-copy views of the simulator.

    With several objects, or several object scales, the worlds are split over the (object, scale) pairs in
    contiguous blocks (per-world variants, :mod:`crossdex.scene.variants`); ``world_object[w]`` is the index into
    ``objects`` of world ``w`` and ``world_scale[w]`` the size its object has.
    """

    def __init__(self, hand: HandCfg, objects: Sequence[str], num_envs: int, scene: SceneCfg, device: str,
                 object_scales: Sequence[float] = (1.0,), defer_setup: bool = False):
        self.hand, self.num_envs, self.objects = hand, num_envs, tuple(objects)
        batch = {"body_pos": num_envs, "geom_friction": num_envs, **{f: num_envs for f in MASS_FIELDS}}
        self.variants: VariantScene | None = None
        world_object, world_scale = np.zeros(num_envs, dtype=np.int64), np.ones(num_envs)
        if len(self.objects) == 1 and tuple(object_scales) == (1.0,):
            spec, self.info = build_scene_spec(hand, self.objects[0], scene)
            self.mjm: mujoco.MjModel = spec.compile()
        else:
            self.variants = build_variant_scene(hand, self.objects, scene, object_scales)
            self.mjm, self.info = self.variants.mjm, self.variants.info
            world_to_variant = allocate_worlds(num_envs, self.variants.num_variants)
            world_object = self.variants.variant_object(world_to_variant)
            world_scale = self.variants.variant_scale(world_to_variant)
            batch.update({f: num_envs for f in VARIANT_FIELDS})
        self.sim = WarpSim(self.mjm, num_envs, substeps=scene.substeps, nconmax=scene.nconmax, njmax=scene.njmax,
                           device=device, batch_sizes=batch, own_stream=scene.stream_per_model,
                           defer_setup=defer_setup)
        if self.variants is not None:
            self.sim.write_model_fields(self.variants.world_fields(world_to_variant))
        dev = self.sim.torch_device
        self.world_object = torch.as_tensor(world_object, device=dev)
        self.world_scale = torch.as_tensor(world_scale, dtype=torch.float32, device=dev)
        m = self.mjm

        def qadr(names):
            return torch.tensor([m.jnt_qposadr[m.joint(n).id] for n in names], device=dev)

        def dadr(names):
            return torch.tensor([m.jnt_dofadr[m.joint(n).id] for n in names], device=dev)

        self.arm_qadr, self.hand_qadr = qadr(self.info.arm_joints), qadr(self.info.hand_joints)
        self.arm_dadr, self.hand_dadr = dadr(self.info.arm_joints), dadr(self.info.hand_joints)
        ranges = torch.tensor(m.jnt_range, dtype=torch.float32, device=dev)
        jid = lambda names: torch.tensor([m.joint(n).id for n in names], device=dev)  # noqa: E731
        self.arm_jid = jid(self.info.arm_joints)
        self.arm_is_hinge = bool((m.jnt_type[self.arm_jid.cpu().numpy()] == mujoco.mjtJoint.mjJNT_HINGE).all())
        self.arm_lo, self.arm_hi = ranges[self.arm_jid].T
        self.hand_lo, self.hand_hi = ranges[jid(self.info.hand_joints)].T
        # Which hand joints (registry order) have an actuator, in actuator order after the 6 arm ones.
        driven = self.info.actuators[len(self.info.arm_joints):]
        self.driven_idx = torch.tensor([self.info.hand_joints.index(n) for n in driven], device=dev)
        free = m.body(self.info.object_body).jntadr[0]
        self.obj_qadr, self.obj_dadr = int(m.jnt_qposadr[free]), int(m.jnt_dofadr[free])
        self.obj_body = m.body(self.info.object_body).id
        self.palm_site = m.site(self.info.palm_site).id
        self.tip_sites = torch.tensor([m.site(self.info.tip_sites[i]).id for i in obs_tip_indices(hand.fingers)],
                                      device=dev)  # the observed tips, one per slot of OBS_FINGERS
        self.all_tip_sites = torch.tensor([m.site(s).id for s in self.info.tip_sites], device=dev)
        self.mount_body = m.body(self.info.mount_body).id
        self.mount_nominal = torch.tensor(m.body_pos[self.mount_body], dtype=torch.float32, device=dev)
        self.obj_geoms = torch.tensor([g for g in range(m.ngeom) if m.geom_bodyid[g] == self.obj_body
                                       and m.geom_contype[g]], device=dev)
        self.obj_friction0 = torch.tensor(m.geom_friction, dtype=torch.float32, device=dev)[self.obj_geoms]
        d = self.sim.data
        v = self.sim.view
        self.qpos, self.qvel, self.ctrl = v(d.qpos), v(d.qvel), v(d.ctrl)
        self.qacc_warmstart = v(d.qacc_warmstart)
        self.site_xpos, self.xpos, self.xquat, self.xipos = v(d.site_xpos), v(d.xpos), v(d.xquat), v(d.xipos)
        self.xanchor, self.xaxis = v(d.xanchor), v(d.xaxis)  # joint anchors and axes (cartesian arm actions)
        # Object centre of mass in its own frame, (1 or num_envs, 3): one row per world with object variants.
        self.obj_com_local = v(self.sim.model.body_ipos)[:, self.obj_body]
        self.body_pos = v(self.sim.model.body_pos)  # (num_envs, nbody, 3): per-world mount offsets
        self.geom_friction = v(self.sim.model.geom_friction)
        # Per-world object mass, inertia and subtree masses (object and world) for mass randomization; the
        # nominal values (per world: object variants differ) are kept to scale from.
        self.body_mass, self.body_inertia = v(self.sim.model.body_mass), v(self.sim.model.body_inertia)
        self.body_subtreemass = v(self.sim.model.body_subtreemass)
        self.obj_mass0 = self.body_mass[:, self.obj_body].clone()
        self.obj_inertia0 = self.body_inertia[:, self.obj_body].clone()
        self.world_subtreemass0 = self.body_subtreemass[:, 0].clone()

    @property
    def num_dof(self) -> int:
        return len(self.info.hand_joints)
