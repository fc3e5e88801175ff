"""HTML added to both the exported animation and the live viewer's page: a legend of the paths
and jump markers, and the script giving the ghost the robot's meshes in the browser."""

from __future__ import annotations

import json

__all__ = ["JUMP_COLOR", "ROBOT_PATH_COLOR", "page_extra"]

#: Colours of the robot's end-effector path and of the jump markers (RGB hex).
ROBOT_PATH_COLOR = 0xD62728
JUMP_COLOR = 0x9467BD

#: Every 250 ms: each ghost node ``<root>/ghost/visuals/<name>`` without a mesh of its own (or
#: with a shared one whose robot mesh was replaced) gets a mesh on the robot's geometry buffer
#: (so the file and the websocket carry each mesh once) with one translucent material.
_SHARE_GHOST_JS = """<script>
(function () {
  var opts = %(opts)s, THREE = MeshCat.THREE, material = null;
  function child(node, name) { return node ? node.children[name] : undefined; }
  function visuals(which) {
    return child(child(child(child(viewer.scene_tree, "meshcat"), opts.root), which), "visuals");
  }
  function share() {
    var robot = visuals("robot"), ghost = visuals("ghost"), changed = false;
    if (!robot || !ghost) return;
    Object.keys(robot.children).forEach(function (name) {
      var source = child(robot.children[name], "<object>"), target = ghost.children[name];
      if (!source || !source.object.isMesh || !target) return;
      var current = child(target, "<object>");
      if (current && current.object.isMesh && (!current.object.userData.isstrack_shared ||
          current.object.geometry === source.object.geometry)) return;
      // polygon offset: where ghost and robot coincide the ghost wins the depth test cleanly
      material = material || new THREE.MeshPhongMaterial({color: opts.color, transparent: true,
        opacity: opts.opacity, depthWrite: false, polygonOffset: true,
        polygonOffsetFactor: -2, polygonOffsetUnits: -2});
      var mesh = new THREE.Mesh(source.object.geometry, material);
      mesh.userData.isstrack_shared = true;
      mesh.matrix.copy(source.object.matrix);
      mesh.matrix.decompose(mesh.position, mesh.quaternion, mesh.scale);
      target.find(["<object>"]).set_object(mesh);
      changed = true;
    });
    if (changed) viewer.set_dirty();
  }
  share();
  setInterval(share, 250);
})();
</script>
"""

_LEGEND_HTML = """<div id="isstrack-legend" style="position: absolute; left: 10px; bottom: 10px;
 padding: 6px 10px; background: rgba(255, 255, 255, 0.85); border-radius: 4px;
 font: 13px/1.5 sans-serif; color: #222; pointer-events: none; z-index: 10;">
<div><span style="display: inline-block; width: 24px; height: 3px; vertical-align: middle;
 background: #%(robot)06x;"></span> end-effector path q(t)</div>
<div><span style="display: inline-block; width: 24px; height: 3px; vertical-align: middle;
 background: #%(reference)06x;"></span> reference path q<sub>d</sub>(t), ghost robot</div>
<div><span style="display: inline-block; width: 10px; height: 10px; margin: 0 7px;
 vertical-align: middle; border-radius: 50%%; background: #%(jump)06x;"></span>
 observer jumps</div>
</div>
"""


def page_extra(ghost_color: int, ghost_opacity: float, root: str = "isstrack") -> str:
    """The legend overlay and the ghost-sharing script (HTML to insert before ``</body>``).

    Args:
        ghost_color: the ghost's and reference path's colour (RGB hex).
        ghost_opacity: the ghost's opacity (0–1).
        root: the scene's root node under ``/meshcat``.
    """
    opts = {"root": root, "color": int(ghost_color), "opacity": float(ghost_opacity)}
    legend = _LEGEND_HTML % {
        "robot": ROBOT_PATH_COLOR,
        "reference": int(ghost_color),
        "jump": JUMP_COLOR,
    }
    return legend + _SHARE_GHOST_JS % {"opts": json.dumps(opts)}
