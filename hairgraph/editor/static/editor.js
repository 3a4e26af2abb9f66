// hairgraph edit: draw strokes over the photo, see the retrieval and the preview.
// Plain JS, no libraries. The server owns the strokes; every edit answers with the new state.
"use strict";

const $ = (id) => document.getElementById(id);
const canvas = $("strokes");
const ctx = canvas.getContext("2d");
let state = null;          // the server's state (strokes with their matches)
let drawing = null;        // the stroke being drawn: [[u, v], ...] in image pixels
let previewBusy = false;   // a preview request is in flight
let previewWanted = false; // another one is needed when it returns
let strokeEnded = null;    // performance.now() when the last stroke was sent
// Stroke -> preview latencies (ms) measured here, for the tests and the status line.
window.hairgraphLatencies = [];

function setStatus(text, error = false) {
  $("status").textContent = text;
  $("status").classList.toggle("error", error);
}

async function api(method, path, body) {
  const options = { method, headers: {} };
  if (body !== undefined) {
    options.headers["Content-Type"] = "application/json";
    options.body = JSON.stringify(body);
  }
  const response = await fetch(path, options);
  const doc = await response.json().catch(() => ({}));
  if (!response.ok) throw new Error(doc.error || `${response.status} ${response.statusText}`);
  return doc;
}

// ---------------------------------------------------------------------------- drawing

function imagePoint(event) {
  const box = canvas.getBoundingClientRect();
  const u = (event.clientX - box.left) * (canvas.width / box.width) - 0.5;
  const v = (event.clientY - box.top) * (canvas.height / box.height) - 0.5;
  const clamp = (x, n) => Math.min(Math.max(x, -0.5), n - 0.5);
  return [clamp(u, canvas.width), clamp(v, canvas.height)];
}

function polyline(points, color, width) {
  if (points.length < 2) return;
  ctx.strokeStyle = color;
  ctx.lineWidth = width;
  ctx.lineJoin = ctx.lineCap = "round";
  ctx.beginPath();
  ctx.moveTo(points[0][0] + 0.5, points[0][1] + 0.5);
  for (const [u, v] of points.slice(1)) ctx.lineTo(u + 0.5, v + 0.5);
  ctx.stroke();
}

function redraw() {
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  if (!state) return;
  const matched = $("show-matched").checked;
  state.strokes.forEach((s, k) => {
    if (matched) {  // the matched strand: dashed, in the stroke's colour over white
      ctx.setLineDash([6, 4]);
      polyline(s.strand_uv, "#ffffff", 3);
      polyline(s.strand_uv, s.color, 1.5);
      ctx.setLineDash([]);
    }
    polyline(s.points, "#000000", 7);  // the stroke: its example's colour, outlined
    polyline(s.points, s.color, 4);
    const [u, v] = s.points[0];
    ctx.fillStyle = s.color;
    ctx.beginPath();
    ctx.arc(u + 0.5, v + 0.5, 4, 0, 2 * Math.PI);
    ctx.fill();
    ctx.font = "bold 13px system-ui";
    ctx.lineWidth = 3;
    ctx.strokeStyle = "#fff";
    ctx.strokeText(String(k + 1), u + 7, v - 6);
    ctx.fillText(String(k + 1), u + 7, v - 6);
  });
  if (drawing) polyline(drawing, "#ff4000", 2);
}

canvas.addEventListener("pointerdown", (event) => {
  if (event.button !== 0) return;
  canvas.setPointerCapture(event.pointerId);
  drawing = [imagePoint(event)];
  event.preventDefault();
});

canvas.addEventListener("pointermove", (event) => {
  if (!drawing) return;
  const events = event.getCoalescedEvents ? event.getCoalescedEvents() : [event];
  for (const e of events.length ? events : [event]) drawing.push(imagePoint(e));
  redraw();
});

async function finishStroke(event) {
  if (!drawing) return;
  drawing.push(imagePoint(event));
  const points = drawing;
  drawing = null;
  const distinct = points.some(([u, v]) => u !== points[0][0] || v !== points[0][1]);
  if (!distinct) { redraw(); return; }
  strokeEnded = performance.now();
  await edit("POST", "/api/strokes", { points });
}

canvas.addEventListener("pointerup", finishStroke);
canvas.addEventListener("pointercancel", () => { drawing = null; redraw(); });

// ------------------------------------------------------------------------------ state

async function edit(method, path, body) {
  try {
    showState(await api(method, path, body));
  } catch (err) {
    setStatus(err.message, true);
    redraw();
  }
}

function showState(doc) {
  state = doc;
  $("undo").disabled = !doc.can_undo;
  $("redo").disabled = !doc.can_redo;
  $("save").disabled = doc.strokes.length === 0;
  $("save").textContent = doc.saved ? "Saved" : "Save";
  const last = doc.strokes[doc.strokes.length - 1];
  const ms = !last ? "" : last.retrieve_ms ? `; retrieve ${last.retrieve_ms.toFixed(1)} ms`
                                           : "; retrieve: known stroke";
  const all = doc.retrieval_ms ? ` (all strokes: ${doc.retrieval_ms.toFixed(1)} ms)` : "";
  setStatus(`${doc.strokes.length} strokes${ms}${all}`);
  $("notes").replaceChildren(...doc.notes.map((n) => {
    const li = document.createElement("li");
    li.textContent = n;
    return li;
  }));
  listStrokes(doc);
  redraw();
  requestPreview();
}

function listStrokes(doc) {
  const items = doc.strokes.map((s, k) => {
    const li = document.createElement("li");
    const swatch = document.createElement("span");
    swatch.className = "swatch";
    swatch.style.background = s.color;
    const text = document.createElement("span");
    const mean = s.distance_px / Math.max(1, s.points.length);
    text.textContent = `${s.example}, strand ${s.strand} `;
    text.title = `D = ${s.distance_px.toFixed(1)} px`;
    const pin = document.createElement("select");
    pin.title = "pin this stroke to an example";
    const auto = new Option(s.pin ? "unpin" : "best match", "");
    pin.append(auto);
    for (const c of s.candidates) {
      const o = new Option(`${c.example} (D ${c.distance_px.toFixed(0)})`, c.example);
      o.selected = s.pin === c.example;
      pin.append(o);
    }
    pin.addEventListener("change", () =>
      edit("POST", "/api/pin", { index: k, example: pin.value || null }));
    const del = document.createElement("button");
    del.textContent = "×";
    del.title = "delete this stroke";
    del.className = "delete";
    del.addEventListener("click", () => edit("POST", "/api/delete", { index: k }));
    li.append(swatch, text, pin, del);
    li.dataset.mean = mean.toFixed(2);
    return li;
  });
  $("stroke-list").replaceChildren(...items);
}

// ---------------------------------------------------------------------------- preview

async function requestPreview() {
  if (previewBusy) { previewWanted = true; return; }
  previewBusy = true;
  previewWanted = false;
  try {
    const doc = await api("GET", "/api/preview");
    await Promise.all([["front", "preview-front"], ["side", "preview-side"],
                       ["back", "preview-back"]].map(([key, id]) => {
      const img = $(id);
      img.src = doc[key];
      return img.decode().catch(() => {});
    }));
    $("preview-front").dataset.version = doc.version;
    const stages = Object.entries(doc.stages).map(([k, v]) => `${k} ${v.toFixed(2)} s`);
    let text = `preview: ${doc.strands} strands in ${doc.seconds.toFixed(2)} s`;
    if (stages.length) text += ` (${stages.join(", ")})`;
    if (strokeEnded !== null && state && doc.version === state.version) {
      const latency = performance.now() - strokeEnded;
      window.hairgraphLatencies.push(latency);
      text += `; stroke to preview ${(latency / 1000).toFixed(2)} s`;
      strokeEnded = null;
    }
    $("preview-info").textContent = text;
    if (view3d) await show3d();
  } catch (err) {
    setStatus(`preview: ${err.message}`, true);
  } finally {
    previewBusy = false;
    if (previewWanted) requestPreview();
  }
}

// ------------------------------------------------------------------------- 3D view

let view3d = false;  // WebGL2 available and the head loaded

const bytes = (b64) => Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));

async function init3d() {
  try {
    if (!window.HairView3D || !HairView3D.init($("view3d"))) throw new Error("no WebGL2");
    const head = await api("GET", "/api/head3d");
    HairView3D.setHead(new Float32Array(bytes(head.vertices).buffer),
                       new Uint32Array(bytes(head.faces).buffer), head.center);
    view3d = true;
  } catch (err) {
    $("view3d-figure").classList.add("hidden");  // the side and back pictures remain
  }
}

async function show3d() {
  const doc = await api("GET", "/api/preview3d");
  HairView3D.setStrands(new Float32Array(bytes(doc.points).buffer), doc.per_strand,
                        bytes(doc.colors));
  $("view3d").dataset.version = doc.version;
}

// ------------------------------------------------------------------------- save, cook

async function save() {
  let body = {};
  if (!state.save_path) {  // the graph names no strokes file inside its folder
    const path = window.prompt("Save the strokes as (an .svg inside the graph's folder):",
                               "strokes.svg");
    if (!path) return;
    body = { path };
  }
  try {
    const doc = await api("POST", "/api/save", body);
    showState(doc.state);
    setStatus(`saved ${doc.saved}`);
  } catch (err) {
    setStatus(`save: ${err.message}`, true);
  }
}

async function cook() {
  try {
    await api("POST", "/api/cook", {});
  } catch (err) {
    setStatus(`cook: ${err.message}`, true);
    return;
  }
  $("cook-panel").classList.remove("hidden");
  $("final-views").replaceChildren();
  const poll = async () => {
    const st = await api("GET", "/api/cook");
    $("cook-progress").value = st.fraction;
    $("cook-text").textContent = st.error || `${st.state}: ${st.text}`;
    if (st.state === "running" || st.state === "queued") { setTimeout(poll, 400); return; }
    if (st.state === "done") {
      $("cook-text").textContent = `done in ${st.seconds.toFixed(1)} s: ${st.final || ""}`;
      $("final-views").replaceChildren(...st.pictures.map((name) => {
        const fig = document.createElement("figure");
        const img = document.createElement("img");
        img.src = `/api/cook/${name}.png?t=${Date.now()}`;
        img.id = `final-${name}`;
        if (name === "front") img.style.background = "url(/api/layer/photo.png) center/cover";
        const cap = document.createElement("figcaption");
        cap.textContent = `final, ${name}`;
        fig.append(img, cap);
        return fig;
      }));
    }
    showState(await api("GET", "/api/state"));
  };
  poll();
}

// --------------------------------------------------------------------------- controls

$("undo").addEventListener("click", () => edit("POST", "/api/undo", {}));
$("redo").addEventListener("click", () => edit("POST", "/api/redo", {}));
$("save").addEventListener("click", save);
$("cook").addEventListener("click", cook);
for (const [box, layer] of [["show-mask", "mask"], ["show-pose", "pose"],
                            ["show-preview", "preview-front"]]) {
  $(box).addEventListener("change", () => $(layer).classList.toggle("hidden", !$(box).checked));
}
$("show-matched").addEventListener("change", redraw);
for (const id of ["mask", "pose"]) {
  $(id).addEventListener("error", () => {
    $(id).classList.add("hidden");
    $(`show-${id}`).disabled = true;
  });
}
document.addEventListener("keydown", (event) => {
  if (!(event.ctrlKey || event.metaKey) || event.key.toLowerCase() !== "z") return;
  event.preventDefault();
  edit("POST", event.shiftKey ? "/api/redo" : "/api/undo", {});
});

(async () => {
  const doc = await api("GET", "/api/state");
  [canvas.width, canvas.height] = doc.image_size;
  await init3d();
  showState(doc);
})().catch((err) => setStatus(err.message, true));
