"""The annotation tool's one web page (HTML, CSS and JavaScript, no external files): click a keypoint or mark
the restabilize frame; every click is sent to the server at once, so a reload shows the same state."""

PAGE = r"""<!doctype html>
<html><head><meta charset="utf-8"><title>buds annotate</title>
<style>
 body { font-family: sans-serif; margin: 12px; background: #f4f4f4; }
 #bar button { margin-right: 6px; }
 #view { position: relative; display: inline-block; margin-top: 10px; border: 1px solid #888; }
 #img { display: block; width: 640px; image-rendering: pixelated; cursor: crosshair; }
 #mark { position: absolute; width: 12px; height: 12px; margin: -7px 0 0 -7px; border: 2px solid #ff2020;
         border-radius: 50%; pointer-events: none; display: none; }
 #status { margin-top: 8px; color: #333; }
 #frameRow { margin-top: 8px; display: none; }
 #slider { width: 640px; }
 .done { color: #080; } .todo { color: #a00; }
</style></head>
<body>
<div id="bar">
 <b id="title">buds annotate</b>
 <button id="prev">&larr; prev (p)</button><button id="next">next (n) &rarr;</button>
 <button id="skip">skip / clear</button>
 <button id="mark_frame">restabilize from this frame</button><button id="never">never needed</button>
 <button id="save">save</button>
</div>
<div id="view"><img id="img" alt="item"><div id="mark"></div></div>
<div id="frameRow">frame <span id="frameNo">0</span> / <span id="frameMax">0</span>
 <br><input id="slider" type="range" min="0" max="0" value="0"></div>
<div id="status"></div><div id="label"></div>
<script>
let S = null;
const $ = (id) => document.getElementById(id);
async function api(path, body) {
  const r = await fetch(path, body === undefined ? {} : {method: "POST", headers: {"Content-Type": "application/json"},
                                                          body: JSON.stringify(body)});
  const j = await r.json();
  if (!r.ok) { $("status").textContent = "error: " + j.error; throw new Error(j.error); }
  return j;
}
function item() { return S.items[S.cursor]; }
function frame() { return parseInt($("slider").value); }
function show() {
  const name = item(), lab = S.labels[name];
  const episodes = S.mode === "episodes";
  $("title").textContent = `buds annotate: ${episodes ? "restabilize frames" : S.kind + " keypoints"} (${S.camera})`;
  $("mark_frame").style.display = $("never").style.display = episodes ? "" : "none";
  $("skip").style.display = episodes ? "none" : "";
  $("frameRow").style.display = episodes ? "block" : "none";
  if (episodes) {
    const n = S.lengths[name];
    $("slider").max = n - 1; $("frameMax").textContent = n - 1; $("frameNo").textContent = frame();
    $("img").src = `/frame?item=${encodeURIComponent(name)}&t=${frame()}`;
  } else {
    $("img").src = `/image/${encodeURIComponent(name)}`;
  }
  let text;
  if (lab === undefined) text = '<span class="todo">not labelled</span>';
  else if (episodes) text = '<span class="done">' + (lab.frame === null ? "never needed" : "restabilize from frame " + lab.frame) + "</span>";
  else text = '<span class="done">' + (lab === null ? "skipped" : `keypoint (${lab[0].toFixed(1)}, ${lab[1].toFixed(1)})`) + "</span>";
  $("label").innerHTML = `${name}: ${text}`;
  $("status").textContent = `item ${S.cursor + 1} / ${S.items.length}, labelled ${S.done}, writes ${S.out}`;
  drawMark();
}
function drawMark() {
  const lab = S.labels[item()], img = $("img"), m = $("mark");
  if (S.mode !== "images" || !lab || !img.naturalWidth) { m.style.display = "none"; return; }
  m.style.left = (lab[0] / img.naturalWidth * img.clientWidth) + "px";
  m.style.top = (lab[1] / img.naturalHeight * img.clientHeight) + "px";
  m.style.display = "block";
}
async function refresh(state) { S = state || await api("/api/state"); show(); }
$("img").addEventListener("load", drawMark);
$("img").addEventListener("click", async (ev) => {
  if (S.mode !== "images") return;
  const img = $("img"), r = img.getBoundingClientRect();
  const u = (ev.clientX - r.left) / r.width * img.naturalWidth, v = (ev.clientY - r.top) / r.height * img.naturalHeight;
  await refresh(await api("/api/label", {item: item(), uv: [u, v]}));
});
$("skip").onclick = async () => refresh(await api("/api/label", {item: item(), uv: null}));
$("mark_frame").onclick = async () => refresh(await api("/api/label", {item: item(), frame: frame()}));
$("never").onclick = async () => refresh(await api("/api/label", {item: item(), frame: null}));
$("slider").oninput = () => show();
async function go(d) { $("slider").value = 0; await refresh(await api("/api/cursor", {cursor: S.cursor + d})); }
$("prev").onclick = () => go(-1); $("next").onclick = () => go(1);
$("save").onclick = async () => { const j = await api("/api/save", {}); $("status").textContent = `saved ${j.written} to ${j.out}`; };
document.addEventListener("keydown", (e) => { if (e.key === "n") go(1); if (e.key === "p") go(-1); });
refresh().then(() => {
  const lab = S.labels[item()];
  if (S.mode === "episodes" && lab && lab.frame !== null) { $("slider").value = lab.frame; show(); }
});
</script></body></html>
"""
