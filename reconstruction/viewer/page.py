"""The self-contained replay page: ``replay.html``, meshcat's bundle and the scene inlined.

The page opens from ``file://`` in any WebGL browser with no server and no network: meshcat's
JavaScript bundle and every recorded scene message (meshes, animation) are inlined and replayed
in order, an array that several messages hold (key times, the meshes of twin links and of the
translucent arms) inlined once; a legend names the methods and the constraint kinds by colour,
with a checkbox per method that shows or hides its arm and its object path; a probe keeps the
scene tree (and where each arm's object is now) in ``<pre id="tacit-scene">`` for tests and
curious users. Writing it starts no server and no process.
"""

from __future__ import annotations

import base64
import html
import json
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import umsgpack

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
var tacitShared = {shared};
function tacitBytes(text) {{
  var raw = atob(text), bytes = new Uint8Array(raw.length);
  for (var i = 0; i < raw.length; i++) bytes[i] = raw.charCodeAt(i);
  return bytes;
}}
// arrays sent once for all the messages that hold them: {{tacit_shared: k}} is the k-th, as the
// typed array of its msgpack extension type (meshcat's codes), a copy for each use
var tacitTypes = {{17: Int8Array, 18: Uint8Array, 19: Int16Array, 20: Uint16Array,
                  21: Int32Array, 22: Uint32Array, 23: Float32Array, 24: Float64Array}};
tacitShared = tacitShared.map(function (entry) {{
  return [tacitTypes[entry[0]], tacitBytes(entry[1])];
}});
function tacitResolve(value) {{
  if (value === null || typeof value !== "object" || ArrayBuffer.isView(value)) return value;
  if (typeof value.tacit_shared === "number") {{
    var entry = tacitShared[value.tacit_shared];
    return new entry[0](entry[1].slice().buffer);
  }}
  for (var key in value) value[key] = tacitResolve(value[key]);
  return value;
}}
var tacitHandle = viewer.handle_command.bind(viewer);
viewer.handle_command = function (command) {{ tacitHandle(tacitResolve(command)); }};
for (var i = 0; i < tacitCommands.length; i++) {{
  viewer.handle_command_bytearray(tacitBytes(tacitCommands[i]));
}}
tacitCommands = null;
tacitShared = null;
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


SHARED_MIN = 64  # [bytes] arrays this long or longer are sent once when several messages hold them


def share_arrays(messages: list[bytes]) -> tuple[list[bytes], list[tuple[int, bytes]]]:
    """The scene's messages with every binary array (a msgpack extension: meshcat's typed
    arrays) of ``SHARED_MIN`` bytes or more that occurs more than once replaced by
    ``{"tacit_shared": k}``, and the arrays (extension type, bytes) by ``k``: each arm's
    animation tracks share their key times, translucent arms their meshes, twin links (the
    fingers) theirs. Messages without such an array are returned as they were."""
    decoded = [umsgpack.unpackb(m) for m in messages]
    counts: dict[tuple[int, bytes], int] = {}

    def count(value: Any) -> None:
        if isinstance(value, dict):
            for item in value.values():
                count(item)
        elif isinstance(value, list):
            for item in value:
                count(item)
        elif isinstance(value, umsgpack.Ext) and len(value.data) >= SHARED_MIN:
            key = (value.type, value.data)
            counts[key] = counts.get(key, 0) + 1

    for message in decoded:
        count(message)
    index: dict[tuple[int, bytes], int] = {}

    def swap(value: Any) -> tuple[Any, bool]:
        if isinstance(value, dict):
            pairs = [(k, *swap(v)) for k, v in value.items()]
            return {k: v for k, v, _ in pairs}, any(c for _, _, c in pairs)
        if isinstance(value, list):
            items = [swap(v) for v in value]
            return [v for v, _ in items], any(c for _, c in items)
        if isinstance(value, umsgpack.Ext) and counts.get((value.type, value.data), 0) > 1:
            k = index.setdefault((value.type, value.data), len(index))
            return {"tacit_shared": k}, True
        return value, False

    out = []
    for raw, message in zip(messages, decoded, strict=True):
        swapped, changed = swap(message)
        out.append(umsgpack.packb(swapped) if changed else raw)
    return out, list(index)


def static_html(recorder: SceneRecorder, title: str = "tacit replay") -> str:
    """The self-contained page of a recorded scene: meshcat's JavaScript bundle and every scene
    message inlined (the arrays several messages hold once, :func:`share_arrays`), so that it
    opens from ``file://`` with no server and no network."""
    bundle = MESHCAT_BUNDLE.read_text(encoding="utf-8")
    if "</script" in bundle.lower():  # would end the inline script early
        raise RuntimeError(f"{MESHCAT_BUNDLE} cannot be inlined: it contains </script>")
    messages, arrays = share_arrays(recorder.packed())
    commands = json.dumps([base64.b64encode(m).decode("ascii") for m in messages])
    shared = json.dumps([[kind, base64.b64encode(data).decode("ascii")] for kind, data in arrays])
    legend = "<br>".join(
        [
            _legend_row(label, rgb, recorder.toggles.get(label), label not in recorder.hidden)
            for label, rgb in recorder.legend
        ]
        + [html.escape(note) for note in recorder.notes]
    )
    return _PAGE.format(
        title=html.escape(title), bundle=bundle, commands=commands, shared=shared,
        legend=legend, arms=json.dumps(recorder.arms),
    )  # fmt: skip
