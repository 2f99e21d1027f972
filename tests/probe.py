"""JavaScript probes of a meshcat page (live or exported), for :mod:`tests.browser`.

meshcat's page keeps ``viewer`` global: ``viewer.scene_tree`` mirrors the scene paths
(``find([...])``, ``children`` by name, each object drawn at the path's ``"<object>"`` child),
``viewer.camera`` is the camera, ``viewer.animator`` holds the animation (``actions``,
``duration``, ``pause()``, ``seek(t)``). Every function here returns one JavaScript
expression whose value is plain JSON.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

from par4_pino.viewer.viewer import ROBOT_NODE, VISUALS_NODE

__all__ = ["hide", "node_path", "nodes", "ready", "seek", "transform"]


def node_path(path: str) -> list[str]:
    """meshcat path (``par4/robot``, relative to ``/meshcat`` unless absolute) -> JS list."""
    parts = [p for p in path.split("/") if p]
    return parts if path.startswith("/") else ["meshcat", *parts]


def ready(bodies: Sequence[str] = (), *, animated: bool = False, drawn: Sequence[str] = ()) -> str:
    """True once the robot's visuals have arrived: the named ``bodies`` (geometry names)
    as meshes, something drawn at each path of ``drawn``, and an animation if ``animated``.
    """
    names = json.dumps(list(bodies))
    visuals = json.dumps(node_path(VISUALS_NODE))
    paths = json.dumps([node_path(f"{p}/<object>") for p in drawn])
    anim = " && viewer.animator.actions.length > 0" if animated else ""
    return (
        f"typeof viewer !== 'undefined' && (() => {{ const c = viewer.scene_tree.find({visuals})"
        f".children; const k = Object.keys(c); return k.length > 0 && {names}.every(n => "
        f"c[n] !== undefined && c[n].children['<object>'] !== undefined"
        f" && c[n].children['<object>'].object.isMesh) && {paths}.every(p => "
        f"viewer.scene_tree.find(p).object.geometry !== undefined); }})(){anim}"
    )


def nodes(path: str = VISUALS_NODE) -> str:
    """Every child of ``path`` with what is drawn there.

    Value: ``{name: null | {type, vertices, visible, centre, size, ndc}}`` where ``centre``
    and ``size`` are the world bounding box (three.js axes, y up) [m], ``ndc`` the centre in
    normalised device coordinates (on screen when x, y ∈ [−1, 1] and z < 1), ``visible``
    whether the object and all its ancestors are visible.
    """
    return f"""(() => {{
  const T = MeshCat.THREE;
  viewer.scene.updateMatrixWorld(true);
  const shown = o => {{ for (let x = o; x; x = x.parent) if (!x.visible) return false;
                        return true; }};
  const out = {{}};
  for (const [name, node] of Object.entries(viewer.scene_tree.find({json.dumps(node_path(path))})
                                            .children)) {{
    const holder = node.children['<object>'];
    const obj = holder ? holder.object : null;
    if (!obj || !obj.geometry) {{ out[name] = null; continue; }}
    const box = new T.Box3().setFromObject(obj);
    const c = box.getCenter(new T.Vector3());
    const pos = obj.geometry.attributes && obj.geometry.attributes.position;
    out[name] = {{type: obj.type, vertices: pos ? pos.count : 0, visible: shown(obj),
                 centre: c.toArray(), size: box.getSize(new T.Vector3()).toArray(),
                 ndc: c.clone().project(viewer.camera).toArray()}};
  }}
  return out;
}})()"""


def transform(path: str) -> str:
    """The local position, quaternion (x, y, z, w) and scale of the group at ``path``."""
    p = json.dumps(node_path(path))
    return (
        f"(() => {{ const o = viewer.scene_tree.find({p}).object; return {{position: "
        f"o.position.toArray(), quaternion: o.quaternion.toArray(), scale: o.scale.toArray()}};"
        f" }})()"
    )


def seek(time: float) -> str:
    """Pause the animation at ``time`` [s of playing time]; value: the animation's duration."""
    return (
        f"(() => {{ viewer.animator.pause(); viewer.animator.seek({float(time)!r}); "
        f"viewer.set_dirty(); return viewer.animator.duration; }})()"
    )


def hide(path: str = ROBOT_NODE, visible: bool = False) -> str:
    """Hide (or show) the group at ``path``; value: true."""
    p = json.dumps(node_path(path))
    return (
        f"(() => {{ viewer.scene_tree.find({p}).object.visible = {json.dumps(visible)}; "
        f"viewer.set_dirty(); return true; }})()"
    )
