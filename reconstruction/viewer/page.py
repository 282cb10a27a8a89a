"""The self-contained replay page: ``replay.html``, meshcat's bundle and the scene inlined.

The page opens from ``file://`` in any WebGL browser with no server and no network: meshcat's
JavaScript bundle and every recorded scene message (meshes, animation) are inlined and replayed
in order; a legend names the methods and the constraint kinds by colour, with a checkbox per
method that shows or hides its arm and its object path; a probe keeps the scene
tree (and where each arm's object is now) in ``<pre id="tacit-scene">`` for tests and curious
users. Writing it starts no server and no process.
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING

from tacit.reconstruction.viewer.shapes import _hex

if TYPE_CHECKING:
    from tacit.reconstruction.viewer.scene import SceneRecorder

with warnings.catch_warnings():
    warnings.simplefilter("ignore", DeprecationWarning)
    import meshcat

MESHCAT_BUNDLE = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"


# The page: meshcat's static page (bundle and scene inlined), the scene replayed synchronously
# in order (the static_html of meshcat's server uses fetch() of data URLs, which resolve in any
# order), and a probe that writes the scene tree into the DOM for tests and curious users.
_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{margin: 0;}} #meshcat-pane {{width: 100vw; height: 100vh; overflow: hidden;}}
#tacit-legend {{position: absolute; left: 8px; top: 8px; padding: 4px 8px; font: 12px sans-serif;
  background: rgba(255, 255, 255, 0.75); border-radius: 4px; pointer-events: none;}}
#tacit-legend span {{display: inline-block; width: 18px; height: 4px; margin-right: 6px;
  vertical-align: middle;}}
#tacit-legend input {{pointer-events: auto; margin: 0 4px 0 0; vertical-align: middle;}}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="tacit-legend">{legend}</div>
<pre id="tacit-scene" hidden></pre>
<script>
{bundle}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var tacitCommands = {commands};
function tacitBytes(text) {{
  var raw = atob(text), bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  return bytes;
}}
for (var i = 0; i < tacitCommands.length; i++) {{
  viewer.handle_command_bytearray(tacitBytes(tacitCommands[i]));
}}
tacitCommands = null;
document.querySelectorAll("#tacit-legend input").forEach(function (box) {{
  box.addEventListener("change", function () {{
    JSON.parse(box.dataset.paths).forEach(function (path) {{
      viewer.handle_command({{type: "set_property", path: path, property: "visible",
                              value: box.checked}});
    }});
  }});
}});
function tacitProbe() {{
  var nodes = [];
  function visit(node, path) {{
    var obj = node.object, info = {{path: path, type: obj.type}};
    if (obj.geometry && obj.geometry.attributes && obj.geometry.attributes.position) {{
      info.vertices = obj.geometry.attributes.position.count;
    }}
    nodes.push(info);
    for (var name in node.children) visit(node.children[name], path + "/" + name);
  }}
  visit(viewer.scene_tree, "");
  var info = viewer.renderer.info, held = {{}}, root = viewer.scene_tree.children.meshcat;
  {arms}.forEach(function (arm) {{
    var node = root && root.children[arm];
    if (node && node.children.object) held[arm] = node.children.object.object.position.toArray();
  }});
  var action = viewer.animator.actions[0];
  var probe = {{nodes: nodes, triangles: info.render.triangles, calls: info.render.calls,
               frames: info.render.frame, animation_duration: viewer.animator.duration,
               animation_time: action ? action.time : null, object_positions: held}};
  document.getElementById("tacit-scene").textContent = JSON.stringify(probe);
}}
setInterval(tacitProbe, 250);
tacitProbe();
</script>
</body>
</html>
"""


def _legend_row(
    label: str, rgb: tuple[float, float, float], paths: list[str] | None, shown: bool = True
) -> str:
    """One legend row: its colour and label; with ``paths``, a checkbox that shows and hides
    those meshcat nodes (a method's arm and its object path), ticked when they start shown."""
    row = f'<span style="background:#{_hex(rgb):06x}"></span>{html.escape(label)}'
    if not paths:
        return row
    data = html.escape(json.dumps(paths), quote=True)
    checked = " checked" if shown else ""
    return f'<label><input type="checkbox"{checked} data-paths="{data}">{row}</label>'


def static_html(recorder: SceneRecorder, title: str = "tacit replay") -> str:
    """The self-contained page of a recorded scene: meshcat's JavaScript bundle and every scene
    message inlined, so that it opens from ``file://`` with no server and no network."""
    bundle = MESHCAT_BUNDLE.read_text(encoding="utf-8")
    if "</script" in bundle.lower():  # would end the inline script early
        raise RuntimeError(f"{MESHCAT_BUNDLE} cannot be inlined: it contains </script>")
    commands = json.dumps([base64.b64encode(m).decode("ascii") for m in recorder.packed()])
    legend = "<br>".join(
        [
            _legend_row(label, rgb, recorder.toggles.get(label), label not in recorder.hidden)
            for label, rgb in recorder.legend
        ]
        + [html.escape(note) for note in recorder.notes]
    )
    return _PAGE.format(
        title=html.escape(title), bundle=bundle, commands=commands, legend=legend,
        arms=json.dumps(recorder.arms),
    )  # fmt: skip
