// nimbus serve: the page. The event stream (/api/events) pushes the status;
// a new generation reloads the image; the controls post to /api/params.
"use strict";

const $ = (id) => document.getElementById(id);
let shown = -1;
let loading = false;
let want = 0;
// The image is shown at most this many times its size (the page fits it
// to the window, but a small render is not blown up to a blur), counted
// from the largest image so far, so the preview and the final image show
// at one size.
const MAX_UPSCALE = 3;
let widest = 0;

function loadImage(gen) {
  want = Math.max(want, gen);
  if (loading || want <= shown) return;
  loading = true;
  const g = want;
  const img = new Image();
  img.onload = () => {
    const el = $("image");
    el.src = img.src;
    el.dataset.generation = String(g);
    if (img.naturalWidth > widest) {
      widest = img.naturalWidth;
      el.style.maxWidth = MAX_UPSCALE * widest + "px";
    }
    shown = g;
    loading = false;
    if (want > shown) loadImage(want);
  };
  img.onerror = () => { loading = false; };
  img.src = "/api/image.png?g=" + g;
}

function fmt(x, digits) {
  return x === null || x === undefined ? "-" : Number(x).toFixed(digits);
}

function showStatus(s) {
  $("generation").textContent = s.generation;
  $("stage").textContent = s.stage;
  $("spp").textContent = s.spp;
  $("target-spp").textContent = s.target_spp;
  $("rel-error").textContent = s.rel_error === null ? "-" : (100 * s.rel_error).toFixed(1) + "%";
  $("compile-ms").textContent = fmt(s.compile_ms, 1);
  $("rebuilt").textContent = s.rebuilt || "-";
  $("first-ms").textContent = fmt(s.first_image_ms, 0);
  const err = $("error");
  if (s.error) {
    err.textContent = s.error;
    err.hidden = false;
  } else {
    err.textContent = "";
    err.hidden = true;
  }
  if (s.generation > 0) loadImage(s.generation);
  if (s.revision !== paramsRevision && !s.busy) loadParams(s.revision);
}

// ---- parameters
let paramsRevision = -1;
let pending = {};
let timer = null;

function post() {
  timer = null;
  const body = JSON.stringify(pending);
  pending = {};
  fetch("/api/params", { method: "POST", headers: { "Content-Type": "application/json" }, body })
    .then((r) => r.json().then((j) => ({ ok: r.ok, j })))
    .then(({ ok, j }) => {
      const e = $("params-error");
      e.hidden = ok;
      e.textContent = ok ? "" : j.error;
    });
}

function send(id, value) {
  pending[id] = value;
  // Coalesce a dragged slider to one post per frame.
  if (!timer) timer = setTimeout(post, 16);
}

function numberInput(c, value, onchange) {
  const n = document.createElement("input");
  n.type = "number";
  n.step = c.type === "int" ? "1" : "any";
  if (c.min !== null) n.min = c.min;
  if (c.max !== null) n.max = c.max;
  if (value !== null && value !== undefined) n.value = value;
  n.addEventListener("change", onchange);
  return n;
}

function control(c) {
  const div = document.createElement("div");
  div.className = "param";
  div.dataset.id = c.id;
  const label = document.createElement("label");
  label.textContent = `${c.type} ${c.key}` + (c.volume > 0 ? `  (volume ${c.volume + 1})` : "");
  div.appendChild(label);
  if (c.type === "float" || c.type === "int") {
    const num = numberInput(c, c.value, () => {
      const v = c.type === "int" ? parseInt(num.value, 10) : parseFloat(num.value);
      if (!Number.isNaN(v)) { if (range) range.value = v; send(c.id, v); }
    });
    let range = null;
    if (c.min !== null && c.max !== null) {
      range = document.createElement("input");
      range.type = "range";
      range.min = c.min;
      range.max = c.max;
      range.step = c.type === "int" ? "1" : String((c.max - c.min) / 1000);
      range.value = c.value === null ? c.min : c.value;
      range.dataset.id = c.id;
      range.addEventListener("input", () => {
        const v = c.type === "int" ? parseInt(range.value, 10) : parseFloat(range.value);
        num.value = v;
        send(c.id, v);
      });
      div.appendChild(range);
    }
    div.appendChild(num);
  } else if (c.type === "string") {
    const t = document.createElement("input");
    t.type = "text";
    t.value = c.value === null ? "" : c.value;
    t.addEventListener("change", () => send(c.id, t.value));
    div.appendChild(t);
  } else {
    const v = Array.isArray(c.value) ? c.value : [0, 0, 0];
    const boxes = [0, 1, 2].map((k) => numberInput(c, v[k], () => {
      const xs = boxes.map((b) => parseFloat(b.value));
      if (xs.every((x) => !Number.isNaN(x))) send(c.id, xs);
    }));
    boxes.forEach((b) => div.appendChild(b));
  }
  if (c.help) {
    const h = document.createElement("div");
    h.className = "help";
    h.textContent = c.help;
    div.appendChild(h);
  }
  return div;
}

function loadParams(rev) {
  paramsRevision = rev;
  fetch("/api/params").then((r) => r.json()).then((list) => {
    const form = $("params");
    // Keep the controls being used; rebuild when the set of ids changes.
    const ids = list.map((c) => c.id).join("\n");
    if (form.dataset.ids === ids) return;
    form.dataset.ids = ids;
    form.replaceChildren(...list.map(control));
  });
}

function connect() {
  const es = new EventSource("/api/events");
  es.addEventListener("status", (e) => showStatus(JSON.parse(e.data)));
  es.onerror = () => {
    es.close();
    setTimeout(connect, 1000);
  };
}

fetch("/api/status").then((r) => r.json()).then(showStatus);
connect();
