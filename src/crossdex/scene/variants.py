"""Several YCB objects in one MuJoCo Warp model, one per world ("per-world variants").

MuJoCo Warp stores mesh data once and lets every world pick its own mesh per geom slot through a batched
``geom_dataid`` (``-1``: the slot is absent in that world). The object body gets as many collision slots as the
object with the most convex pieces, plus one visual slot; all mesh assets of all objects live in one spec.
Each variant is that same spec with the slots pointing at one object's meshes and the body carrying that
object's inertia; compiling it gives the per-variant values of every mesh- and mass-dependent model field
(:data:`VARIANT_FIELDS`). Worlds are assigned to variants in contiguous blocks by largest remainder
(:func:`allocate_worlds`); :func:`world_fields` expands the per-variant tables to per-world arrays that go into
the batched fields of the Warp model (``put_model(batch_sizes=...)``, then written in place, so graphs captured
afterwards see them).

Slot types and collision roles (``geom_type``, ``contype``, ``conaffinity``) are shared by all worlds, so every
slot is a mesh geom with the object's collision role; the assignment is fixed when the model is built.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from crossdex.errors import ConfigError
from crossdex.hands import HandCfg
from crossdex.objects.catalog import resolve_objects
from crossdex.objects.mjcf import object_mesh_assets, set_object_inertia
from crossdex.scene.builder import SceneInfo, build_scene_spec
from crossdex.scene.geoms import OBJECT_BODY
from crossdex.scene.config import SceneCfg

# Model fields that differ between variants (mujoco_warp docs, "Per-world meshes"), plus the free joint's
# inverse inertia used by the constraint solver.
VARIANT_FIELDS = ("geom_dataid", "geom_size", "geom_aabb", "geom_rbound", "geom_pos", "geom_quat",
                  "body_mass", "body_subtreemass", "body_inertia", "body_invweight0", "body_ipos", "body_iquat",
                  "dof_invweight0")

_COPIED_GEOM_ATTRS = ("contype", "conaffinity", "condim", "friction", "solref", "solimp", "margin", "gap",
                      "group", "rgba", "priority", "solmix")


def allocate_worlds(nworld: int, nvariant: int, weights: Sequence[float] | None = None) -> np.ndarray:
    """World -> variant index, in contiguous blocks sized by largest remainder of ``nworld * weight``.

    Equal weights by default; every variant gets at least one world when ``nworld >= nvariant``.
    """
    if nvariant < 1:
        raise ConfigError("allocate_worlds: need at least one variant")
    w = np.ones(nvariant) if weights is None else np.asarray(weights, dtype=np.float64)
    if w.shape != (nvariant,) or (w < 0).any() or w.sum() <= 0:
        raise ConfigError(f"allocate_worlds: weights {list(w)} must be {nvariant} non-negative numbers, not all 0")
    quota = nworld * w / w.sum()
    counts = np.floor(quota).astype(np.int64)
    order = np.argsort(-(quota - counts), kind="stable")
    counts[order[: nworld - counts.sum()]] += 1
    return np.repeat(np.arange(nvariant), counts)


@dataclass
class VariantScene:
    """The base model (variant 0) plus per-variant values of :data:`VARIANT_FIELDS`.

    Variants are the objects at each of the scales, object-major: variant ``v`` is ``objects[v // len(scales)]``
    sized by ``scales[v % len(scales)]``.
    """

    mjm: mujoco.MjModel
    info: SceneInfo
    objects: tuple[str, ...]
    tables: dict[str, np.ndarray]  # field -> (nvariant, *field shape in MjModel)
    collision_slots: tuple[int, ...]  # geom ids of the object's collision slots
    scales: tuple[float, ...] = (1.0,)

    @property
    def num_variants(self) -> int:
        return len(self.objects) * len(self.scales)

    def variant_object(self, variant: np.ndarray) -> np.ndarray:
        """Index into ``objects`` of each variant index."""
        return np.asarray(variant) // len(self.scales)

    def variant_scale(self, variant: np.ndarray) -> np.ndarray:
        """Object scale of each variant index."""
        return np.asarray(self.scales, dtype=np.float64)[np.asarray(variant) % len(self.scales)]

    def world_fields(self, world_to_variant: np.ndarray) -> dict[str, np.ndarray]:
        """Per-world arrays ``(nworld, ...)`` for every variant field."""
        return {name: table[world_to_variant] for name, table in self.tables.items()}

    def variant_model(self, v: int) -> mujoco.MjModel:
        """A host copy of the model with variant ``v`` in place (for C MuJoCo: rendering, checks)."""
        m = copy.copy(self.mjm)
        for name, table in self.tables.items():
            getattr(m, name)[...] = table[v]
        self.fill_spare_slots(m)
        return m

    def fill_spare_slots(self, m: mujoco.MjModel) -> None:
        """Make a model holding one variant's fields valid for C MuJoCo, in place: it has no absent mesh slots, so
        the spare slots (``geom_dataid`` -1) repeat piece 0 without colliding or showing."""
        spare = [g for g in self.collision_slots if m.geom_dataid[g] < 0]
        m.geom_dataid[spare] = m.geom_dataid[self.collision_slots[0]]
        m.geom_contype[spare] = m.geom_conaffinity[spare] = 0
        m.geom_rgba[spare, 3] = 0.0


def check_scales(scales: Sequence[float]) -> tuple[float, ...]:
    """``scales`` as a tuple, refused unless they are distinct positive numbers."""
    out = tuple(float(s) for s in scales)
    if not out or any(not s > 0 for s in out) or len(set(out)) != len(out):
        raise ConfigError(f"object scales {list(scales)} must be distinct positive numbers, e.g. [0.9, 1.0, 1.1]")
    return out


def _set_variant(body: mujoco.MjsBody, slots: list[mujoco.MjsGeom], visual: mujoco.MjsGeom | None,
                 pieces: list[str], vis_mesh: str | None, name: str, scale: float) -> None:
    """Point the slots at ``name``'s meshes (spare slots repeat piece 0) and give the body its inertia."""
    for i, geom in enumerate(slots):
        geom.meshname = pieces[i] if i < len(pieces) else pieces[0]
    if visual is not None and vis_mesh is not None:
        visual.meshname = vis_mesh
    set_object_inertia(body, name, scale=scale)


def build_variant_scene(hand: HandCfg, objects: Sequence[str], cfg: SceneCfg,
                        scales: Sequence[float] = (1.0,)) -> VariantScene:
    """Scene of ``hand`` whose object body can be any of ``objects`` (YCB names) at any of ``scales`` (uniform
    sizes about the object frame origin, which is the object's base, so every size rests on the table), chosen
    per world."""
    if "box" in objects:
        raise ConfigError("objects: the primitive 'box' cannot be mixed with mesh objects or scaled; use YCB names")
    names = tuple(resolve_objects(list(objects)))
    scales = check_scales(scales)
    spec, info = build_scene_spec(hand, names[0], cfg)
    variants = [(n, s) for n in names for s in scales]
    meshes = [object_mesh_assets(spec, n, scale=s) for n, s in variants]
    body = spec.body(OBJECT_BODY)
    slots = [g for g in body.geoms if g.contype or g.conaffinity]
    visual = next((g for g in body.geoms if not (g.contype or g.conaffinity)), None)
    template = slots[0]
    for i in range(len(slots), max(len(p) for p, _ in meshes)):
        geom = body.add_geom(name=f"{OBJECT_BODY}_col_{i:02d}", type=mujoco.mjtGeom.mjGEOM_MESH,
                             meshname=meshes[0][0][0])
        for attr in _COPIED_GEOM_ATTRS:
            setattr(geom, attr, getattr(template, attr))
        slots.append(geom)

    compiled = []
    for (pieces, vis), (name, scale) in zip(meshes, variants):
        _set_variant(body, slots, visual, pieces, vis, name, scale)
        compiled.append(spec.compile())
    _set_variant(body, slots, visual, *meshes[0], *variants[0])
    base = compiled[0]
    slot_ids = tuple(base.geom(g.name).id for g in slots)
    tables = {f: np.stack([getattr(m, f).copy() for m in compiled]) for f in VARIANT_FIELDS}
    for v, (pieces, _) in enumerate(meshes):
        tables["geom_dataid"][v, list(slot_ids[len(pieces):])] = -1
    return VariantScene(mjm=base, info=info, objects=names, tables=tables, collision_slots=slot_ids, scales=scales)
